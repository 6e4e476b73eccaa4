//! Offscreen rendering without a GPU: the camera frames the head, the picture changes when the
//! head turns, and the MP4 carries the speech.

use nod_sim::render::{Camera, Look, Video};

const LOOK: Look = Look {
    width: 320,
    height: 240,
    fast: true,
};

/// Mean absolute difference of two RGB frames, 0–255.
fn difference(a: &[u8], b: &[u8]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| f64::from(x.abs_diff(*y)))
        .sum::<f64>()
        / a.len() as f64
}

#[test]
fn the_camera_sees_the_head_and_sees_it_move() {
    let mut cam = Camera::new(LOOK).expect("EGL renderer");
    let neutral = cam.frame([0.0; 3]).expect("frame").to_vec();
    assert_eq!(neutral.len(), 320 * 240 * 3);
    // The head (light shell) fills the middle of the picture, not the edges.
    let px = |f: &[u8], x: usize, y: usize| {
        let i = (y * 320 + x) * 3;
        [f[i], f[i + 1], f[i + 2]]
    };
    let distinct = (0..240)
        .step_by(8)
        .flat_map(|y| (0..320).step_by(8).map(move |x| (x, y)))
        .map(|(x, y)| px(&neutral, x, y))
        .collect::<std::collections::HashSet<_>>()
        .len();
    assert!(
        distinct > 10,
        "a scene, not a blank image: {distinct} colours"
    );
    let turned = cam.frame([0.0, 30.0, 0.0]).expect("frame").to_vec();
    let nodded = cam.frame([20.0, 0.0, 0.0]).expect("frame").to_vec();
    let again = cam.frame([0.0; 3]).expect("frame").to_vec();
    assert!(difference(&neutral, &turned) > 1.0, "a yaw turn shows");
    assert!(difference(&neutral, &nodded) > 1.0, "a nod shows");
    assert_eq!(neutral, again, "the same pose renders the same picture");
    let dir = tempfile::tempdir().expect("tempdir");
    let png = dir.path().join("frame.png");
    cam.save_png(&png).expect("png");
    assert_eq!(&std::fs::read(&png).expect("read")[1..4], b"PNG");
}

#[test]
fn an_mp4_with_the_speech_is_written_whole_or_not_at_all() {
    let mut cam = Camera::new(LOOK).expect("EGL renderer");
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("head.mp4");
    let wav =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/speech/arctic_a0007.wav");
    let mut video = Video::start(&out, LOOK, 25, Some(&wav)).expect("ffmpeg");
    for k in 0..50 {
        let t = f64::from(k) / 25.0;
        let frame = cam.frame([10.0 * (t * 6.0).sin(), 20.0 * (t * 2.0).sin(), 0.0]);
        video.push(frame.expect("frame")).expect("push");
    }
    assert!(!out.exists(), "not there before it is complete");
    video.finish().expect("finish");
    let probe = std::process::Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-show_entries",
            "stream=codec_type,codec_name",
        ])
        .args(["-of", "csv=p=0"])
        .arg(&out)
        .output()
        .expect("ffprobe");
    let streams = String::from_utf8_lossy(&probe.stdout);
    assert!(streams.contains("h264,video"), "{streams}");
    assert!(streams.contains("aac,audio"), "{streams}");

    // Abandoned half-way: nothing is left behind.
    let out2 = dir.path().join("abandoned.mp4");
    let mut video = Video::start(&out2, LOOK, 25, None).expect("ffmpeg");
    video
        .push(cam.frame([0.0; 3]).expect("frame"))
        .expect("push");
    drop(video);
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .expect("dir")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert_eq!(left.len(), 1, "only the finished video: {left:?}");
}

#[test]
fn sizes_beyond_the_offscreen_buffer_are_refused() {
    let err = Camera::new(Look {
        width: 4000,
        height: 240,
        fast: true,
    })
    .expect_err("too wide");
    assert!(err.to_string().contains("4000×240"), "{err}");
}
