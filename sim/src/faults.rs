//! Fault injection: what goes wrong on a real bus, on purpose and reproducibly (a seeded RNG,
//! events at simulated times). Wire faults act on each reply packet; servo faults are events.
//!
//! Spec syntax (flags of `nod sim --fault …`, comma-separated or repeated):
//! `drop=P` drop a reply with probability P; `late=P:MS` deliver it MS milliseconds late;
//! `crc=P` corrupt its CRC; `garbage=P` send 1–8 noise bytes before it; `vanish=ID@T` servo ID
//! stops answering (and hearing) at T seconds; `overload=ID@T`, `overheat=ID@T` raise that
//! hardware error; `port-gone@T` closes the port; `seed=N`.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// A servo fault at a simulated time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The servo stops answering and hearing (a cut cable).
    Vanish(u8),
    /// Overload error (Hardware Error Status bit 5).
    Overload(u8),
    /// Overheating error (bit 2); Present Temperature goes above its limit.
    Overheat(u8),
    /// The serial port goes away.
    PortGone,
}

/// Which faults to inject.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Faults {
    /// Probability that a reply is dropped.
    pub drop: f64,
    /// Probability that a reply is late, and by how many milliseconds.
    pub late: (f64, f64),
    /// Probability that a reply's CRC is corrupted.
    pub crc: f64,
    /// Probability that noise bytes precede a reply.
    pub garbage: f64,
    /// Events at simulated times, seconds.
    pub events: Vec<(f64, Event)>,
    /// RNG seed.
    pub seed: u64,
}

/// A fault spec that could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "fault `{spec}`: {why} (expected drop=P, late=P:MS, crc=P, garbage=P, vanish=ID@T, overload=ID@T, overheat=ID@T, port-gone@T or seed=N)"
)]
pub struct FaultSpecError {
    /// The item.
    pub spec: String,
    /// What is wrong with it.
    pub why: &'static str,
}

fn probability(v: &str) -> Option<f64> {
    v.parse::<f64>().ok().filter(|p| (0.0..=1.0).contains(p))
}

fn at(v: &str) -> Option<(u8, f64)> {
    let (id, t) = v.split_once('@')?;
    Some((id.parse().ok()?, seconds(t)?))
}

fn seconds(t: &str) -> Option<f64> {
    t.parse::<f64>().ok().filter(|t| t.is_finite() && *t >= 0.0)
}

impl Faults {
    /// No faults.
    pub fn none() -> Self {
        Self::default()
    }

    /// True when nothing is injected.
    pub fn is_empty(&self) -> bool {
        self.drop == 0.0
            && self.late.0 == 0.0
            && self.crc == 0.0
            && self.garbage == 0.0
            && self.events.is_empty()
    }

    /// Adds the items of a spec (see the module docs).
    pub fn add_spec(&mut self, spec: &str) -> Result<(), FaultSpecError> {
        for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let err = |why| FaultSpecError {
                spec: item.to_string(),
                why,
            };
            if let Some(t) = item.strip_prefix("port-gone@") {
                let t = seconds(t).ok_or(err("the time must be seconds ≥ 0"))?;
                self.events.push((t, Event::PortGone));
                continue;
            }
            let (key, value) = item.split_once('=').ok_or(err("no `=`"))?;
            let p = || probability(value).ok_or(err("the probability must be in 0..=1"));
            let event = || at(value).ok_or(err("expected ID@SECONDS"));
            match key {
                "drop" => self.drop = p()?,
                "crc" => self.crc = p()?,
                "garbage" => self.garbage = p()?,
                "late" => {
                    let (pv, ms) = value.split_once(':').ok_or(err("expected P:MS"))?;
                    let pv = probability(pv).ok_or(err("the probability must be in 0..=1"))?;
                    let ms = seconds(ms).ok_or(err("the delay must be milliseconds ≥ 0"))?;
                    self.late = (pv, ms);
                }
                "vanish" => {
                    let (id, t) = event()?;
                    self.events.push((t, Event::Vanish(id)));
                }
                "overload" => {
                    let (id, t) = event()?;
                    self.events.push((t, Event::Overload(id)));
                }
                "overheat" => {
                    let (id, t) = event()?;
                    self.events.push((t, Event::Overheat(id)));
                }
                "seed" => self.seed = value.parse().map_err(|_| err("the seed must be a u64"))?,
                _ => return Err(err("unknown fault")),
            }
        }
        self.events.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(())
    }
}

/// What happens to one reply packet on its way to the host.
#[derive(Debug, Clone, PartialEq)]
pub enum Fate {
    /// Delivered as it is.
    Deliver,
    /// Never arrives.
    Drop,
    /// Arrives this many seconds late.
    Late(f64),
    /// Arrives with a corrupted CRC.
    Corrupt,
    /// Arrives after these noise bytes.
    AfterGarbage(Vec<u8>),
}

/// Draws each reply's fate from the wire faults, reproducibly.
#[derive(Debug, Clone)]
pub struct Wire {
    faults: Faults,
    rng: ChaCha8Rng,
}

impl Wire {
    /// The wire with these faults.
    pub fn new(faults: Faults) -> Self {
        let rng = ChaCha8Rng::seed_from_u64(faults.seed);
        Self { faults, rng }
    }

    fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && ((self.rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64) < p
    }

    /// The fate of the next reply.
    pub fn fate(&mut self) -> Fate {
        let Faults {
            drop,
            late,
            crc,
            garbage,
            ..
        } = self.faults;
        if self.chance(drop) {
            Fate::Drop
        } else if self.chance(late.0) {
            Fate::Late(late.1 / 1000.0)
        } else if self.chance(crc) {
            Fate::Corrupt
        } else if self.chance(garbage) {
            let n = 1 + (self.rng.next_u64() % 8) as usize;
            // Noise never contains a header start, so it cannot frame a packet by itself.
            Fate::AfterGarbage((0..n).map(|_| (self.rng.next_u64() % 0xFF) as u8).collect())
        } else {
            Fate::Deliver
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fates_come_at_their_probabilities_independently() {
        let mut f = Faults::none();
        f.add_spec("crc=0.03,seed=2").expect("spec");
        let mut w = Wire::new(f);
        let fates: Vec<bool> = (0..100_000).map(|_| w.fate() == Fate::Corrupt).collect();
        let n = fates.iter().filter(|c| **c).count();
        assert!((2700..3300).contains(&n), "{n} of 100 000");
        let pairs = fates.windows(2).filter(|w| w[0] && w[1]).count();
        assert!(
            pairs < 150,
            "{pairs} back-to-back pairs (expected about 90)"
        );
    }
}
