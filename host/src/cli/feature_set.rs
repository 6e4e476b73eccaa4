//! `--features NAME`: which front end a command extracts, trains or evaluates on.

use nod::features::FeatureConfig;

/// The named feature configurations.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum FeatureSet {
    /// The paper's 42 features, nod's standard settings (19 frames of lookahead).
    #[default]
    Standard,
    /// The paper's features with 3 frames of lookahead.
    LowLatency,
    /// The prosody filter bank with 100 ms of lookahead (files).
    Prosody,
    /// The prosody filter bank with no lookahead (live audio).
    ProsodyLive,
    /// The bank's slower averages and the frame's spectrum, 100 ms of lookahead (files).
    Blend,
    /// The blend with no lookahead (live audio).
    BlendLive,
}

impl FeatureSet {
    /// Its configuration.
    pub fn config(self) -> FeatureConfig {
        match self {
            Self::Standard => FeatureConfig::default(),
            Self::LowLatency => FeatureConfig::low_latency(),
            Self::Prosody => FeatureConfig::prosody(),
            Self::ProsodyLive => FeatureConfig::prosody_live(),
            Self::Blend => FeatureConfig::blend(),
            Self::BlendLive => FeatureConfig::blend_live(),
        }
    }

    /// `--features`, with the older `--low-latency` flag as a synonym of `low-latency`.
    pub fn or_low_latency(self, low_latency: bool) -> Self {
        if low_latency { Self::LowLatency } else { self }
    }
}
