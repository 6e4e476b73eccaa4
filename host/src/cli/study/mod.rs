//! `nod study make | serve | score`: the paper's listening test as commands. A blinded MOS
//! study of head motion: videos of the simulated head under each method, a page raters use,
//! and the scores unblinded (`nod::study`).

#[cfg(feature = "sim")]
mod make;
mod score;
mod serve;

/// `nod study`'s subcommands.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Render a study: each clip × method as a video named by a random code, per-rater
    /// playlists, the raters' page (STUDY/index.html) and the key (STUDY/private/).
    #[cfg(feature = "sim")]
    Make(make::Args),
    /// Serve a study's page on this machine and collect the answers into STUDY/answers/.
    Serve(serve::Args),
    /// Unblind and score answers: MOS with 95 % intervals, pairwise tests, a plot.
    Score(score::Args),
}

/// Runs the subcommand.
pub fn run(cmd: &Command) -> anyhow::Result<()> {
    match cmd {
        #[cfg(feature = "sim")]
        Command::Make(args) => make::run(args),
        Command::Serve(args) => serve::run(args),
        Command::Score(args) => score::run(args),
    }
}
