//! Seeing the simulated head: offscreen rendering (EGL; Mesa's llvmpipe without a GPU) from the
//! MJCF's `front` camera, PNG frames, and an MP4 with the speech muxed in by ffmpeg.

use crate::head::{HEAD_MJCF, Head, HeadError};
use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

/// Why a picture or video could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The head model.
    #[error(transparent)]
    Head(#[from] HeadError),
    /// MuJoCo's renderer (no EGL, size beyond the offscreen buffer…).
    #[error("rendering: {0}")]
    Renderer(String),
    /// Size outside 16..=1280 × 16..=720.
    #[error("image size {0}×{1} is outside 16..=1280 × 16..=720")]
    Size(u32, u32),
    /// ffmpeg is missing or failed.
    #[error("ffmpeg: {0}")]
    Ffmpeg(String),
    /// Writing a file.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// OS error.
        error: std::io::Error,
    },
}

fn renderer_error(e: impl std::fmt::Debug) -> RenderError {
    RenderError::Renderer(format!("{e:?}"))
}

/// How pictures look.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Look {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Fast visual settings: no shadows, no multisampling (several times faster in software).
    pub fast: bool,
}

/// The head model as rendered: the bundled MJCF, with shadows and multisampling off when fast.
fn mjcf(fast: bool) -> String {
    if !fast {
        return HEAD_MJCF.to_string();
    }
    HEAD_MJCF
        .replace(
            r#"<quality shadowsize="2048"/>"#,
            r#"<quality shadowsize="0" offsamples="0"/>"#,
        )
        .replace(
            r#"<light name="key""#,
            r#"<light castshadow="false" name="key""#,
        )
}

/// A camera on a head of its own, posed frame by frame.
pub struct Camera {
    head: Head,
    renderer: MjRenderer,
    look: Look,
}

impl std::fmt::Debug for Camera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Camera").field("look", &self.look).finish()
    }
}

impl Camera {
    /// A camera framing the head from the front at a slight angle. Creates a GL context, which
    /// belongs to this thread.
    pub fn new(look: Look) -> Result<Self, RenderError> {
        if !(16..=1280).contains(&look.width) || !(16..=720).contains(&look.height) {
            return Err(RenderError::Size(look.width, look.height));
        }
        let head = Head::from_mjcf(&mjcf(look.fast))?;
        let cam = head
            .model()
            .name_to_id(MjtObjBase::mjOBJ_CAMERA, "front")
            .ok_or(HeadError::Missing {
                kind: "camera",
                name: "front",
            })?;
        let renderer = MjRenderer::builder()
            .width(look.width)
            .height(look.height)
            .camera(MjvCamera::new_fixed(cam))
            .build(head.model())
            .map_err(renderer_error)?;
        Ok(Self {
            head,
            renderer,
            look,
        })
    }

    /// How pictures look.
    pub fn look(&self) -> Look {
        self.look
    }

    /// Renders the head at these joint angles (pitch, yaw, roll, degrees); returns the RGB
    /// pixels, top row first.
    pub fn frame(&mut self, angles_deg: [f64; 3]) -> Result<&[u8], RenderError> {
        self.head.place(angles_deg.map(f64::to_radians));
        self.renderer
            .sync_data(self.head.data_mut())
            .map_err(renderer_error)?;
        self.renderer.render().map_err(renderer_error)?;
        self.renderer
            .rgb_flat()
            .ok_or_else(|| RenderError::Renderer("no RGB buffer".into()))
    }

    /// Saves the last frame as a PNG.
    pub fn save_png(&self, path: &Path) -> Result<(), RenderError> {
        self.renderer.save_rgb(path).map_err(renderer_error)
    }
}

/// An MP4 being encoded by ffmpeg from raw frames, with optional audio. Written to a
/// temporary name and renamed when complete, so a failed run leaves no half-written video.
pub struct Video {
    child: Option<Child>,
    stdin: Option<ChildStdin>,
    partial: PathBuf,
    path: PathBuf,
}

impl Video {
    /// Starts encoding `width`×`height` RGB frames at `fps` into `path`, with `audio` (any file
    /// ffmpeg reads, e.g. the speech WAV) muxed in.
    pub fn start(
        path: &Path,
        look: Look,
        fps: u32,
        audio: Option<&Path>,
    ) -> Result<Self, RenderError> {
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        let partial = path.with_file_name(format!(".{name}.partial"));
        let mut cmd = Command::new("ffmpeg");
        cmd.args([
            "-y",
            "-loglevel",
            "error",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
        ])
        .args(["-s", &format!("{}x{}", look.width, look.height)])
        .args(["-r", &fps.to_string(), "-i", "-"]);
        if let Some(a) = audio {
            cmd.arg("-i").arg(a).args(["-c:a", "aac", "-b:a", "128k"]);
        }
        cmd.args([
            "-c:v", "libx264", "-preset", "veryfast", "-pix_fmt", "yuv420p",
        ])
        .args(["-movflags", "+faststart", "-f", "mp4"])
        .arg(&partial)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
        let mut child = cmd.spawn().map_err(|e| {
            RenderError::Ffmpeg(format!(
                "cannot run ffmpeg ({e}); scripts/setup installs it"
            ))
        })?;
        let stdin = child.stdin.take();
        Ok(Self {
            child: Some(child),
            stdin,
            partial,
            path: path.to_path_buf(),
        })
    }

    /// Adds one frame.
    pub fn push(&mut self, rgb: &[u8]) -> Result<(), RenderError> {
        let Some(stdin) = self.stdin.as_mut() else {
            return Err(RenderError::Ffmpeg("already finished".into()));
        };
        stdin
            .write_all(rgb)
            .map_err(|e| RenderError::Ffmpeg(format!("ffmpeg stopped reading frames: {e}")))
    }

    /// Finishes the file.
    pub fn finish(mut self) -> Result<(), RenderError> {
        drop(self.stdin.take());
        let Some(child) = self.child.take() else {
            return Err(RenderError::Ffmpeg("already finished".into()));
        };
        let out = child
            .wait_with_output()
            .map_err(|e| RenderError::Ffmpeg(e.to_string()))?;
        if !out.status.success() {
            let _ = std::fs::remove_file(&self.partial);
            return Err(RenderError::Ffmpeg(
                String::from_utf8_lossy(&out.stderr).trim().to_string(),
            ));
        }
        std::fs::rename(&self.partial, &self.path).map_err(|error| RenderError::Io {
            path: self.path.clone(),
            error,
        })
    }
}

impl Drop for Video {
    fn drop(&mut self) {
        // Abandoned (an error upstream): stop ffmpeg and remove the partial file.
        if let Some(mut child) = self.child.take() {
            drop(self.stdin.take());
            let _ = child.kill();
            let _ = child.wait();
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}
