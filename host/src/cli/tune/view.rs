//! The page's picture of the head: the simulated head's model (MuJoCo, offscreen) posed at
//! the present angles read from the servos, as PNG frames, about ten a second while it
//! moves. The same picture for a real robot as for the simulated one: it shows what the
//! servos report, not what was asked.

use bytes::Bytes;
use nod::tune::live::Watch;
use nod_sim::render::{Camera, Look};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;
use tokio::sync::watch;

/// Frame size, pixels.
pub const SIZE: (u32, u32) = (480, 360);

/// Starts rendering on a thread of its own (the GL context belongs to it); the receiver gets
/// the latest frame. Rendering that cannot start (no EGL) leaves the page without a picture
/// and says why; the head is unaffected.
pub fn start(present: Watch, quit: Arc<AtomicBool>) -> watch::Receiver<Option<Bytes>> {
    let (tx, rx) = watch::channel(None);
    let spawned = std::thread::Builder::new()
        .name("nod-tune-view".into())
        .spawn(move || render(&present, &quit, &tx));
    if let Err(e) = spawned {
        eprintln!("nod tune: no picture of the head: {e}");
    }
    rx
}

fn render(present: &Watch, quit: &AtomicBool, tx: &watch::Sender<Option<Bytes>>) {
    let look = Look {
        width: SIZE.0,
        height: SIZE.1,
        fast: true,
    };
    let mut camera = match Camera::new(look) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("nod tune: no picture of the head: {e}");
            return;
        }
    };
    let mut shown = [f32::NAN; 3];
    while !quit.load(Ordering::Relaxed) {
        let at = present.status().present_deg;
        let moved = at
            .iter()
            .zip(&shown)
            .any(|(a, b)| (a - b).abs() > 0.05 || b.is_nan());
        if at.iter().all(|a| a.is_finite()) && moved {
            let frame = camera
                .frame(at.map(f64::from))
                .map_err(|e| e.to_string())
                .and_then(|rgb| png(rgb, look));
            match frame {
                Ok(frame) => {
                    tx.send_replace(Some(frame));
                    shown = at;
                }
                Err(e) => {
                    eprintln!("nod tune: the picture of the head stopped: {e}");
                    return;
                }
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn png(rgb: &[u8], look: Look) -> Result<Bytes, String> {
    let mut out = Vec::with_capacity(rgb.len() / 4);
    let mut encoder = png::Encoder::new(&mut out, look.width, look.height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder
        .write_header()
        .and_then(|mut w| w.write_image_data(rgb))
        .map_err(|e| e.to_string())?;
    Ok(Bytes::from(out))
}
