//! Audio onsets for the beat-consistency score: librosa 0.11's `onset_detect`, with its defaults
//! for the onset envelope and the peak picker, at nod's 10 ms hop.
//!
//! EMAGE/BEAT score gesture beats against librosa onsets; so does nod, with the same algorithm
//! reimplemented (and checked frame for frame against librosa in `tests/metrics.rs`, fixture
//! `tests/fixtures/motion/make_motion_fixture.py`):
//! - power spectrogram: periodic Hann window of 400 samples centred in a 512-point frame, hop
//!   160 (librosa `stft(center=False)`), 16 kHz;
//! - 40 mel bands over 0–8 kHz (`filters.mel(htk=True, norm=None)`: HTK mel corners, triangles
//!   linear in Hz), then `power_to_db` (ref 1, floor 1e-10, top 80 dB);
//! - onset strength: mean over bands of the positive first difference (lag 1, no maximum
//!   filter), 0 at frame 0;
//! - `peak_pick` on the envelope normalised to 0..1: a local maximum over the previous 30 ms,
//!   at least 0.07 above the mean of ±100 ms, then 30 ms without another onset.

use realfft::RealFftPlanner;

/// Sample rate the detector works at.
const RATE_HZ: f64 = 16_000.0;
/// FFT size.
const N_FFT: usize = 512;
/// Analysis window inside the FFT frame.
const WINDOW: usize = 400;
/// Hop between frames.
const HOP: usize = 160;
/// Mel bands.
const N_MELS: usize = 40;

fn hz_to_mel(f: f64) -> f64 {
    2595.0 * (1.0 + f / 700.0).log10()
}

fn mel_to_hz(m: f64) -> f64 {
    700.0 * (10f64.powf(m / 2595.0) - 1.0)
}

/// librosa's mel filterbank, `N_MELS × (N_FFT/2 + 1)`.
fn mel_filters() -> Vec<Vec<f64>> {
    let bins = N_FFT / 2 + 1;
    let top = hz_to_mel(RATE_HZ / 2.0);
    let corners: Vec<f64> = (0..N_MELS + 2)
        .map(|i| mel_to_hz(top * i as f64 / (N_MELS + 1) as f64))
        .collect();
    let freq = |b: usize| RATE_HZ / 2.0 * b as f64 / (bins - 1) as f64;
    (0..N_MELS)
        .map(|i| {
            (0..bins)
                .map(|b| {
                    let lower = (freq(b) - corners[i]) / (corners[i + 1] - corners[i]);
                    let upper = (corners[i + 2] - freq(b)) / (corners[i + 2] - corners[i + 1]);
                    lower.min(upper).max(0.0)
                })
                .collect()
        })
        .collect()
}

/// Onset strength per frame (frame `t` covers samples `160 t .. 160 t + 512`).
pub fn onset_strength(audio: &[f32]) -> Vec<f64> {
    if audio.len() < N_FFT {
        return vec![];
    }
    let frames = (audio.len() - N_FFT) / HOP + 1;
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(N_FFT);
    let (mut input, mut spectrum) = (fft.make_input_vec(), fft.make_output_vec());
    let pad = (N_FFT - WINDOW) / 2;
    let window: Vec<f64> = (0..WINDOW)
        .map(|n| 0.5 - 0.5 * (std::f64::consts::TAU * n as f64 / WINDOW as f64).cos())
        .collect();
    let filters = mel_filters();
    let mut db: Vec<[f64; N_MELS]> = Vec::with_capacity(frames);
    for t in 0..frames {
        input.fill(0.0);
        let start = t * HOP;
        for (n, w) in window.iter().enumerate() {
            input[pad + n] = f64::from(audio[start + pad + n]) * w;
        }
        // The buffers have the planner's own sizes, so the transform cannot fail.
        if fft.process(&mut input, &mut spectrum).is_err() {
            return vec![];
        }
        let power: Vec<f64> = spectrum.iter().map(|c| c.norm_sqr()).collect();
        db.push(std::array::from_fn(|m| {
            let s: f64 = filters[m].iter().zip(&power).map(|(w, p)| w * p).sum();
            10.0 * s.max(1e-10).log10()
        }));
    }
    let top = db.iter().flatten().fold(f64::MIN, |a, &b| a.max(b));
    for row in &mut db {
        for v in row.iter_mut() {
            *v = v.max(top - 80.0);
        }
    }
    std::iter::once(0.0)
        .chain(db.windows(2).map(|w| {
            (0..N_MELS)
                .map(|m| (w[1][m] - w[0][m]).max(0.0))
                .sum::<f64>()
                / N_MELS as f64
        }))
        .collect()
}

/// librosa's `util.peak_pick` with `onset_detect`'s defaults at a 10 ms hop.
fn peak_pick(x: &[f64]) -> Vec<usize> {
    const PRE_MAX: usize = 3;
    const POST_MAX: usize = 1;
    const PRE_AVG: usize = 10;
    const POST_AVG: usize = 11;
    const WAIT: usize = 3;
    const DELTA: f64 = 0.07;
    let n = x.len();
    let max_of = |w: &[f64]| w.iter().fold(f64::MIN, |a, &b| a.max(b));
    let mean_of = |w: &[f64]| w.iter().sum::<f64>() / w.len() as f64;
    let mut peaks = Vec::new();
    if n == 0 {
        return peaks;
    }
    let mut i = 1;
    if x[0] >= max_of(&x[..POST_MAX.min(n)]) && x[0] >= mean_of(&x[..POST_AVG.min(n)]) + DELTA {
        peaks.push(0);
        i = WAIT + 1;
    }
    while i < n {
        let local_max = x[i] == max_of(&x[i.saturating_sub(PRE_MAX)..(i + POST_MAX).min(n)]);
        if local_max
            && x[i] >= mean_of(&x[i.saturating_sub(PRE_AVG)..(i + POST_AVG).min(n)]) + DELTA
        {
            peaks.push(i);
            i += WAIT + 1;
        } else {
            i += 1;
        }
    }
    peaks
}

/// Onset frames of 16 kHz `audio` (librosa `onset_detect(units="frames")`).
pub fn onset_frames(audio: &[f32]) -> Vec<usize> {
    let env = onset_strength(audio);
    let lo = env.iter().fold(f64::MAX, |a, &b| a.min(b));
    let shifted: Vec<f64> = env.iter().map(|v| v - lo).collect();
    let hi = shifted.iter().fold(0.0f64, |a, &b| a.max(b));
    if !(hi > 0.0 && hi.is_finite()) {
        return vec![];
    }
    let norm: Vec<f64> = shifted
        .iter()
        .map(|v| v / (hi + f64::MIN_POSITIVE))
        .collect();
    peak_pick(&norm)
}

/// Onset times of 16 kHz `audio`, seconds: each onset frame's centre.
pub fn onset_times_s(audio: &[f32]) -> Vec<f64> {
    onset_frames(audio)
        .into_iter()
        .map(|t| (t * HOP + N_FFT / 2) as f64 / RATE_HZ)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clicks_in_silence_are_found_where_they_are() {
        let mut audio = vec![0.0f32; 16_000 * 2];
        for &at in &[4_000usize, 12_000, 20_000] {
            for (i, s) in audio[at..at + 1600].iter_mut().enumerate() {
                *s = 0.5 * (-(i as f32) / 100.0).exp() * (i as f32 * 0.9).sin();
            }
        }
        let t = onset_times_s(&audio);
        assert_eq!(t.len(), 3, "{t:?}");
        for (got, want) in t.iter().zip([0.25, 0.75, 1.25]) {
            assert!((got - want).abs() < 0.03, "{got} vs {want}");
        }
        assert!(onset_times_s(&vec![0.0; 16_000]).is_empty());
        assert!(onset_times_s(&[0.1; 100]).is_empty());
    }
}
