//! Between a tuning page and the control loop: the page's requests (a pose to hold, setpoints
//! to play) cross in a wait-free ring, and what the head does (its present pose, the setpoint,
//! whether a clip plays) comes back in atomics. The loop's side never allocates, locks or
//! frees: played setpoints go back through a second ring to be freed by the page's side.
//!
//! A page that goes is not a request that can be lost in a full ring: [`Remote::release`]
//! raises a counter the loop reads every period, and from then on it holds neutral and drops
//! whatever the page had left queued.

use crate::bus::control::Targets;
use rtrb::{Consumer, Producer, RingBuffer};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};

/// Setpoints to play, degrees (pitch, yaw, roll) at the control rate.
pub type Setpoints = Arc<[[f32; 3]]>;

/// How many requests may wait for the loop (it takes them every period, 10 ms at 100 Hz).
pub const REQUESTS: usize = 64;

enum What {
    Pose([f32; 3]),
    Play(Setpoints),
}

/// A request and the page session it came from (see [`Remote::release`]).
struct Request {
    session: u64,
    what: What,
}

/// What the head does, as the loop last saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Status {
    /// Present angles read from the servos, degrees (NaN until the first read).
    pub present_deg: [f32; 3],
    /// The setpoint sent last, degrees (NaN before the first).
    pub setpoint_deg: [f32; 3],
    /// Whether a clip's setpoints are being played.
    pub playing: bool,
}

struct Shared {
    present: [AtomicU32; 3],
    setpoint: [AtomicU32; 3],
    playing: AtomicBool,
    /// The page session requests must come from; earlier ones' are dropped, and each rise
    /// sends the head to neutral.
    session: AtomicU64,
}

fn store(cells: &[AtomicU32; 3], v: [f32; 3]) {
    for (c, x) in cells.iter().zip(v) {
        c.store(x.to_bits(), Ordering::Relaxed);
    }
}

fn load(cells: &[AtomicU32; 3]) -> [f32; 3] {
    std::array::from_fn(|k| f32::from_bits(cells[k].load(Ordering::Relaxed)))
}

/// The page's side.
pub struct Remote {
    requests: Producer<Request>,
    spent: Consumer<Setpoints>,
    shared: Arc<Shared>,
    session: u64,
}

/// Why a request was not taken.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error(
    "busy: {REQUESTS} requests are already waiting for the control loop (the page sends faster \
     than the head takes them, or the head is writing settings); this one is dropped"
)]
pub struct Busy;

impl Remote {
    /// Asks the head to go to `pose` (degrees) through the shaper and hold it; a clip being
    /// played stops.
    pub fn pose(&mut self, pose: [f32; 3]) -> Result<(), Busy> {
        self.send(What::Pose(pose))
    }

    /// Asks the head to play `setpoints` from the next period, then hold the last one.
    pub fn play(&mut self, setpoints: Setpoints) -> Result<(), Busy> {
        self.send(What::Play(setpoints))
    }

    fn send(&mut self, what: What) -> Result<(), Busy> {
        self.free_spent();
        let session = self.session;
        self.requests
            .push(Request { session, what })
            .map_err(|_| Busy)
    }

    /// The page has gone: the loop eases the head to neutral at its next period and drops
    /// every request sent before this call, however many are queued. Never fails.
    pub fn release(&mut self) {
        self.session += 1;
        self.shared.session.store(self.session, Ordering::Release);
        self.free_spent();
    }

    /// What the head does.
    pub fn status(&mut self) -> Status {
        self.free_spent();
        self.watch().status()
    }

    /// A reader of what the head does, for another thread (a view).
    pub fn watch(&self) -> Watch {
        Watch(Arc::clone(&self.shared))
    }

    fn free_spent(&mut self) {
        while self.spent.pop().is_ok() {}
    }
}

/// Reads what the head does (see [`Remote::watch`]).
#[derive(Clone)]
pub struct Watch(Arc<Shared>);

impl Watch {
    /// What the head does.
    pub fn status(&self) -> Status {
        Status {
            present_deg: load(&self.0.present),
            setpoint_deg: load(&self.0.setpoint),
            playing: self.0.playing.load(Ordering::Relaxed),
        }
    }
}

/// The loop's side: the targets of a run ([`crate::bus::control::run_with`]) that lasts until
/// its stop flag is raised.
pub struct LiveTargets {
    requests: Consumer<Request>,
    spent: Producer<Setpoints>,
    shared: Arc<Shared>,
    dt_s: f64,
    pose: [f32; 3],
    neutral: [f32; 3],
    session: u64,
    playing: Option<(Setpoints, f64)>,
}

/// A linked pair: the page's side and the loop's, for a loop of period `dt_s`, holding the
/// `neutral` pose until asked otherwise (and again whenever a page is released).
pub fn link(dt_s: f64, neutral: [f32; 3]) -> (Remote, LiveTargets) {
    let (requests, from_page) = RingBuffer::new(REQUESTS);
    // Every clip comes back once (played, replaced or dropped), and the page's side frees
    // them before each request: room for all the requests that can wait, and the one playing.
    let (spent, to_free) = RingBuffer::new(REQUESTS + 1);
    let shared = Arc::new(Shared {
        present: std::array::from_fn(|_| AtomicU32::new(f32::NAN.to_bits())),
        setpoint: std::array::from_fn(|_| AtomicU32::new(f32::NAN.to_bits())),
        playing: AtomicBool::new(false),
        session: AtomicU64::new(0),
    });
    (
        Remote {
            requests,
            spent: to_free,
            shared: Arc::clone(&shared),
            session: 0,
        },
        LiveTargets {
            requests: from_page,
            spent,
            shared,
            dt_s,
            pose: neutral,
            neutral,
            session: 0,
            playing: None,
        },
    )
}

impl LiveTargets {
    /// Holds `pose` from now (between runs: the next run starts there), dropping any clip.
    pub fn hold(&mut self, pose: [f32; 3]) {
        self.retire();
        self.pose = pose;
    }

    /// The neutral pose a released page leaves the head in (new settings may move it).
    pub fn set_neutral(&mut self, neutral: [f32; 3]) {
        self.neutral = neutral;
    }

    fn retire(&mut self) {
        if let Some((s, _)) = self.playing.take() {
            self.give_back(s);
        }
        self.shared.playing.store(false, Ordering::Relaxed);
    }

    fn give_back(&mut self, s: Setpoints) {
        // Never full (see `link`); if it were, freeing here is the lesser harm.
        let _ = self.spent.push(s);
    }

    /// Catches up with the page's side: a later session first sends the head to neutral.
    fn enter(&mut self, session: u64) {
        if session > self.session {
            self.session = session;
            self.hold(self.neutral);
        }
    }
}

impl Targets for LiveTargets {
    fn at(&mut self, t_s: f64) -> ([f32; 3], bool) {
        self.enter(self.shared.session.load(Ordering::Acquire));
        while let Ok(r) = self.requests.pop() {
            // A request of a newer session than the counter showed: its release came first.
            self.enter(r.session);
            if r.session < self.session {
                if let What::Play(s) = r.what {
                    self.give_back(s);
                }
                continue;
            }
            match r.what {
                What::Pose(p) => self.hold(p),
                What::Play(s) => {
                    self.retire();
                    self.playing = Some((s, t_s));
                    self.shared.playing.store(true, Ordering::Relaxed);
                }
            }
        }
        if let Some((s, t0)) = &self.playing {
            let i = ((t_s - t0) / self.dt_s).round().max(0.0) as usize;
            match s.get(i) {
                Some(&p) => return (p, true),
                None => {
                    let last = s.last().copied().unwrap_or(self.pose);
                    self.hold(last);
                }
            }
        }
        (self.pose, true)
    }

    fn end_s(&self) -> f64 {
        f64::INFINITY
    }

    fn observe(&mut self, setpoint_deg: [f32; 3], present_deg: [f64; 3]) {
        store(&self.shared.setpoint, setpoint_deg);
        store(&self.shared.present, present_deg.map(|d| d as f32));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_and_clips_reach_the_loop_in_order_and_nothing_allocates_there() {
        use assert_no_alloc::assert_no_alloc;
        let (mut remote, mut targets) = link(0.01, [0.0; 3]);
        assert!(remote.status().present_deg[0].is_nan());
        remote.pose([5.0, -3.0, 1.0]).expect("taken");
        let first = assert_no_alloc(|| targets.at(0.01));
        assert_eq!(first, ([5.0, -3.0, 1.0], true));
        let clip: Setpoints = Arc::from(vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        remote.play(Arc::clone(&clip)).expect("taken");
        let (a, b, playing, after) = assert_no_alloc(|| {
            let a = targets.at(0.02);
            let b = targets.at(0.03);
            let playing = remote.status().playing;
            let after = targets.at(0.04);
            targets.observe(a.0, [1.5, 2.5, 3.5]);
            (a, b, playing, after)
        });
        assert_eq!(a, ([1.0, 2.0, 3.0], true));
        assert_eq!(b, ([4.0, 5.0, 6.0], true));
        assert!(playing);
        // Past its end the clip's last setpoint is held, and the clip goes back to be freed.
        assert_eq!(after, ([4.0, 5.0, 6.0], true));
        let s = remote.status();
        assert_eq!(s.present_deg, [1.5, 2.5, 3.5]);
        assert_eq!(s.setpoint_deg, [1.0, 2.0, 3.0]);
        assert!(!s.playing);
        assert_eq!(Arc::strong_count(&clip), 1, "the loop kept no copy");
        // A pose request stops a clip mid-way.
        remote.play(Arc::clone(&clip)).expect("taken");
        remote.pose([0.5; 3]).expect("taken");
        assert_eq!(targets.at(0.05), ([0.5; 3], true));
        assert_eq!(targets.end_s(), f64::INFINITY);
    }

    #[test]
    fn a_released_page_leaves_the_head_at_neutral_whatever_it_queued() {
        use assert_no_alloc::assert_no_alloc;
        let neutral = [1.0, -2.0, 0.5];
        let (mut remote, mut targets) = link(0.01, neutral);
        let clip: Setpoints = Arc::from(vec![[9.0; 3]; 4]);
        remote.play(Arc::clone(&clip)).expect("taken");
        assert_eq!(targets.at(0.0), ([9.0; 3], true));
        // A flood fills the ring; the next request is refused as busy, not as stopped.
        remote.pose([20.0, 30.0, 10.0]).expect("taken");
        for _ in 1..REQUESTS - 1 {
            remote.pose([-20.0, -30.0, -10.0]).expect("taken");
        }
        remote
            .play(Arc::clone(&clip))
            .expect("the ring's last slot");
        assert_eq!(remote.pose([0.0; 3]), Err(Busy));
        assert!(Busy.to_string().starts_with("busy:"), "{Busy}");
        // The page goes with the ring full: the release is not queued, and cannot be lost.
        remote.release();
        let (pose, _) = assert_no_alloc(|| targets.at(0.01));
        assert_eq!(
            pose, neutral,
            "neutral at the next period, the queue dropped"
        );
        assert!(!remote.status().playing);
        assert_eq!(
            Arc::strong_count(&clip),
            1,
            "every dropped clip came back to be freed"
        );
        assert_eq!(targets.at(0.02), (neutral, true));
        // The next page's requests are taken, and their release sends the head home again.
        remote.pose([3.0; 3]).expect("taken");
        assert_eq!(targets.at(0.03), ([3.0; 3], true));
        targets.set_neutral([0.0; 3]);
        remote.release();
        remote.pose([4.0; 3]).expect("taken");
        // Released, then a new request before the loop looked: neutral first, then the request.
        assert_eq!(targets.at(0.04), ([4.0; 3], true));
        remote.release();
        assert_eq!(targets.at(0.05), ([0.0; 3], true));
    }
}
