//! Subcommands. Errors end here: printed with their causes, exit status 1.

mod bridge;
mod config;
mod connect;
mod eval;
mod feature_set;
mod features;
mod jog;
mod labels;
mod limits;
mod listen;
mod output;
mod plot;
mod predict;
#[cfg(feature = "sim")]
mod qemu;
#[cfg(feature = "sim")]
mod render;
mod scan;
#[cfg(feature = "sim")]
mod sim;
mod speak;
mod study;
mod table;
mod train;
mod tune;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Speech-driven head motion for Dynamixel robot heads.
#[derive(Parser)]
#[command(name = "nod", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Extract the 42 acoustic features (or the raw MFCC / energy / F0 track) of a WAV file.
    Features(features::Args),
    /// Train the network on a corpus and write a model file.
    Train(train::Args),
    /// Predict head pitch/yaw/roll (degrees, 100 Hz) for a WAV file.
    Predict(predict::Args),
    /// The paper's evaluation table for every method, on a corpus.
    Eval(eval::Args),
    /// Cut a corpus's head motion into units and class them (hand4, hand6, kmeans8).
    Labels(labels::Args),
    /// Write or check robot.toml.
    #[command(subcommand)]
    Config(config::Command),
    /// How shaping and the servo limits change a trajectory (for tuning limits).
    Limits(limits::Args),
    /// Speech in, a moving head out: on the simulated head, or the robot when configured.
    Speak(speak::Args),
    /// Live speech (microphone, or raw PCM on stdin / a pipe) moves the head as it comes.
    Listen(listen::Args),
    /// List the servos that answer (ID, model, firmware) at each common baud rate.
    Scan(scan::Args),
    /// Move one joint to an angle or by a step, and print where it is.
    Jog(jog::Args),
    /// The safety bridge between nod and the servos (firmware/): its status.
    #[command(subcommand)]
    Bridge(bridge::Command),
    /// The head, its limits and its motion on one local web page: jog, edit, play, save.
    Tune(tune::Args),
    /// A blinded listening test (MOS) of head motion: make, serve, score.
    #[command(subcommand)]
    Study(study::Command),
    /// Serve the simulated head's Dynamixel bus on a pseudo-terminal (like a U2D2).
    #[cfg(feature = "sim")]
    Sim(sim::Args),
    /// Render a video of the simulated head from its telemetry, with the speech.
    #[cfg(feature = "sim")]
    Render(render::Args),
}

/// Parses the command line and runs the subcommand.
pub fn run() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Features(args) => features::run(&args),
        Command::Train(args) => train::run(&args),
        Command::Predict(args) => predict::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Labels(args) => labels::run(&args),
        Command::Config(cmd) => config::run(&cmd),
        Command::Limits(args) => limits::run(&args),
        Command::Speak(args) => speak::run_cmd(&args),
        #[cfg(feature = "sim")]
        Command::Sim(args) => sim::run(&args),
        Command::Scan(args) => scan::run(&args),
        Command::Listen(args) => listen::run(&args),
        Command::Jog(args) => jog::run(&args),
        Command::Bridge(cmd) => bridge::run(&cmd),
        Command::Study(cmd) => study::run(&cmd),
        Command::Tune(args) => tune::run(&args),
        #[cfg(feature = "sim")]
        Command::Render(args) => render::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("nod: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
