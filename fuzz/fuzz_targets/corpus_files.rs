//! Any bytes as a corpus head track (CSV) and as a manifest (TSV): parsed or a clear error.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(pose) = nod::corpus::parse_pose(data) {
        assert!(pose.times_s.windows(2).all(|w| w[0] < w[1]));
        let _ = pose.at(pose.duration_s() / 2.0);
    }
    if let Ok(rows) = nod::corpus::parse_manifest(data, Path::new("MANIFEST.tsv")) {
        for (i, r) in rows.iter().enumerate() {
            assert!(!r.clip.is_empty() && rows[..i].iter().all(|o| o.clip != r.clip));
            assert!(r.group.as_ref().is_none_or(|g| !g.is_empty()));
        }
    }
});
