//! Training the network on corpus clips.
//!
//! Inputs and outputs are z-normalised with the training frames' statistics (stored in the
//! model). Frames whose head track is invalid are left out. Two modes:
//! - **paper**: scaled conjugate gradient for a fixed number of epochs (3000), as the paper;
//! - **early stopping** (default): the training clips are split by clip (seeded shuffle) into
//!   fitting clips and validation clips holding about 15 % of the frames; training runs up to
//!   the epoch limit but stops once the validation loss has not improved for 100 epochs, and
//!   keeps the weights of the best validation epoch. Splitting by clip, not by frame, keeps
//!   neighbouring (near-identical) frames out of both sides.

pub use super::fitted::{Normalisation, TrainError, Trained};
use super::mlp::{Loss, Mlp, Shape};
use super::ridge::Block;
use super::scg::{Objective, Scg, Settings};
use crate::corpus::Clip;
use crate::features::prosody::BLEND_STATICS;
use crate::features::{FEATURE_DIM, FrontEnd};
use ndarray::Array2;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// Training mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Fixed epochs, no validation (the paper).
    Paper,
    /// Validation clips, patience 100 epochs, best weights kept.
    EarlyStopping,
    /// No hidden layer: a linear readout fitted in closed form, balanced over clips
    /// ([`super::ridge`]).
    Ridge,
}

/// The default ridge penalty, chosen with the default neck by the former
/// `model_search`, since removed, on half of the corpus's speakers (README "The default model"). It was 0.05,
/// chosen on leave-one-clip-out, before the corpus had 34 speakers.
pub const RIDGE_LAMBDA: f64 = 1.0;

/// The blend front end's readout ([`FrontEnd::Blend`]): this share from the prosody bank's
/// features (penalty [`TrainConfig::ridge_lambda`]), the rest from the frame's spectrum
/// (penalty [`BLEND_SPECTRUM_LAMBDA`]). Chosen with the former
/// `blend_search`, since removed, on the even half of the corpus's speakers (README "The default model").
pub const BLEND_BANK_WEIGHT: f64 = 0.3;
/// Ridge penalty of the blend's spectral readout.
pub const BLEND_SPECTRUM_LAMBDA: f64 = 10.0;

/// The ridge blocks of a linear readout on `front_end`: one over all features, or the blend's
/// two.
pub fn ridge_blocks(front_end: FrontEnd, lambda: f64) -> Vec<Block> {
    match front_end {
        FrontEnd::Blend => vec![
            Block {
                columns: BLEND_STATICS..FEATURE_DIM,
                lambda,
                weight: BLEND_BANK_WEIGHT,
            },
            Block {
                columns: 0..BLEND_STATICS,
                lambda: BLEND_SPECTRUM_LAMBDA,
                weight: 1.0 - BLEND_BANK_WEIGHT,
            },
        ],
        FrontEnd::Paper | FrontEnd::Prosody => vec![Block {
            columns: 0..FEATURE_DIM,
            lambda,
            weight: 1.0,
        }],
    }
}

/// Training settings.
#[derive(Debug, Clone, Copy)]
#[non_exhaustive]
pub struct TrainConfig {
    /// Hidden units (the paper: 80).
    pub hidden: usize,
    /// Epoch limit (the paper: 3000).
    pub epochs: usize,
    /// Seed for initialisation and the validation split.
    pub seed: u64,
    /// Mode.
    pub mode: Mode,
    /// Epochs without validation improvement before stopping.
    pub patience: usize,
    /// Share of training frames held out for validation (early stopping).
    pub validation_fraction: f64,
    /// Threads for the batch gradient.
    pub threads: usize,
    /// Ridge penalty λ of [`Mode::Ridge`] (per unit of total frame weight).
    pub ridge_lambda: f64,
    /// The front end the clips' features come from: on the blend's, [`Mode::Ridge`] fits
    /// [`ridge_blocks`].
    pub front_end: FrontEnd,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            hidden: 80,
            epochs: 3000,
            seed: 1,
            mode: Mode::EarlyStopping,
            patience: 100,
            validation_fraction: 0.15,
            threads: std::thread::available_parallelism().map_or(2, |n| n.get()),
            ridge_lambda: RIDGE_LAMBDA,
            front_end: FrontEnd::Paper,
        }
    }
}

/// Progress after each epoch.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Epoch, from 1.
    pub epoch: usize,
    /// Epoch limit.
    pub epochs: usize,
    /// Training loss (mean ½‖y − t‖², normalised units).
    pub loss: f64,
    /// Validation loss, when validating.
    pub validation: Option<f64>,
}

/// Valid frames of `clips` as input rows and target rows (degrees).
pub fn frames_of(clips: &[&Clip]) -> (Array2<f32>, Array2<f32>) {
    let n: usize = clips
        .iter()
        .map(|c| c.valid.iter().filter(|v| **v).count())
        .sum();
    let mut x = Array2::zeros((n, FEATURE_DIM));
    let mut t = Array2::zeros((n, 3));
    let mut r = 0;
    for clip in clips {
        for (f, a) in clip.valid_frames() {
            x.row_mut(r).assign(&ndarray::ArrayView1::from(&f[..]));
            t.row_mut(r).assign(&ndarray::ArrayView1::from(&a[..]));
            r += 1;
        }
    }
    (x, t)
}

/// Trains on `clips`, reporting each epoch to `progress`.
pub fn train(
    clips: &[&Clip],
    cfg: &TrainConfig,
    progress: &mut dyn FnMut(Progress),
) -> Result<Trained, TrainError> {
    if cfg.mode == Mode::Ridge {
        let blocks = ridge_blocks(cfg.front_end, cfg.ridge_lambda);
        let trained = super::ridge::fit_blocks(clips, &blocks)?;
        progress(Progress {
            epoch: 1,
            epochs: 1,
            loss: 0.0,
            validation: None,
        });
        return Ok(trained);
    }
    let setting = |key, value: f64, ok: bool, allowed| {
        if ok {
            Ok(())
        } else {
            Err(TrainError::Setting {
                key,
                value,
                allowed,
            })
        }
    };
    setting(
        "hidden",
        cfg.hidden as f64,
        (1..=4096).contains(&cfg.hidden),
        "1..=4096",
    )?;
    setting(
        "epochs",
        cfg.epochs as f64,
        (1..=1_000_000).contains(&cfg.epochs),
        "1..=1000000",
    )?;
    let (fit, val) = match cfg.mode {
        Mode::Paper | Mode::Ridge => (clips.to_vec(), vec![]),
        Mode::EarlyStopping => split_by_clip(clips, cfg.validation_fraction, cfg.seed),
    };
    let (mut x, mut t) = frames_of(&fit);
    if x.nrows() == 0 {
        return Err(TrainError::NoFrames);
    }
    let normalisation = Normalisation::of(&x, &t);
    Normalisation::apply(&mut x, &normalisation.input_mean, &normalisation.input_std);
    Normalisation::apply(
        &mut t,
        &normalisation.output_mean,
        &normalisation.output_std,
    );
    let (mut vx, mut vt) = frames_of(&val);
    Normalisation::apply(&mut vx, &normalisation.input_mean, &normalisation.input_std);
    Normalisation::apply(
        &mut vt,
        &normalisation.output_mean,
        &normalisation.output_std,
    );
    let shape = Shape {
        inputs: FEATURE_DIM,
        hidden: cfg.hidden,
        outputs: 3,
    };
    let mut loss = Loss::new(shape, x.view(), t.view(), cfg.threads);
    let mut validation =
        (vx.nrows() > 0).then(|| Loss::new(shape, vx.view(), vt.view(), cfg.threads));
    let mut scg = Scg::new(
        &mut loss,
        Mlp::init_params(shape, cfg.seed),
        Settings::default(),
    );
    let mut best = (f64::INFINITY, scg.weights().to_vec(), 0usize);
    let mut scratch = vec![0.0; loss.dim()];
    let mut epochs_run = 0;
    for epoch in 1..=cfg.epochs {
        let step = scg.step(&mut loss);
        epochs_run = epoch;
        if !step.value.is_finite() {
            return Err(TrainError::Diverged {
                epoch,
                loss: step.value,
            });
        }
        let v = validation
            .as_mut()
            .map(|l| l.evaluate(scg.weights(), &mut scratch));
        progress(Progress {
            epoch,
            epochs: cfg.epochs,
            loss: step.value,
            validation: v,
        });
        let score = v.unwrap_or(step.value);
        if score < best.0 {
            best = (score, scg.weights().to_vec(), epoch);
        }
        if scg.converged() || (v.is_some() && epoch - best.2 >= cfg.patience) {
            break;
        }
    }
    let weights = if validation.is_some() {
        best.1
    } else {
        scg.weights().to_vec()
    };
    let best_epoch = if validation.is_some() {
        best.2
    } else {
        epochs_run
    };
    let net = Mlp::from_params(shape, &weights).ok_or(TrainError::NoFrames)?;
    Ok(Trained {
        net,
        normalisation,
        epochs_run,
        best_epoch,
        fit_clips: fit.iter().map(|c| c.name.clone()).collect(),
        validation_clips: val.iter().map(|c| c.name.clone()).collect(),
    })
}

/// Seeded shuffle of the clips; validation takes clips until it holds `fraction` of the frames.
/// With a single clip there is nothing to hold out.
fn split_by_clip<'a>(
    clips: &[&'a Clip],
    fraction: f64,
    seed: u64,
) -> (Vec<&'a Clip>, Vec<&'a Clip>) {
    if clips.len() < 2 {
        return (clips.to_vec(), vec![]);
    }
    let mut order: Vec<&Clip> = clips.to_vec();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_5eed);
    for i in (1..order.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }
    let total: usize = order.iter().map(|c| c.len()).sum();
    let (mut val, mut held) = (Vec::new(), 0usize);
    while (held as f64) < fraction * total as f64 && val.len() + 1 < order.len() {
        let c = order.remove(0);
        held += c.len();
        val.push(c);
    }
    (order, val)
}
