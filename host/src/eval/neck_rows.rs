//! The rows of `nod eval` built on a fold's linear readout and its neck: `linear-neck` (the
//! neck alone), `linear-texture` (a pause texture in it), `linear-advance` (the pitch played
//! ahead, [`crate::model::advance`]), `linear-taps` (the pitch read through feature taps,
//! [`crate::model::taps`], and advanced), `linear-taps-texture` (that with the texture) and
//! `linear-accent` (the last with beats on accents, [`crate::model::accent`]: the bundled file
//! model's recipe). Each is what `nod train --linear` with those flags writes on the fold's
//! training clips: the texture is fitted to the motion it is added to, before the accents.

use super::{EvalConfig, EvalError};
use crate::corpus::Clip;
use crate::model::train::ridge_blocks;
use crate::model::{Model, taps, texture};

/// The rows' names in table order, for `cfg`.
pub fn names(cfg: &EvalConfig) -> Vec<&'static str> {
    let texture = cfg.texture_hz.is_some();
    let mut names = vec!["linear-neck"];
    names.extend(texture.then_some("linear-texture"));
    names.extend(cfg.pitch_advance_ms.map(|_| "linear-advance"));
    if cfg.pitch_taps.is_some() {
        names.push("linear-taps");
        names.extend(texture.then_some("linear-taps-texture"));
        names.extend(cfg.accent.map(|_| "linear-accent"));
    }
    names
}

/// Why `cfg`'s advance or taps cannot be used, if they cannot.
pub fn check(cfg: &EvalConfig) -> Result<(), EvalError> {
    let advances = cfg
        .pitch_advance_ms
        .iter()
        .chain(cfg.pitch_taps.iter().map(|t| &t.1));
    for &ms in advances {
        crate::model::advance::check(ms)
            .map_err(|e| EvalError::Protocol(format!("pitch advance: {e}")))?;
    }
    if let Some((frames, _)) = &cfg.pitch_taps {
        taps::check_frames(frames).map_err(|e| EvalError::Protocol(format!("pitch taps: {e}")))?;
    }
    Ok(())
}

/// The rows' models in table order: the fold's linear readout `linear` given `cfg`'s neck,
/// texture, advance and taps (checked by [`check`]), fitted on fold `fold`'s `train_clips`.
pub fn models(
    linear: &Model,
    cfg: &EvalConfig,
    train_clips: &[&Clip],
    fold: usize,
) -> Result<Vec<(&'static str, Model)>, EvalError> {
    let checked = |m: Result<Model, String>| m.map_err(EvalError::Protocol);
    let neck = linear.clone().with_neck(Some(cfg.neck));
    let textured = |m: &Model| {
        cfg.texture_hz.map(|hz| {
            let fitted = texture::fit(m, train_clips, hz, cfg.texture_of_real);
            m.clone().with_texture(fitted.map(|f| f.texture))
        })
    };
    let mut rows = vec![("linear-neck", neck.clone())];
    rows.extend(textured(&neck).map(|m| ("linear-texture", m)));
    if let Some(ms) = cfg.pitch_advance_ms {
        rows.push((
            "linear-advance",
            checked(neck.clone().with_pitch_advance(ms))?,
        ));
    }
    if let Some((frames, ms)) = &cfg.pitch_taps {
        let blocks = ridge_blocks(cfg.features.front_end, cfg.training.ridge_lambda);
        let t = taps::fit(train_clips, frames, &linear.normalisation, &blocks)
            .map_err(|error| EvalError::Train { fold, error })?;
        let m = checked(neck.clone().with_pitch_advance(*ms))?;
        let m = checked(m.with_pitch_taps(Some(t)))?;
        let both = textured(&m);
        let last = both.clone().unwrap_or_else(|| m.clone());
        rows.push(("linear-taps", m));
        rows.extend(both.map(|m| ("linear-taps-texture", m)));
        if cfg.accent.is_some() {
            rows.push(("linear-accent", checked(last.with_accent(cfg.accent))?));
        }
    }
    Ok(rows)
}
