//! `nod speak` on the simulated head: faults, telemetry, the video, and how the goals lined up
//! with the sound as the simulator saw them arrive.

use super::voice::{self, Voice};
use super::{Args, clock, finish, report_audio};
use crate::cli::render::render;
use crate::cli::sim::{Sink, world_for};
use anyhow::Result;
use nod::audio::playback::{Playback, WhenHeard};
use nod::bus::bridge::Bridge;
use nod::bus::bridged;
use nod::bus::control::{Plan, Summary, run_with};
use nod::bus::servos::Servos;
use nod::robot::Robot;
use nod_sim::faults::Faults;
use nod_sim::render::Look;
use nod_sim::server::{self, Server};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Speaks `input` on an in-process simulated head, directly or through the bridge firmware.
pub(super) fn run_sim<'a>(
    args: &Args,
    robot: &Robot,
    voice: Voice<'a>,
    plan: &mut Plan<'a>,
    stop: &Arc<AtomicBool>,
    period_s: f64,
) -> Result<()> {
    let mut faults = Faults::none();
    for spec in &args.fault {
        faults.add_spec(spec)?;
    }
    let sink = Sink::default();
    let clock = if args.lockstep {
        server::Clock::Lockstep { period_s }
    } else {
        server::Clock::RealTime
    };
    let options = server::Options {
        on_start: crate::cli::sim::realtime_bus(&clock),
        clock,
        wire_timing: false,
        faults,
        telemetry: Some(Box::new(sink.clone())),
        goal_log: None,
    };
    let sim = Server::start(world_for(robot)?, options)?;
    let file = voice.file().map(Path::to_path_buf);
    let run = if args.bridge {
        through_bridge(args, robot, voice, plan, stop, period_s, &sim)
    } else {
        direct(args, robot, voice, plan, stop, period_s, &sim)
    };
    // A set-up error (servos not ready, no firmware, no audio device) ends here; a run's own
    // outcome comes after its telemetry and video are written.
    let outcome = match run {
        Ok(outcome) => outcome,
        Err(e) => {
            sim.stop()?;
            return Err(e);
        }
    };
    outputs(args, file.as_deref(), sim, &sink, outcome)
}

/// nod is the simulated bus's master. Also says how the goals lined up with the sound.
fn direct<'a>(
    args: &Args,
    robot: &Robot,
    voice: Voice<'a>,
    plan: &mut Plan<'a>,
    stop: &Arc<AtomicBool>,
    period_s: f64,
    sim: &Server,
) -> Result<Result<()>> {
    let path = sim.path().display().to_string();
    let mut servos = Servos::for_robot(&path, robot)?;
    servos.check_ready()?;
    let mut started = voice::start(args, voice, plan, stop)?;
    let (targets, audio) = started.parts();
    let r = run_with(&mut servos, plan, targets, &mut clock(args, audio), stop);
    report_audio(audio);
    drop(servos);
    if let (Some(p), Ok(s)) = (audio, &r) {
        let sync = sync_offsets(p, s, &sim.goal_arrivals(), period_s, plan.lead_s);
        report_sync(&sync, args.sync_log.as_deref())?;
    }
    let shown = (!args.lockstep).then_some(period_s);
    let outcome = finish(r, shown, "simulated head");
    Ok(outcome.and(started.report()))
}

/// `nod speak --sim --bridge`: the firmware in QEMU masters the simulated bus, nod drives it
/// through the link. (No sync report: that pairs nod's own goal packets with its setpoints,
/// and the bridge sends its own; scripts/bench_bridge measures the bridge's latency.)
fn through_bridge<'a>(
    args: &Args,
    robot: &Robot,
    voice: Voice<'a>,
    plan: &mut Plan<'a>,
    stop: &Arc<AtomicBool>,
    period_s: f64,
    sim: &Server,
) -> Result<Result<()>> {
    if args.sync_log.is_some() {
        anyhow::bail!(
            "--sync-log pairs nod's own goal packets with its setpoints, which the bridge does \
             not send: scripts/bench_bridge measures the bridge's latency"
        );
    }
    let elf = args
        .firmware
        .clone()
        .unwrap_or_else(crate::cli::qemu::default_firmware);
    let firmware = crate::cli::qemu::Firmware::start(&elf, sim.path())?;
    let mut link = Bridge::open(firmware.link(), robot.bus.baud_rate)?;
    let mut started = voice::start(args, voice, plan, stop)?;
    let (targets, audio) = started.parts();
    let r = bridged::run_with(&mut link, plan, targets, &mut clock(args, audio), stop);
    report_audio(audio);
    let outcome = finish(r, Some(period_s), "simulated head through the bridge");
    Ok(outcome.and(started.report()))
}

/// After the run: the simulator stopped, its telemetry written and the video rendered as
/// asked; then the run's outcome.
fn outputs(
    args: &Args,
    input: Option<&Path>,
    sim: Server,
    sink: &Sink,
    outcome: Result<()>,
) -> Result<()> {
    sim.stop()?;
    let telemetry = sink.take();
    if let Some(p) = &args.telemetry {
        nod::files::AtomicFile::write_whole(p, &telemetry)?;
    }
    if let Some(out) = &args.render {
        let text = String::from_utf8_lossy(&telemetry);
        let rows = crate::cli::render::parse_telemetry(&text, "the simulated head's telemetry")?;
        let look = Look {
            width: 640,
            height: 480,
            fast: false,
        };
        let n = render(&rows, out, input, None, 30, look)?;
        eprintln!(
            "nod speak: wrote {} ({n} frames at 30 fps, with the speech)",
            out.display()
        );
    }
    outcome
}

/// How the goals lined up with the sound.
struct SyncRows {
    /// Per setpoint: (audio time its target was taken at, when its goal arrived − when that
    /// audio was heard, seconds). With a lead L the goal is meant to arrive L early.
    rows: Vec<(f64, f64)>,
    /// Setpoints whose audio was queued in the device when its clock jumped (left out).
    ambiguous: usize,
}

fn sync_offsets(
    playback: &Playback,
    s: &Summary,
    arrivals: &[std::time::Instant],
    period_s: f64,
    lead_s: f64,
) -> SyncRows {
    // The first goal packet is the start (goals := present), before the first setpoint.
    let goals = arrivals.get(1..).unwrap_or_default();
    let mut ambiguous = 0;
    let rows = goals
        .iter()
        .enumerate()
        .filter_map(|(k, at)| {
            let tau = s.start_s + (k + 1) as f64 * period_s + lead_s;
            if tau > playback.duration_s() {
                return None;
            }
            // The stretch of playback tau was in: after an underrun the rest is heard later,
            // and the goals sent before it were right for their own stretch.
            let heard = match playback.heard_at(tau) {
                WhenHeard::At(i) => i,
                WhenHeard::Ambiguous => {
                    ambiguous += 1;
                    return None;
                }
                WhenHeard::NotStarted => return None,
            };
            let offset = if *at >= heard {
                at.duration_since(heard).as_secs_f64()
            } else {
                -heard.duration_since(*at).as_secs_f64()
            };
            Some((tau, offset))
        })
        .collect();
    SyncRows { rows, ambiguous }
}

fn report_sync(sync: &SyncRows, csv: Option<&Path>) -> Result<()> {
    let rows = &sync.rows;
    if let Some(p) = csv {
        let mut text = String::from("audio_s,arrival_minus_heard_ms\n");
        for (t, o) in rows {
            text.push_str(&format!("{t:.3},{:.3}\n", o * 1e3));
        }
        nod::files::AtomicFile::write_whole(p, text.as_bytes())?;
    }
    let mut v: Vec<f64> = rows.iter().map(|r| r.1 * 1e3).collect();
    if v.is_empty() {
        return Ok(());
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    v.sort_by(f64::total_cmp);
    let mut abs: Vec<f64> = v.iter().map(|x| x.abs()).collect();
    abs.sort_by(f64::total_cmp);
    eprintln!(
        "nod speak: goal arrival − audio heard over {} setpoints: mean {mean:.2} ms, median {:.2} ms, |offset| p95 {:.2} ms",
        v.len(),
        v[v.len() / 2],
        abs[(abs.len() - 1) * 95 / 100]
    );
    if sync.ambiguous > 0 {
        eprintln!(
            "nod speak: {} setpoints left out: their sound was queued in the device when its \
             clock jumped, so when it was heard is not known",
            sync.ambiguous
        );
    }
    Ok(())
}
