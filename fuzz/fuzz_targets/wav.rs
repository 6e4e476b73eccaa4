//! Any bytes as a WAV file: decoded to 16 kHz and through the features, or a clear error.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::io::Write;

fuzz_target!(|data: &[u8]| {
    let mut f = tempfile::NamedTempFile::new_in("/dev/shm").expect("tmp");
    f.write_all(data).expect("write");
    if let Ok(samples) = nod::audio::SpeechFile::read_all(f.path()) {
        assert!(samples.iter().all(|s| s.is_finite()));
        // Cap the work: a header may declare hours of audio at a low rate.
        let head = &samples[..samples.len().min(16_000)];
        if let Ok(frames) = nod::features::extract(head, &nod::features::FeatureConfig::default()) {
            for fr in frames {
                assert!(fr.features.iter().all(|v| v.is_finite()), "{fr:?}");
            }
        }
    }
});
