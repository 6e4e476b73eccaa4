//! `nod tune [--robot robot.toml] [--sim] [--bus-port P] [--clip WAV] [--port P] [--address A]`:
//! the head, its limits and its motion on one local web page. The page shows the head (the
//! simulated head's model posed at the servos' present angles) and those angles, jogs each
//! joint with a slider, edits every joint's limits and the motion settings while showing what
//! shaping does to a clip, plays the clip through the head, saves robot.toml (comments kept)
//! and writes the settings into the servos.
//!
//! Only the page nod served moves the head: its URL carries a random token, and requests
//! from another origin, by another host name or without the token are refused
//! ([`nod::web::Guard`]).
//!
//! Safety as on the command line: every motion goes through the shaper within the limits
//! the servos were given, the servos' Bus Watchdog is armed, and when the page goes away (or
//! its connection drops) the head eases to neutral. Ctrl-C eases it to neutral and ends.

mod head;
mod serve;
#[cfg(feature = "sim")]
mod view;

use super::connect::{Destination, Target, connect};
use anyhow::{Context, Result, bail};
use nod::motion::Trajectory;
use nod::robot::{DEFAULT_PATH, Robot};
use nod::tune::{Preview, Tunables};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Arguments of `nod tune`.
#[derive(clap::Args)]
pub struct Args {
    /// Robot configuration to tune (default: ./robot.toml when there is one, else the
    /// built-in default; a named file must exist). The page saves into this file (./robot.toml
    /// for the built-in default).
    #[arg(long, value_name = "robot.toml")]
    robot: Option<PathBuf>,
    /// Drive the simulated head even when a robot is configured.
    #[arg(long, conflicts_with = "bus_port")]
    sim: bool,
    /// The servos' serial port, overriding robot.toml's bus.port ("auto" finds a U2D2).
    #[arg(long, value_name = "P")]
    bus_port: Option<String>,
    /// Speech whose motion the page previews and plays (default: the bundled sample, in a
    /// source checkout).
    #[arg(long, value_name = "WAV")]
    clip: Option<PathBuf>,
    /// Model for the clip (default: the bundled model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// The page's port (0: any free one; the URL printed says which).
    #[arg(long, default_value_t = 8100)]
    port: u16,
    /// Address the page listens on (127.0.0.1: this machine only). Another address lets other
    /// machines try: only the URL's token keeps them out, unencrypted.
    #[arg(long, default_value = "127.0.0.1")]
    address: std::net::IpAddr,
    /// Let a WebSocket without an Origin header in (a script; browsers always send one). A
    /// script can instead send `Origin: http://HOST:PORT`, the page's own.
    #[arg(long)]
    allow_no_origin: bool,
}

/// What the page's server knows about the session, apart from the head.
pub struct Session {
    /// The robot the head runs with (its limits bound every jog).
    pub applied: Robot,
    /// The settings as the page last sent them.
    pub tunables: Tunables,
    /// robot.toml's text the settings are written into (the file as read, or as last saved).
    pub base: String,
    /// Where Save writes.
    pub save_to: PathBuf,
    /// The edited settings as a robot.toml text and robot, or why they are refused.
    pub edited: Result<(String, Robot), String>,
    /// The clip's raw motion.
    pub clip: Trajectory,
    /// What shaping does to the clip under the edited settings (the last valid ones).
    pub preview: Preview,
    /// The same, as the page draws it.
    pub preview_json: serde_json::Value,
}

/// Runs the command until Ctrl-C.
pub fn run(args: &Args) -> Result<()> {
    let target = Target {
        robot: args.robot.clone(),
        sim: args.sim,
        port: args.bus_port.clone(),
    };
    let (robot, dest) = target.resolve()?;
    let clip_path = match &args.clip {
        Some(p) => p.clone(),
        None => super::speak::bundled_speech()?,
    };
    let clip = nod::pipeline::trajectory(&clip_path, args.model.as_deref())?;
    let clip_wav =
        std::fs::read(&clip_path).with_context(|| format!("reading {}", clip_path.display()))?;
    let base = nod::tune::source_text(&robot).with_context(|| {
        format!(
            "reading {}",
            robot
                .source
                .as_deref()
                .unwrap_or(DEFAULT_PATH.as_ref())
                .display()
        )
    })?;
    let save_to = robot
        .source
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_PATH));
    if robot.source.is_none() && save_to.exists() {
        bail!(
            "{} appeared since the robot was read: run nod tune again",
            save_to.display()
        );
    }
    let tunables = Tunables::of(&robot);
    let preview = Preview::new(&clip, &robot);
    let preview_json = preview.to_json(&robot, serve::PREVIEW_POINTS);

    let mut c = connect(&robot, &dest, false)?;
    c.servos.check_ready()?;
    let where_ = match &dest {
        Destination::Sim => "the simulated head".to_string(),
        Destination::Port(_) => format!("the servos on {}", c.path),
    };
    let quit = Arc::new(AtomicBool::new(false));
    let head = Arc::new(head::start(c, robot.clone())?);
    let session = Session {
        applied: robot.clone(),
        tunables,
        base: base.clone(),
        save_to,
        edited: Ok((base, robot)),
        clip,
        preview,
        preview_json,
    };
    #[cfg(feature = "sim")]
    let frames = view::start(head.present_source(), Arc::clone(&quit));
    #[cfg(not(feature = "sim"))]
    let frames = tokio::sync::watch::channel(None).1;
    let served = serve::run(
        serve::Options {
            address: args.address,
            port: args.port,
            sim: dest == Destination::Sim,
            head_name: where_,
            clip_name: clip_path.display().to_string(),
            clip_wav: clip_wav.into(),
            allow_no_origin: args.allow_no_origin,
        },
        session,
        Arc::clone(&head),
        frames,
    );
    quit.store(true, Ordering::Relaxed);
    let ended = head.finish();
    served?;
    ended
}
