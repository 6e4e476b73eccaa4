//! `nod eval --corpus DIR [--model M | --train] [--folds K] [--json OUT] [--plot DIR]`.

use super::feature_set::FeatureSet;
use super::output::Output;
use anyhow::{Result, bail};
use nod::corpus::{self, LoadOptions};
use nod::eval::{EvalConfig, Protocol, evaluate, report};
use nod::model::Predictor;
use nod::model::train::TrainConfig;
use std::path::PathBuf;

/// Arguments of `nod eval`.
#[derive(clap::Args)]
pub struct Args {
    /// Corpus directory.
    #[arg(long)]
    corpus: PathBuf,
    /// Model for `bp` (default: the bundled model). Not with --train or --folds.
    #[arg(long, conflicts_with = "train")]
    model: Option<PathBuf>,
    /// Train `bp` and `bp-paper` on the training clips instead of using a model.
    #[arg(long)]
    train: bool,
    /// K-fold over clips (K = number of clips: leave-one-clip-out); trains per fold.
    #[arg(long)]
    folds: Option<usize>,
    /// One fold per speaker (MANIFEST.tsv's `speaker` column): no test speaker is ever trained on.
    #[arg(long, conflicts_with_all = ["folds", "model"])]
    by_speaker: bool,
    /// One fold per source (MANIFEST.tsv's `group` column, the recording collection): no
    /// recording, tracker or style of the test source is ever trained on. The protocol that
    /// says how the motion carries to voices from elsewhere.
    #[arg(long, conflicts_with_all = ["folds", "model", "by_speaker"])]
    by_source: bool,
    /// Write the table as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Draw per-clip trajectories and the table chart into this directory.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Epoch limit for trained networks.
    #[arg(long, default_value_t = 3000)]
    epochs: usize,
    /// Ridge penalty of the `linear` method (trained with --train / --folds).
    #[arg(long, default_value_t = nod::model::train::RIDGE_LAMBDA)]
    ridge_lambda: f64,
    /// Seed (training, baselines, shift controls).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Keep each clip's mean pose (by default it is removed).
    #[arg(long)]
    keep_mean: bool,
    /// Store the table (means per method) in the --model file's `evaluation` field.
    #[arg(long, requires = "model")]
    record: bool,
    /// With --train / --folds: train on the low-latency features (`nod train --low-latency`).
    #[arg(long, conflicts_with_all = ["model", "features"])]
    low_latency: bool,
    /// With --train / --folds / --by-speaker / --by-source: the front end to train on (standard, low-latency, prosody,
    /// prosody-live, blend, blend-live).
    #[arg(long, value_enum, default_value_t = FeatureSet::Standard, conflicts_with = "model")]
    features: FeatureSet,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    if args.model.is_some() && args.folds.is_some() {
        bail!("--model cannot be combined with --folds (every fold trains its own network)");
    }
    let model = if args.train || args.folds.is_some() || args.by_speaker || args.by_source {
        None
    } else {
        match nod::model::load_or(args.model.as_deref(), nod::model::Bundled::Default)? {
            Predictor::Network(m) => Some(m),
            Predictor::Hmm(_) => bail!(
                "--model {}: a trajectory-HMM model; --model takes a network (the hmm-… rows \
                 train their systems per fold: use --train, --folds, --by-speaker or --by-source)",
                args.model
                    .as_deref()
                    .unwrap_or(std::path::Path::new(""))
                    .display()
            ),
        }
    };
    let mut opts = LoadOptions::default();
    opts.remove_mean = !args.keep_mean;
    // A model is evaluated on the features it was trained on.
    if let Some(m) = &model {
        opts.features = m.features.clone();
    } else {
        opts.features = args.features.or_low_latency(args.low_latency).config();
    }
    let corpus = corpus::load(&args.corpus, &opts)?;
    let mut training = TrainConfig::default();
    training.epochs = args.epochs;
    training.seed = args.seed;
    training.ridge_lambda = args.ridge_lambda;
    let protocol = match args.folds {
        Some(k) => Protocol::Folds(k),
        None if args.by_speaker => Protocol::Speakers,
        None if args.by_source => Protocol::Sources,
        None => Protocol::ManifestSplit,
    };
    let cfg = EvalConfig::new(protocol, args.train, training, args.seed)
        .with_features(opts.features.clone());
    let r = evaluate(&corpus, model.as_ref(), &cfg, &mut |msg| {
        eprintln!("nod: {msg}")
    })?;
    print!("{}", report::to_table(&r));
    if let Some(path) = &args.json {
        let mut out = Output::create(Some(path))?;
        writeln!(
            out.writer(),
            "{}",
            serde_json::to_string_pretty(&report::to_json(&r))?
        )?;
        out.commit()?;
    }
    if let Some(dir) = &args.plot {
        super::plot::draw(&r, dir)?;
    }
    if let (true, Some(path)) = (args.record, &args.model) {
        let mut m = nod::model::Model::load(path)?;
        let mut table = report::to_json(&r);
        if let Some(methods) = table["methods"].as_array_mut() {
            for method in methods {
                if let Some(o) = method.as_object_mut() {
                    o.remove("per_clip");
                }
            }
        }
        table["corpus"] = serde_json::json!(args.corpus.display().to_string());
        m.evaluation = Some(table);
        m.save(path)?;
        eprintln!("nod: recorded the evaluation in {}", path.display());
    }
    Ok(())
}
