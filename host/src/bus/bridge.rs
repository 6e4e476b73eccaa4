//! The host's end of the link to the safety bridge (`firmware/bridge`, issue 16): a serial port
//! (a USB CDC device, or the pty `nod sim --bridge` prints) carrying `nod_core::link` frames.
//! The bridge is the servos' bus master; nod sends it the robot's settings, Start / Stop /
//! Torque off and a setpoint per control period, and reads its telemetry.
//!
//! Reading never blocks on the control loop: [`Bridge::poll`] takes what the port holds into a
//! fixed buffer.

use super::servos::BusError;
use nod_core::link::{
    self, Config, MAX_FRAME, Mode, Reason, Receiver, Status, Telemetry, ToBridge, ToHost,
};
use std::io::{Read, Write};
use std::time::{Duration, Instant};

/// How long the bridge has to answer Hello (QEMU boots in ~25 ms; a real board's USB is up
/// before the port opens).
const HELLO_WAIT: Duration = Duration::from_millis(1500);

/// The link, open and its version checked.
pub struct Bridge {
    port: Box<dyn serialport::SerialPort>,
    path: String,
    rx: Receiver<ToHost>,
    seq: u16,
    buf: [u8; 1024],
    frame: [u8; MAX_FRAME],
    latest: Option<Telemetry>,
    status: Option<Status>,
    version: u16,
}

impl std::fmt::Debug for Bridge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bridge").field("path", &self.path).finish()
    }
}

fn gone(e: impl Into<std::io::Error>) -> BusError {
    BusError::PortGone(e.into())
}

impl Bridge {
    /// Opens the link on `path` and exchanges Hello: a bridge that does not answer, or speaks
    /// another link version, is an error that says so.
    pub fn open(path: &str, baud: u32) -> Result<Self, BusError> {
        let port = serialport::new(path, baud)
            .timeout(Duration::from_millis(1))
            .open()
            .map_err(|e| BusError::Open {
                port: path.to_string(),
                error: e.into(),
            })?;
        let mut b = Self {
            port,
            path: path.to_string(),
            rx: Receiver::new(),
            seq: 0,
            buf: [0; 1024],
            frame: [0; MAX_FRAME],
            latest: None,
            status: None,
            version: 0,
        };
        let deadline = Instant::now() + HELLO_WAIT;
        let mut next_hello = Instant::now();
        loop {
            if Instant::now() >= next_hello {
                b.send(&ToBridge::Hello {
                    version: link::VERSION,
                })?;
                next_hello += Duration::from_millis(200);
            }
            if let Some(v) = b.read_hello()? {
                link::check_version(v).map_err(BusError::BridgeVersion)?;
                b.version = v;
                return Ok(b);
            }
            if Instant::now() >= deadline {
                return Err(BusError::BridgeSilent {
                    port: path.to_string(),
                    waited_ms: HELLO_WAIT.as_millis() as u64,
                });
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn read_hello(&mut self) -> Result<Option<u16>, BusError> {
        let mut hello = None;
        self.drain(|m| {
            if let ToHost::Hello { version } = m {
                hello = Some(*version);
            }
        })?;
        Ok(hello)
    }

    /// The port's path.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// The bridge's link version.
    pub fn version(&self) -> u16 {
        self.version
    }

    /// Sends one message.
    pub fn send(&mut self, msg: &ToBridge) -> Result<(), BusError> {
        self.seq = self.seq.wrapping_add(1);
        let n = link::encode(self.seq, msg, &mut self.frame).map_err(|_| BusError::Bridge {
            detail: format!("{msg:?} does not fit a link frame"),
        })?;
        self.port
            .write_all(&self.frame[..n])
            .map_err(|e| match e.kind() {
                std::io::ErrorKind::TimedOut => BusError::Bridge {
                    detail: format!("it stopped reading the link on {}", self.path),
                },
                _ => gone(e),
            })
    }

    /// Sends raw bytes (for tests that corrupt the link on purpose).
    pub fn send_raw(&mut self, bytes: &[u8]) -> Result<(), BusError> {
        self.port.write_all(bytes).map_err(gone)
    }

    /// Takes what the port holds, without waiting; the latest telemetry when a new one came.
    pub fn poll(&mut self) -> Result<Option<Telemetry>, BusError> {
        let mut fresh = None;
        self.drain(|m| {
            if let ToHost::Telemetry(t) = m {
                fresh = Some(*t);
            }
        })?;
        Ok(fresh)
    }

    fn drain(&mut self, mut take: impl FnMut(&ToHost)) -> Result<(), BusError> {
        loop {
            let waiting = self.port.bytes_to_read().map_err(gone)? as usize;
            if waiting == 0 {
                return Ok(());
            }
            let n = waiting.min(self.buf.len());
            let n = match self.port.read(&mut self.buf[..n]) {
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return Ok(()),
                Err(e) => return Err(gone(e)),
            };
            for &b in &self.buf[..n] {
                if let Some((_, m)) = self.rx.push(b) {
                    match m {
                        ToHost::Telemetry(t) => self.latest = Some(t),
                        ToHost::Status(s) => self.status = Some(s),
                        ToHost::Hello { .. } => {}
                    }
                    take(&m);
                }
            }
        }
    }

    /// The last telemetry received.
    pub fn latest(&self) -> Option<&Telemetry> {
        self.latest.as_ref()
    }

    /// Frames from the bridge this side dropped (damaged, stale…).
    pub fn dropped(&self) -> link::Dropped {
        self.rx.dropped
    }

    /// Waits up to `within` for telemetry that `ok` accepts.
    pub fn wait_for(
        &mut self,
        within: Duration,
        what: &str,
        mut ok: impl FnMut(&Telemetry) -> bool,
    ) -> Result<Telemetry, BusError> {
        let deadline = Instant::now() + within;
        loop {
            if let Some(t) = self.poll()?
                && ok(&t)
            {
                return Ok(t);
            }
            if Instant::now() >= deadline {
                let last = self.latest.map_or("no telemetry".to_string(), |t| {
                    format!("last telemetry: {}", describe(&t))
                });
                return Err(BusError::Bridge {
                    detail: format!("{what}: not within {} ms ({last})", within.as_millis()),
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Sends the robot's settings and waits until the bridge has taken them and read every
    /// servo's present position (a servo that gives none is named, as the direct path names
    /// it).
    pub fn configure(&mut self, config: Config) -> Result<Telemetry, BusError> {
        self.send(&ToBridge::Config(config))?;
        let waited = self.wait_for(
            Duration::from_millis(1000),
            "the bridge took the settings",
            |t| t.mode != Mode::Unconfigured && t.present_deg.iter().all(|d| d.is_finite()),
        );
        let Err(BusError::Bridge { detail }) = waited else {
            return waited;
        };
        let silent = self
            .latest
            .filter(|t| t.mode != Mode::Unconfigured)
            .and_then(|t| t.present_deg.iter().position(|d| !d.is_finite()));
        Err(match silent {
            Some(j) => BusError::Silent {
                id: config.shaper.joints[j].id,
                axis: nod_core::Axis::ALL[j].name(),
                tries: config.silent_reads,
                late_ms: 0,
            },
            None => BusError::Bridge {
                detail: format!("{detail}; a bridge refuses settings while the head moves"),
            },
        })
    }

    /// Asks for the bridge's status (its settings and counters).
    pub fn status(&mut self) -> Result<Status, BusError> {
        self.status = None;
        self.send(&ToBridge::Status)?;
        let deadline = Instant::now() + Duration::from_millis(1000);
        loop {
            self.poll()?;
            if let Some(s) = self.status.take() {
                return Ok(s);
            }
            if Instant::now() >= deadline {
                return Err(BusError::Bridge {
                    detail: "no answer to the status request within 1000 ms".into(),
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// Telemetry in a line.
pub fn describe(t: &Telemetry) -> String {
    let why = t
        .eased_out
        .map_or(String::new(), |r| format!(", {}", reason(r)));
    format!(
        "{:?}{why}, present {:.1}/{:.1}/{:.1}°",
        t.mode, t.present_deg[0], t.present_deg[1], t.present_deg[2]
    )
}

/// Why the bridge eased out, in words.
pub fn reason(r: Reason) -> String {
    let axis = |j: u8| {
        nod_core::Axis::ALL
            .get(usize::from(j))
            .map_or("?", |a| a.name())
    };
    match r {
        Reason::Asked => "eased out as asked".into(),
        Reason::HostSilent => "its watchdog fired: the host went silent".into(),
        Reason::ServoRefused { joint, code } => {
            format!(
                "the {} servo refused a packet (status error {code})",
                axis(joint)
            )
        }
        Reason::ServoAlert { joint } => format!("the {} servo raised its alert bit", axis(joint)),
        Reason::ServoSilent { joint } => format!("the {} servo stopped answering", axis(joint)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serialport::{SerialPort, TTYPort};

    /// A pty whose far end answers every Hello with link version `version` (none: silent).
    fn fake_bridge(version: Option<u16>) -> (String, std::thread::JoinHandle<()>) {
        let (mut master, slave) = TTYPort::pair().expect("pty");
        let path = slave.name().expect("pty name");
        drop(slave);
        master
            .set_timeout(Duration::from_millis(50))
            .expect("timeout");
        let answer = std::thread::spawn(move || {
            let mut rx = Receiver::<ToBridge>::new();
            let mut buf = [0u8; 256];
            let until = Instant::now() + Duration::from_secs(2);
            while Instant::now() < until {
                let n = master.read(&mut buf).unwrap_or(0);
                for &b in &buf[..n] {
                    if let (Some((_, ToBridge::Hello { .. })), Some(v)) = (rx.push(b), version) {
                        let mut out = [0u8; MAX_FRAME];
                        let n = link::encode(1, &ToHost::Hello { version: v }, &mut out)
                            .expect("encode");
                        master.write_all(&out[..n]).expect("answer");
                    }
                }
            }
        });
        (path, answer)
    }

    #[test]
    fn a_bridge_on_another_link_version_is_refused_saying_what_to_do() {
        let (path, fake) = fake_bridge(Some(link::VERSION + 1));
        let e = Bridge::open(&path, 1_000_000).expect_err("refused");
        assert!(matches!(e, BusError::BridgeVersion(_)), "{e:?}");
        let said = e.to_string();
        assert!(
            said.contains(&format!("link version {}", link::VERSION + 1)) && said.contains("flash"),
            "{said}"
        );
        fake.join().expect("fake bridge");
    }

    #[test]
    fn a_port_where_no_bridge_answers_is_a_clear_error_and_one_that_does_opens() {
        let (path, fake) = fake_bridge(None);
        let e = Bridge::open(&path, 1_000_000).expect_err("nobody answers");
        assert!(
            matches!(
                e,
                BusError::BridgeSilent {
                    waited_ms: 1500,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("nod sim --bridge"), "{e}");
        fake.join().expect("fake bridge");
        let (path, fake) = fake_bridge(Some(link::VERSION));
        let b = Bridge::open(&path, 1_000_000).expect("the same version opens");
        assert_eq!(b.version(), link::VERSION);
        fake.join().expect("fake bridge");
    }
}
