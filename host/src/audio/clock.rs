//! The control loop's clock while speech plays: loop time = seconds of the clip heard.
//!
//! The loop waits for each tick's second of audio to be heard. When the sound stalls (an
//! underrun, a device that stops calling back) that second does not come: the clock says so
//! after a control period, so the loop can hold its goals and keep the servos' watchdog fed,
//! and after [`STALL_FALLBACK`] it gives up on the sound and runs on the wall clock from there,
//! so a dead device never freezes the head mid-motion. A stream still being synthesised is
//! another matter: its sound waits for the text-to-speech, and so does the head, for as long.
//! Ticks never come faster than twice the rate asked for, even when the sound's clock jumps
//! ahead: the shaper's speed limits assume its steps are a period apart.

use super::playback::{Due, Playback};
use crate::bus::control::{Clock, sleep_until};
use std::time::{Duration, Instant};

/// How long the clock waits for the device's first callback, or for sound that stopped coming,
/// before running on the wall clock.
pub const STALL_FALLBACK: Duration = Duration::from_secs(2);

/// Polling interval while the device has not been handed the awaited second yet.
const POLL: Duration = Duration::from_micros(500);

/// The control loop's clock from a playing clip.
pub struct PlaybackClock<'a> {
    playback: &'a Playback,
    rule: Rule,
}

impl<'a> PlaybackClock<'a> {
    /// Follows `playback`.
    pub fn new(playback: &'a Playback) -> Self {
        Self {
            playback,
            rule: Rule::new(Instant::now()),
        }
    }
}

impl Clock for PlaybackClock<'_> {
    fn now_s(&self) -> f64 {
        self.playback
            .position_s(Instant::now())
            .unwrap_or(0.0)
            .max(0.0)
    }

    fn wait_until(&mut self, t_s: f64) {
        while !self.wait_until_within(t_s, 1.0) {}
    }

    fn wait_until_within(&mut self, t_s: f64, limit_s: f64) -> bool {
        let now = Instant::now();
        let limit_at = now + Duration::from_secs_f64(limit_s.max(0.0));
        loop {
            let now = Instant::now();
            match self
                .rule
                .next(self.playback.due(t_s), now, limit_at, t_s, limit_s)
            {
                Step::Until(at) => {
                    sleep_until(at);
                    self.rule.last_tick = Some(Instant::now());
                    return true;
                }
                Step::Hold(until) => {
                    sleep_until(until);
                    return false;
                }
                Step::Poll => std::thread::sleep(POLL),
            }
        }
    }
}

/// What one look at the playback clock decides.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Step {
    /// The awaited second comes then, within the limit: wait for it, then tick.
    Until(Instant),
    /// It comes after the limit: wait until then, and say it has not come.
    Hold(Instant),
    /// The device has not been handed it yet: look again shortly.
    Poll,
}

/// The clock's decisions, apart from the device and the sleeping (so tests set the time).
#[derive(Debug, Clone, Copy)]
struct Rule {
    created: Instant,
    /// Since the clock fell back: when, and the loop second it was waiting for then.
    wall: Option<(Instant, f64)>,
    last_tick: Option<Instant>,
}

impl Rule {
    fn new(created: Instant) -> Self {
        Self {
            created,
            wall: None,
            last_tick: None,
        }
    }

    fn next(&mut self, due: Due, now: Instant, limit_at: Instant, t_s: f64, period_s: f64) -> Step {
        let deadline = match (self.wall, due) {
            (Some((at, from_s)), _) => at + Duration::from_secs_f64((t_s - from_s).max(0.0)),
            (None, Due::At(at)) => at,
            (None, Due::NotHanded { runs_out }) if now > runs_out + STALL_FALLBACK => {
                self.wall = Some((now, t_s));
                now
            }
            (None, Due::NotStarted) if now > self.created + STALL_FALLBACK => {
                self.wall = Some((now, t_s));
                now
            }
            (None, _) if now >= limit_at => return Step::Hold(now),
            (None, _) => return Step::Poll,
        };
        // At most twice the asked rate, whatever the sound's clock did.
        let earliest = self
            .last_tick
            .map(|last| last + Duration::from_secs_f64(period_s.max(0.0) / 2.0));
        let deadline = earliest.map_or(deadline, |e| deadline.max(e));
        if deadline <= limit_at {
            Step::Until(deadline)
        } else {
            Step::Hold(limit_at)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD: f64 = 0.01;

    fn ms(x: u64) -> Duration {
        Duration::from_millis(x)
    }

    #[test]
    fn steady_sound_ticks_when_each_second_is_heard() {
        let t0 = Instant::now();
        let mut r = Rule::new(t0);
        let heard = t0 + ms(8);
        let step = r.next(Due::At(heard), t0, t0 + ms(10), 0.5, PERIOD);
        assert_eq!(step, Step::Until(heard));
    }

    #[test]
    fn after_the_sound_jumps_back_the_loop_holds_a_period_at_a_time() {
        let t0 = Instant::now();
        let mut r = Rule::new(t0);
        // An underrun: the awaited second is now heard 300 ms from now.
        let step = r.next(Due::At(t0 + ms(300)), t0, t0 + ms(10), 1.0, PERIOD);
        assert_eq!(
            step,
            Step::Hold(t0 + ms(10)),
            "never silent for longer than a period"
        );
    }

    #[test]
    fn sound_not_yet_handed_over_is_polled_then_held_then_abandoned() {
        let t0 = Instant::now();
        let mut r = Rule::new(t0);
        let stalled = Due::NotHanded { runs_out: t0 };
        assert_eq!(
            r.next(stalled, t0 + ms(1), t0 + ms(10), 1.0, PERIOD),
            Step::Poll
        );
        assert_eq!(
            r.next(stalled, t0 + ms(10), t0 + ms(10), 1.0, PERIOD),
            Step::Hold(t0 + ms(10))
        );
        // 2 s after the sound ran out: the wall clock from here, not a burst of missed ticks.
        let late = t0 + STALL_FALLBACK + ms(1);
        assert_eq!(
            r.next(stalled, late, late + ms(10), 1.0, PERIOD),
            Step::Until(late)
        );
        r.last_tick = Some(late);
        let next = r.next(stalled, late, late + ms(10), 1.01, PERIOD);
        assert_eq!(
            next,
            Step::Until(late + ms(10)),
            "a period later on the wall clock"
        );
    }

    #[test]
    fn a_device_that_never_starts_falls_back_to_the_wall_clock() {
        let t0 = Instant::now();
        let mut r = Rule::new(t0);
        assert_eq!(
            r.next(Due::NotStarted, t0, t0 + ms(10), 0.01, PERIOD),
            Step::Poll
        );
        let late = t0 + STALL_FALLBACK + ms(1);
        assert_eq!(
            r.next(Due::NotStarted, late, late + ms(10), 0.01, PERIOD),
            Step::Until(late)
        );
    }

    #[test]
    fn a_clock_that_jumps_ahead_ticks_at_most_twice_as_fast() {
        let t0 = Instant::now();
        let mut r = Rule::new(t0);
        r.last_tick = Some(t0);
        // The awaited second was heard 100 ms ago (the stamps jumped forward).
        let step = r.next(Due::At(t0 - ms(100)), t0, t0 + ms(10), 1.0, PERIOD);
        assert_eq!(step, Step::Until(t0 + ms(5)));
    }

    #[test]
    fn a_stream_being_synthesised_is_waited_for_however_long_it_takes() {
        let t0 = Instant::now();
        let mut r = Rule::new(t0);
        let late = t0 + STALL_FALLBACK * 5;
        assert_eq!(
            r.next(Due::Awaited, late, late + ms(10), 1.0, PERIOD),
            Step::Poll
        );
        assert_eq!(
            r.next(Due::Awaited, late + ms(10), late + ms(10), 1.0, PERIOD),
            Step::Hold(late + ms(10)),
            "held a period at a time, never on the wall clock"
        );
        let heard = late + ms(20);
        assert_eq!(
            r.next(Due::At(heard), late + ms(15), late + ms(25), 1.0, PERIOD),
            Step::Until(heard),
            "and on the sound's clock again as soon as it plays"
        );
    }
}
