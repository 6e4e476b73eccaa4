//! The safety bridge's firmware on QEMU's emulated MPS2-AN386, for `nod sim --bridge`: its
//! UART0 (the host link) on a new pty, its UART1 (the servo bus) on the simulated head's pty.

use anyhow::{Context, Result, bail};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Where `make firmware` puts the release ELF.
pub fn default_firmware() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../target/thumbv7em-none-eabihf/release/nod-bridge-mps2-an386")
}

/// The niceness QEMU's threads get: the emulated microcontroller stands for a processor of its
/// own, which nothing else on the robot's computer slows down. Not real-time: QEMU spins
/// while the firmware polls, and a spinning real-time thread would take a core.
const QEMU_NICE: i32 = -10;

/// Raises every thread of process `pid` (QEMU, once it runs: its vCPU thread exists) to
/// [`QEMU_NICE`].
fn boost(pid: u32) -> std::io::Result<()> {
    for task in std::fs::read_dir(format!("/proc/{pid}/task"))? {
        let tid = task?.file_name().to_string_lossy().parse::<i32>().ok();
        if let Some(tid) = tid.and_then(rustix::process::Pid::from_raw) {
            rustix::process::setpriority_process(Some(tid), QEMU_NICE)?;
        }
    }
    Ok(())
}

/// QEMU running the firmware; killed when dropped.
pub struct Firmware {
    qemu: Child,
    link: String,
}

impl Drop for Firmware {
    fn drop(&mut self) {
        let _ = self.qemu.kill();
        let _ = self.qemu.wait();
    }
}

impl Firmware {
    /// Boots `elf` with its servo UART on `bus` (a pty path).
    pub fn start(elf: &Path, bus: &Path) -> Result<Self> {
        if !elf.is_file() {
            bail!(
                "no bridge firmware at {}: `make firmware` builds it (or name an ELF with --firmware)",
                elf.display()
            );
        }
        // Through util-linux's setpriv, so QEMU dies with nod sim however nod sim ends (a
        // SIGKILL runs no destructor): the parent-death signal survives setpriv's exec.
        let mut qemu = Command::new("setpriv")
            .args(["--pdeathsig", "KILL", "--", "qemu-system-arm"])
            .args(["-M", "mps2-an386", "-nographic", "-monitor", "none"])
            .args(["-chardev", "pty,id=link"])
            .arg("-chardev")
            .arg(format!("serial,id=bus,path={}", bus.display()))
            .args([
                "-serial",
                "chardev:link",
                "-serial",
                "chardev:bus",
                "-kernel",
            ])
            .arg(elf)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| match e.kind() {
                std::io::ErrorKind::NotFound => {
                    anyhow::anyhow!("setpriv (util-linux) is not installed, which starts QEMU")
                }
                _ => anyhow::Error::new(e).context("starting qemu-system-arm"),
            })?;
        let stdout = qemu.stdout.take().context("QEMU's stdout")?;
        let mut stderr = qemu.stderr.take().context("QEMU's stderr")?;
        // QEMU (7.2) says on stdout where the pty is: "char device redirected to /dev/pts/N
        // (label link)"; what went wrong, on stderr.
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if let Some(path) = line
                    .strip_prefix("char device redirected to ")
                    .and_then(|r| r.strip_suffix(" (label link)"))
                {
                    let _ = tx.send(Ok(path.to_string()));
                }
            }
            let mut said = String::new();
            let _ = std::io::Read::read_to_string(&mut stderr, &mut said);
            let _ = tx.send(Err(said));
        });
        let deadline = Instant::now() + Duration::from_secs(10);
        let link = match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok(Ok(path)) => path,
            Ok(Err(said)) => {
                let _ = qemu.wait();
                bail!(
                    "QEMU stopped before the bridge's link was up: {}",
                    said.trim()
                )
            }
            Err(_) => {
                let _ = qemu.kill();
                bail!("QEMU did not open the bridge's link within 10 s")
            }
        };
        if let Err(e) = boost(qemu.id()) {
            eprintln!(
                "nod: QEMU keeps normal priority ({e}): on a busy computer the emulated \
                 bridge may then miss servo replies a real one would not; {}",
                nod::sched::HOW_TO_GRANT
            );
        }
        Ok(Self { qemu, link })
    }

    /// The host link's pty.
    pub fn link(&self) -> &str {
        &self.link
    }

    /// Whether QEMU still runs.
    pub fn is_running(&mut self) -> bool {
        matches!(self.qemu.try_wait(), Ok(None))
    }
}
