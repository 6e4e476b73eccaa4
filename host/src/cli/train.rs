//! `nod train --corpus DIR [-o MODEL] [--method network|hmm-hand4|hmm-hand6|hmm-kmeans8]
//! [--epochs N] [--seed S] [--paper | --linear] [--hidden H] [--features SET] [--neck-hz HZ]
//! [--pause-gain G] [--texture-hz HZ] [--no-neck]`.

use super::feature_set::FeatureSet;
use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use indicatif::{ProgressBar, ProgressStyle};
use nod::corpus::{self, Clip, Corpus, LoadOptions, Split};
use nod::features::FeatureConfig;
use nod::hmm::corpus::train_scheme;
use nod::hmm::file::HmmModel;
use nod::hmm::system::observations;
use nod::labels::Scheme;
use nod::model::Model;
use nod::model::accent::AccentConfig;
use nod::model::neck::NeckConfig;
use nod::model::train::{Mode, TrainConfig, ridge_blocks, train};
use nod::model::{taps, texture};
use std::path::PathBuf;
use std::time::Instant;

/// What `nod train` trains.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// The network (the paper's BP network, or a linear readout with --linear).
    #[default]
    Network,
    /// Trajectory HMMs over the hand4 classes (V, ∞, /, P).
    #[value(name = "hmm-hand4")]
    HmmHand4,
    /// Trajectory HMMs over the hand6 classes (ZZ, UZ, ZU, DZ, UU, PA).
    #[value(name = "hmm-hand6")]
    HmmHand6,
    /// Trajectory HMMs over eight k-means head poses.
    #[value(name = "hmm-kmeans8")]
    HmmKmeans8,
}

impl Method {
    fn scheme(self) -> Option<Scheme> {
        match self {
            Self::Network => None,
            Self::HmmHand4 => Some(Scheme::Hand4),
            Self::HmmHand6 => Some(Scheme::Hand6),
            Self::HmmKmeans8 => Some(Scheme::Kmeans8),
        }
    }
}

/// Arguments of `nod train`.
#[derive(clap::Args)]
pub struct Args {
    /// Corpus directory (NAME.wav + NAME.csv, optional MANIFEST.tsv).
    #[arg(long)]
    corpus: PathBuf,
    /// What to train: the network, or the paper's trajectory HMMs over a scheme's classes.
    #[arg(long, value_enum, default_value_t = Method::Network)]
    method: Method,
    /// Where to write the model.
    #[arg(short, long, default_value = "nod-model.json")]
    output: PathBuf,
    /// Epoch limit.
    #[arg(long, default_value_t = TrainConfig::default().epochs)]
    epochs: usize,
    /// Seed for initialisation and the validation split.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The paper's mode: fixed epochs, no early stopping.
    #[arg(long)]
    paper: bool,
    /// Hidden units.
    #[arg(long, default_value_t = TrainConfig::default().hidden)]
    hidden: usize,
    /// No hidden layer: a linear readout fitted in closed form (ridge regression balanced over
    /// clips; on `--features blend` or `blend-live`, a blend of two readouts); pair it with a
    /// front end that holds the prosody bank.
    #[arg(long, conflicts_with_all = ["paper", "hidden"])]
    linear: bool,
    /// Ridge penalty of --linear.
    #[arg(long, default_value_t = nod::model::train::RIDGE_LAMBDA, requires = "linear")]
    ridge_lambda: f64,
    /// Train on every clip, ignoring the manifest's test split.
    #[arg(long)]
    all_clips: bool,
    /// Keep each clip's mean pose (by default it is removed).
    #[arg(long)]
    keep_mean: bool,
    /// Train on the low-latency features (3 frames of lookahead instead of 19), for
    /// `nod listen`.
    #[arg(long, conflicts_with = "features")]
    low_latency: bool,
    /// Front end: standard, low-latency, prosody (the filter bank, 100 ms lookahead),
    /// prosody-live (the filter bank for `nod listen`), blend (the bank beside the frame's
    /// spectrum: the default model's) or blend-live (the live model's).
    #[arg(long, value_enum, default_value_t = FeatureSet::Standard)]
    features: FeatureSet,
    /// Natural frequency of the model's neck, Hz (prosody front ends; default 3).
    #[arg(long, conflicts_with = "no_neck")]
    neck_hz: Option<f32>,
    /// Share of the motion the neck keeps in pauses, 0..=1 (prosody front ends; default 0.2).
    #[arg(long, conflicts_with = "no_neck")]
    pause_gain: Option<f32>,
    /// No neck: the readout's output as it is (prosody front ends).
    #[arg(long)]
    no_neck: bool,
    /// A pause texture (yaw and roll) in the neck at this corner frequency, Hz (1 was chosen on
    /// half of the corpus's speakers), its amplitude fitted on the training clips: the head keeps
    /// moving in the gaps of talk as real heads do, at some cost in following the speech
    /// (README).
    #[arg(long, conflicts_with = "no_neck")]
    texture_hz: Option<f32>,
    /// The stillness in pauses the texture is fitted to, as a share of the training heads'
    /// (0.8, the bundled models': on a new voice a texture fitted to the whole real stillness
    /// overshoots it).
    #[arg(long, value_name = "SHARE", requires = "texture_hz", default_value_t = texture::DEFAULT_OF_REAL)]
    texture_stillness: f64,
    /// Keep this share of the texture while talking too (0..=1; 0, the default, fills the
    /// pauses only). Above 0 the texture's deviation per axis is fitted instead so that the
    /// model moves on its training clips as much as their heads do (`nod eval`'s amplitude
    /// ratio 1 per axis), and --texture-stillness does not apply.
    #[arg(
        long,
        value_name = "SHARE",
        requires = "texture_hz",
        conflicts_with = "texture_stillness"
    )]
    texture_talk: Option<f32>,
    /// With --texture-talk: the texture moves the pitch too (by default only yaw and roll).
    #[arg(long, requires = "texture_talk")]
    texture_pitch: bool,
    /// Share of the readout's motion kept on yaw and roll, 0..=1 (default 1; the pitch keeps
    /// all of it): one readout driving three joints moves them in lockstep, and the voice
    /// leads the nods better than the turns and tilts (README "Axes like a person's").
    #[arg(long, value_name = "SHARE", conflicts_with = "no_neck")]
    turn_readout: Option<f32>,
    /// Play the model's pitch this many milliseconds ahead of the voice, after the neck (whole
    /// 10 ms frames, at most 1000; chosen on half of the corpus's speakers: 500 alone, 150 with
    /// the bundled model's --pitch-taps): the predicted nods lag the real ones. For files only:
    /// `nod listen` refuses a model with an advance.
    #[arg(long, value_name = "MS")]
    pitch_advance_ms: Option<u32>,
    /// Read the pitch from the features at these frame offsets, e.g. -25,0,25,50,75 (the
    /// bundled file model's, chosen on half of the corpus's speakers; positive: ahead): a
    /// second ridge readout for the pitch alone, fitted as --linear's (README "The tapped pitch
    /// readout"). For files only: `nod listen` refuses a model with taps.
    #[arg(
        long,
        value_name = "FRAMES",
        value_delimiter = ',',
        allow_hyphen_values = true,
        requires = "linear"
    )]
    pitch_taps: Option<Vec<i32>>,
    /// Give stressed syllables a beat: the head's motion eases to a stop on the voice's
    /// strongest energy rises, with a small nod (README "Accents"; the bundled file model's
    /// settings, chosen on half of the corpus's speakers). Prosody and blend front ends; for
    /// files only: `nod listen` refuses a model with accents.
    #[arg(long)]
    accents: bool,
    /// The accents' nod, degrees (default 2; 0: the ease to a stop alone).
    #[arg(
        long,
        value_name = "DEG",
        requires = "accents",
        allow_hyphen_values = true
    )]
    accent_nod_deg: Option<f32>,
}

/// The neck the arguments ask for: the default on a prosody front end, none on the paper's
/// features (where asking for one is an error, not ignored).
fn neck(args: &Args, features: &FeatureConfig) -> Result<Option<NeckConfig>> {
    let asked = args.neck_hz.is_some()
        || args.pause_gain.is_some()
        || args.no_neck
        || args.texture_hz.is_some()
        || args.turn_readout.is_some();
    if !features.front_end.has_bank() {
        if asked {
            bail!(
                "--neck-hz, --pause-gain, --no-neck, --texture-hz and --turn-readout need \
                 --features prosody, prosody-live, blend or blend-live"
            );
        }
        return Ok(None);
    }
    if args.no_neck {
        return Ok(None);
    }
    let n = NeckConfig {
        natural_hz: args.neck_hz.unwrap_or(NeckConfig::DEFAULT.natural_hz),
        pause_gain: args.pause_gain.unwrap_or(NeckConfig::DEFAULT.pause_gain),
        texture: None,
        readout: None,
    };
    n.check()
        .map_err(|e| anyhow::anyhow!("--neck-hz / --pause-gain: {e}"))?;
    let n = match args.turn_readout {
        Some(share) if (0.0..=1.0).contains(&share) => NeckConfig {
            readout: Some([1.0, share, share]),
            ..n
        },
        Some(share) => bail!("--turn-readout {share}: outside 0..=1"),
        None => n,
    };
    Ok(Some(n))
}

/// The pause texture's corner frequency the arguments ask for, checked before training.
fn texture_hz(args: &Args) -> Result<Option<f32>> {
    let Some(hz) = args.texture_hz else {
        return Ok(None);
    };
    if !texture::HZ_RANGE.contains(&hz) {
        bail!(
            "--texture-hz {hz}: outside {}..={} Hz",
            texture::HZ_RANGE.start(),
            texture::HZ_RANGE.end()
        );
    }
    Ok(Some(hz))
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    if let Some(scheme) = args.method.scheme() {
        return train_hmm(args, scheme);
    }
    let features = args.features.or_low_latency(args.low_latency).config();
    let neck = neck(args, &features)?;
    let texture_hz = texture_hz(args)?;
    if let Some(t) = args.texture_talk.filter(|t| !(0.0..=1.0).contains(t)) {
        bail!("--texture-talk {t}: outside 0..=1 (the share of the texture kept while talking)");
    }
    if !(0.0..=2.0).contains(&args.texture_stillness) {
        bail!(
            "--texture-stillness {}: outside 0..=2 (a share of the training heads' stillness)",
            args.texture_stillness
        );
    }
    let pitch_advance_ms = args.pitch_advance_ms.unwrap_or(0);
    nod::model::advance::check(pitch_advance_ms)
        .map_err(|e| anyhow::anyhow!("--pitch-advance-ms: {e}"))?;
    if let Some(frames) = &args.pitch_taps {
        taps::check_frames(frames).map_err(|e| anyhow::anyhow!("--pitch-taps: {e}"))?;
    }
    let accent = args.accents.then(|| AccentConfig {
        nod_deg: args.accent_nod_deg.unwrap_or(AccentConfig::DEFAULT.nod_deg),
        ..AccentConfig::DEFAULT
    });
    if let Some(a) = &accent {
        a.check()
            .map_err(|e| anyhow::anyhow!("--accent-nod-deg: {e}"))?;
        if !features.front_end.has_bank() {
            bail!(
                "--accents: the paper's features have no energy rises to find accents by; use \
                 --features prosody or blend"
            );
        }
    }
    let (corpus, opts) = load(args, features)?;
    let clips = training_clips(args, &corpus);
    let mut cfg = TrainConfig::default();
    cfg.hidden = args.hidden;
    cfg.epochs = args.epochs;
    cfg.seed = args.seed;
    cfg.ridge_lambda = args.ridge_lambda;
    cfg.front_end = opts.features.front_end;
    cfg.mode = if args.linear {
        Mode::Ridge
    } else if args.paper {
        Mode::Paper
    } else {
        Mode::EarlyStopping
    };
    let bar = progress_bar(cfg.epochs as u64);
    let started = Instant::now();
    let trained = train(&clips, &cfg, &mut |p| {
        bar.set_position(p.epoch as u64);
        bar.set_message(match p.validation {
            Some(v) => format!("loss {:.4}  validation {v:.4}", p.loss),
            None => format!("loss {:.4}", p.loss),
        });
    })
    .context("training")?;
    bar.finish_and_clear();
    let pitch_taps = match &args.pitch_taps {
        Some(frames) => Some(
            taps::fit(
                &clips,
                frames,
                &trained.normalisation,
                &ridge_blocks(cfg.front_end, cfg.ridge_lambda),
            )
            .context("fitting the tapped pitch readout")?,
        ),
        None => None,
    };
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let model = Model::from_trained(
        trained,
        &opts.features,
        &args.corpus.display().to_string(),
        &command,
        cfg,
    )
    .with_neck(neck)
    .with_pitch_advance(pitch_advance_ms)
    .and_then(|m| m.with_pitch_taps(pitch_taps))
    .map_err(anyhow::Error::msg)?;
    // The texture is fitted to the motion it is added to, advance included.
    let model = match (texture_hz, args.texture_talk.filter(|t| *t > 0.0)) {
        (Some(hz), Some(talk)) => {
            let axes = [args.texture_pitch, true, true];
            let fitted = texture::fit_amplitude(&model, &clips, hz, talk, axes);
            match &fitted {
                Some(t) => eprintln!(
                    "nod: texture {} Hz, {:.2}/{:.2}/{:.2}° (pitch/yaw/roll), {talk} of it kept \
                     in talk: the training clips' amplitude per axis as their heads'",
                    t.hz, t.deg[0], t.deg[1], t.deg[2]
                ),
                None => eprintln!("nod: no texture: the training clips have no motion to match"),
            }
            model.with_texture(fitted)
        }
        (Some(hz), None) => {
            let fitted = texture::fit(&model, &clips, hz, args.texture_stillness);
            match &fitted {
                Some(f) => eprintln!(
                    "nod: pause texture {} Hz, {:.2}/{:.2}/{:.2}° (pitch/yaw/roll): the training \
                     clips' stillness ratio {:.3} with it (real heads {:.3})",
                    f.texture.hz,
                    f.texture.deg[0],
                    f.texture.deg[1],
                    f.texture.deg[2],
                    f.ratio,
                    f.real_ratio
                ),
                None => eprintln!(
                    "nod: no pause texture: the model already moves in the training clips' \
                     pauses as much as their heads do"
                ),
            }
            model.with_texture(fitted.map(|f| f.texture))
        }
        (None, _) => model,
    };
    // After the texture, as the former `beat_search`, since removed, chose them.
    let model = model.with_accent(accent).map_err(anyhow::Error::msg)?;
    model.save(&args.output)?;
    eprintln!(
        "nod: trained on {} clips ({} for validation), {} epochs (kept epoch {}), {:.1} s → {}",
        model.training.fit_clips.len(),
        model.training.validation_clips.len(),
        model.training.epochs_run,
        model.training.best_epoch,
        started.elapsed().as_secs_f64(),
        args.output.display()
    );
    Ok(())
}

/// The corpus with `features`, each clip's mean pose removed unless `--keep-mean`.
fn load(args: &Args, features: FeatureConfig) -> Result<(Corpus, LoadOptions)> {
    let mut opts = LoadOptions::default();
    opts.remove_mean = !args.keep_mean;
    opts.features = features;
    Ok((corpus::load(&args.corpus, &opts)?, opts))
}

/// The clips to train on: the manifest's training clips, or every clip with `--all-clips`.
fn training_clips<'c>(args: &Args, corpus: &'c Corpus) -> Vec<&'c Clip> {
    (corpus.clips.iter())
        .filter(|c| args.all_clips || c.split != Split::Test)
        .collect()
}

/// The network's options that mean nothing for a trajectory-HMM system, by flag, if given.
fn network_only_flags(args: &Args) -> Vec<&'static str> {
    let defaults = TrainConfig::default();
    let given = [
        (args.paper, "--paper"),
        (args.linear, "--linear"),
        (args.hidden != defaults.hidden, "--hidden"),
        (args.epochs != defaults.epochs, "--epochs"),
        (args.neck_hz.is_some(), "--neck-hz"),
        (args.pause_gain.is_some(), "--pause-gain"),
        (args.no_neck, "--no-neck"),
        (args.texture_hz.is_some(), "--texture-hz"),
        (args.pitch_advance_ms.is_some(), "--pitch-advance-ms"),
        (args.pitch_taps.is_some(), "--pitch-taps"),
        (args.accents, "--accents"),
    ];
    given.iter().filter(|g| g.0).map(|g| g.1).collect()
}

/// `--method hmm-…`: labels the clips, trains the class HMMs (as every fold of `nod eval`
/// does) and writes a `nod-hmm` model file.
fn train_hmm(args: &Args, scheme: Scheme) -> Result<()> {
    let flags = network_only_flags(args);
    if !flags.is_empty() {
        bail!(
            "{} only apply to the network; --method hmm-{} trains trajectory HMMs",
            flags.join(", "),
            scheme.name()
        );
    }
    let set = args.features.or_low_latency(args.low_latency);
    if set.config().front_end.has_bank() {
        bail!(
            "--features {}: the HMMs' audio streams are the paper's MFCC, energy and pitch \
             (use standard or low-latency)",
            set.to_possible_value()
                .map_or("?".into(), |v| v.get_name().to_string())
        );
    }
    let (corpus, opts) = load(args, set.config())?;
    let clips = training_clips(args, &corpus);
    let started = Instant::now();
    let obs: Vec<Vec<Vec<f64>>> = clips.iter().map(|c| observations(c)).collect();
    let trained = train_scheme(&clips, &obs, scheme, args.seed)
        .with_context(|| format!("training hmm-{}", scheme.name()))?;
    let model = HmmModel::from_trained(
        &opts.features,
        trained,
        &args.corpus.display().to_string(),
        clips.iter().map(|c| c.name.clone()).collect(),
        &std::env::args().collect::<Vec<_>>().join(" "),
        args.seed,
    );
    model.save(&args.output)?;
    eprintln!(
        "nod: trained hmm-{} on {} clips: {} classes ({}) from {} units ({} too short), insertion penalty {}, {:.1} s → {}",
        scheme.name(),
        clips.len(),
        model.system.classes.len(),
        model.system.classes.join(" "),
        model.training.units,
        model.training.skipped_units,
        model.system.insertion_log,
        started.elapsed().as_secs_f64(),
        args.output.display()
    );
    Ok(())
}

/// A progress bar on stderr; indicatif draws nothing when stderr is not a terminal.
pub fn progress_bar(len: u64) -> ProgressBar {
    let bar = ProgressBar::new(len);
    if let Ok(style) = ProgressStyle::with_template("{bar:30} epoch {pos}/{len} {msg} [{elapsed}]")
    {
        bar.set_style(style);
    }
    bar
}
