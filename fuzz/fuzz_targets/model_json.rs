//! Any text as a model file of either kind (network or trajectory HMM): a model that predicts
//! finite angles, or a clear error.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(model) = nod::model::Predictor::from_json(text, Path::new("fuzz.json")) {
        let frame = [[0.5f32; nod::features::FEATURE_DIM]; 12];
        let angles = model.predict_smoothed(&frame);
        assert_eq!(angles.len(), frame.len());
        for a in angles {
            assert!(a.iter().all(|v| v.is_finite()), "{a:?}");
        }
    }
});
