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
    /// Add the `nested` row: each fold's recipe (pitch advance, the turns' share of the
    /// readout, the motion texture, or the bundled file model's taps and accents) chosen on
    /// inner folds of its training sources alone, closest to the real motion there; then the
    /// same choice on every clip, printed as the `nod train` flags to ship. Needs a front end
    /// with the prosody bank and a corpus with sources (MANIFEST.tsv `group`).
    #[arg(long, conflicts_with = "model")]
    nested: bool,
    /// With --nested: the inner folds, each a group of training sources (at least the number
    /// of sources: leave-one-source-out inside).
    #[arg(long, default_value_t = 5, requires = "nested")]
    inner_folds: usize,
    /// With --nested: choose only among recipes that read the voice no further ahead than this,
    /// ms, the features' own lookahead included (a stream held back this long can play them:
    /// the lookahead curve of `nod speak -`).
    #[arg(long, value_name = "MS", requires = "nested")]
    max_lookahead_ms: Option<u32>,
}

/// The `nested` row's choice per fold, then the same choice on the clips `nod train` trains on
/// (the manifest's training clips): what to ship.
fn ship(
    corpus: &corpus::Corpus,
    cfg: &EvalConfig,
    args: &Args,
    r: &nod::eval::Report,
) -> Result<()> {
    println!("\nnested: the recipe each fold chose on its training sources");
    for (held_out, choice) in &r.nested {
        println!(
            "  {}  (held out: {})",
            choice.recipe.name(),
            held_out.join(" ")
        );
    }
    let k = cfg.nested.unwrap_or(args.inner_folds);
    // The clips `nod train` trains on: the manifest's training clips.
    let clips: Vec<&corpus::Clip> = (corpus.clips.iter())
        .filter(|c| c.split != corpus::Split::Test)
        .collect();
    eprintln!(
        "nod: choosing on the {} training clips ({k} inner folds of sources) …",
        clips.len()
    );
    let choice = nod::eval::nested::choose(&clips, cfg, k, 0)?;
    println!(
        "\nnested: recipe per candidate, loss on inner folds of the training clips (lower: \
         closer to the real motion)"
    );
    for (r, loss) in &choice.losses {
        let mark = if *r == choice.recipe {
            "  ← chosen"
        } else {
            ""
        };
        println!("  {loss:.4}  {}{mark}", r.name());
    }
    println!(
        "ship: nod train --corpus {} --features {} --linear {}",
        args.corpus.display(),
        clap::ValueEnum::to_possible_value(&args.features)
            .map_or_else(String::new, |v| v.get_name().to_string()),
        choice.recipe.train_flags()
    );
    Ok(())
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
    let mut cfg = EvalConfig::new(protocol, args.train, training, args.seed)
        .with_features(opts.features.clone());
    if args.nested {
        if !opts.features.front_end.has_bank() {
            bail!(
                "--nested chooses how a linear readout of the prosody bank moves the head: use \
                 --features prosody, prosody-live, blend or blend-live"
            );
        }
        if protocol == Protocol::ManifestSplit && !args.train {
            bail!("--nested trains per fold: add --train, --by-source or --by-speaker");
        }
        cfg.nested = Some(args.inner_folds);
        cfg.max_lookahead_ms = args.max_lookahead_ms;
    }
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
    if args.nested {
        ship(&corpus, &cfg, args, &r)?;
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
