//! What every model file shares, network and trajectory HMM alike: the format/version
//! envelope, the CRC-64 of the content, and the errors a file can be refused with.

use std::path::{Path, PathBuf};

/// The key of the checksum in a model file.
pub(crate) const CHECKSUM_KEY: &str = "checksum_crc64";

/// CRC-64/XZ of the file's content without its checksum, as compact JSON with sorted keys
/// (serde_json's map order), so formatting and key order do not matter, values do.
pub(crate) fn content_checksum(value: &serde_json::Value) -> String {
    let mut v = value.clone();
    if let Some(map) = v.as_object_mut() {
        map.remove(CHECKSUM_KEY);
    }
    let crc = crc::Crc::<u64>::new(&crc::CRC_64_XZ);
    format!("{:016x}", crc.checksum(v.to_string().as_bytes()))
}

/// A model file that cannot be used, and why.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// Cannot read or write the file.
    #[error("model {path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// OS error.
        error: std::io::Error,
    },
    /// Not JSON, or truncated.
    #[error("model {path}: not a readable model file ({detail})")]
    Parse {
        /// The file.
        path: PathBuf,
        /// serde_json's message (line, column).
        detail: String,
    },
    /// Another format, or another version of this one.
    #[error("model {path}: format {found} is not {expected}")]
    Incompatible {
        /// The file.
        path: PathBuf,
        /// What the file says it is.
        found: String,
        /// What this build reads there.
        expected: String,
    },
    /// Fields disagree with each other (sizes, activations, checksum).
    #[error("model {path}: {detail}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

/// The file's text with the checksum of its content added. The content is taken through its
/// own text first, so the checksum is of the numbers as written (f32 printed shortest), which
/// is what loading reads back.
pub(crate) fn with_checksum(file: &impl serde::Serialize) -> Result<String, serde_json::Error> {
    let mut value: serde_json::Value = serde_json::from_str(&serde_json::to_string(file)?)?;
    let sum = content_checksum(&value);
    if let Some(map) = value.as_object_mut() {
        map.insert(CHECKSUM_KEY.into(), sum.into());
    }
    serde_json::to_string_pretty(&value)
}

/// Reads a model file's text (any kind: the caller looks at its `format`).
pub(crate) fn read_text(path: &Path) -> Result<String, ModelError> {
    std::fs::read_to_string(path).map_err(|error| ModelError::Io {
        path: path.to_path_buf(),
        error,
    })
}

/// Parses model JSON and checks it is `format` at `version`.
pub(crate) fn parse_envelope(
    text: &str,
    path: &Path,
    format: &str,
    version: u32,
) -> Result<serde_json::Value, ModelError> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| ModelError::Parse {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })?;
    let found_format = value
        .get("format")
        .and_then(|v| v.as_str())
        .unwrap_or("(none)");
    let found_version = value.get("version").and_then(|v| v.as_u64());
    if found_format != format || found_version != Some(u64::from(version)) {
        return Err(ModelError::Incompatible {
            path: path.to_path_buf(),
            found: format!(
                "{found_format} version {}",
                found_version.map_or("(none)".into(), |v| v.to_string())
            ),
            expected: format!("{format} version {version}"),
        });
    }
    Ok(value)
}

/// Whether the content matches its stated checksum (checked after the fields parse, so a
/// malformed field is reported as such).
pub(crate) fn verify_checksum(value: &serde_json::Value, path: &Path) -> Result<(), ModelError> {
    let stated = value
        .get(CHECKSUM_KEY)
        .and_then(|v| v.as_str())
        .unwrap_or("(none)")
        .to_string();
    let actual = content_checksum(value);
    if stated == actual {
        return Ok(());
    }
    Err(ModelError::Invalid {
        path: path.to_path_buf(),
        detail: format!(
            "the content does not match its checksum (damaged or edited): {CHECKSUM_KEY} is {stated}, the content's is {actual}"
        ),
    })
}
