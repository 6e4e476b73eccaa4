//! Real-time scheduling for nod's timing-critical threads: the control loop, the threads that
//! move bytes on the servo bus (the simulated head's too, standing in for servos that a busy
//! computer cannot slow down) and the live-audio consumer.
//!
//! Each asks for SCHED_FIFO at its priority ([`CONTROL`], [`BUS`]), or the highest the user
//! may have (RLIMIT_RTPRIO); without the right (no CAP_SYS_NICE, RLIMIT_RTPRIO 0) the thread
//! keeps normal scheduling and nod says so once, with how to grant it. Memory is locked
//! (`mlockall`) only where it cannot run out (RLIMIT_MEMLOCK unlimited), so a page fault does
//! not stall the loop and a locked-memory limit never makes an allocation fail.

use std::sync::Once;
use thread_priority::{
    RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
};

/// The control loop's SCHED_FIFO priority: above ordinary work, below the kernel's interrupt
/// threads (50) and an audio server's (PipeWire and JACK ask for 70–88).
pub const CONTROL: u8 = 40;

/// The servo bus's I/O threads: just below the loop they serve.
pub const BUS: u8 = 38;

/// The sound device's callback thread (cpal's): above the control loop. A late control tick
/// holds the head a period; a late callback underruns the device, and the sound pauses (nod's
/// patched cpal writes that callback's sound again rather than drop it: vendor/cpal/NOD-PATCH.md).
pub const AUDIO: u8 = 45;

/// Asks for SCHED_FIFO at `priority` for the calling thread without a word (for a thread that
/// must not print, such as an audio callback's): the priority it got, or 0.
pub fn promote_quietly(priority: u8) -> u8 {
    match try_fifo(priority) {
        Scheduling::Fifo(p) => p,
        Scheduling::Normal(_) => 0,
    }
}

/// What a thread got.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Scheduling {
    /// SCHED_FIFO at this priority.
    Fifo(u8),
    /// Normal scheduling, and why.
    Normal(String),
}

impl std::fmt::Display for Scheduling {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Fifo(p) => write!(f, "real-time (SCHED_FIFO {p})"),
            Self::Normal(_) => write!(f, "normal scheduling (not real-time)"),
        }
    }
}

/// How a user grants real-time scheduling, for messages and the README.
pub const HOW_TO_GRANT: &str = "add `@audio - rtprio 95` to /etc/security/limits.conf (and \
     your user to the audio group, then log in again), or give the binary CAP_SYS_NICE \
     (`sudo setcap cap_sys_nice+ep $(which nod)`)";

/// The highest SCHED_FIFO priority this process may ask for (RLIMIT_RTPRIO; a privileged
/// process may ask for any, which setting the policy finds out).
fn allowed(want: u8) -> u8 {
    let limit = rustix::process::getrlimit(rustix::process::Resource::Rtprio);
    match limit.current {
        None => want,
        Some(n) => want.min(u8::try_from(n).unwrap_or(u8::MAX)),
    }
}

/// Asks for SCHED_FIFO at `priority` (or the most allowed) for the calling thread, `what`
/// naming it in the one message said when it cannot have it.
pub fn promote(what: &str, priority: u8) -> Scheduling {
    let got = try_fifo(priority);
    static SAID: Once = Once::new();
    if let Scheduling::Normal(why) = &got {
        SAID.call_once(|| {
            eprintln!(
                "nod: real-time scheduling refused ({why}): {what} and nod's other \
                 timing-critical threads run with normal scheduling, whose timing a busy \
                 computer can upset; to grant it, {HOW_TO_GRANT}"
            );
        });
    }
    lock_memory();
    got
}

fn try_fifo(priority: u8) -> Scheduling {
    // A privileged process (root, CAP_SYS_NICE) has no RLIMIT_RTPRIO to respect, so the
    // wanted priority is tried first; the limit applies when it is refused.
    let policy = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
    let set = |p: u8| {
        let value = ThreadPriorityValue::try_from(p).map_err(|e| e.to_string())?;
        thread_priority::set_thread_priority_and_policy(
            thread_priority::thread_native_id(),
            ThreadPriority::Crossplatform(value),
            policy,
        )
        .map_err(|e| match e {
            thread_priority::Error::OS(code) => std::io::Error::from_raw_os_error(code).to_string(),
            e => e.to_string(),
        })
    };
    match set(priority) {
        Ok(()) => Scheduling::Fifo(priority),
        Err(first) => match allowed(priority) {
            0 => Scheduling::Normal(format!(
                "RLIMIT_RTPRIO is 0 and nod lacks CAP_SYS_NICE: {first}"
            )),
            p if p < priority => match set(p) {
                Ok(()) => Scheduling::Fifo(p),
                Err(e) => Scheduling::Normal(e),
            },
            _ => Scheduling::Normal(first),
        },
    }
}

/// Locks the process's memory once, where the limit allows all of it.
fn lock_memory() {
    static LOCKED: Once = Once::new();
    LOCKED.call_once(|| {
        let limit = rustix::process::getrlimit(rustix::process::Resource::Memlock);
        if limit.current.is_none() {
            use rustix::mm::{MlockAllFlags, mlockall};
            // Best effort: without it the loop still runs, as before.
            let _ = mlockall(MlockAllFlags::CURRENT | MlockAllFlags::FUTURE);
        }
    });
}

/// What the calling thread has now.
pub fn current() -> Scheduling {
    match thread_priority::thread_schedule_policy_param(thread_priority::thread_native_id()) {
        Ok((ThreadSchedulePolicy::Realtime(_), param)) => {
            Scheduling::Fifo(u8::try_from(param.sched_priority).unwrap_or(0))
        }
        Ok(_) => Scheduling::Normal("not asked for".into()),
        Err(e) => Scheduling::Normal(format!("{e:?}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thread_gets_fifo_or_says_why_and_keeps_running() {
        // On its own thread: the test runner's threads keep their scheduling.
        let (got, now) = std::thread::spawn(|| (promote("a test thread", BUS), current()))
            .join()
            .expect("thread");
        match (&got, &now) {
            (Scheduling::Fifo(p), Scheduling::Fifo(q)) => assert!(p == q && *p <= BUS),
            (Scheduling::Normal(why), Scheduling::Normal(_)) => assert!(!why.is_empty()),
            other => panic!("promoted {got:?} but the thread has {now:?}: {other:?}"),
        }
        assert_eq!(
            Scheduling::Fifo(40).to_string(),
            "real-time (SCHED_FIFO 40)"
        );
        assert!(HOW_TO_GRANT.contains("rtprio") && HOW_TO_GRANT.contains("CAP_SYS_NICE"));
    }
}
