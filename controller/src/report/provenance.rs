//! Where a result came from, recorded in `summary.json`: the fully resolved
//! configuration, the command line, the program's version and commit, the
//! FMUs' identities (GUID and SHA-256 of the archive), the shots used and
//! the start time.

use std::io::Read as _;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::experiment::Experiment;
use crate::run::limits::Estimate;

/// The git commit the program was built from (`unknown` when it was built
/// outside a git checkout; `QIMPC_GIT_HASH` at build time overrides).
pub const GIT_HASH: &str = match option_env!("QIMPC_GIT_HASH") {
    Some(h) => h,
    None => "unknown",
};

/// The program's version.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// An FMU as it was used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FmuIdentity {
    /// The path given.
    pub path: String,
    /// `modelName`.
    pub model_name: String,
    /// `guid`.
    pub guid: String,
    /// SHA-256 of the archive (of a folder FMU: of its files' relative
    /// paths and contents, in sorted order), hex.
    pub sha256: String,
}

/// The shots derived from Hoeffding's bound.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HoeffdingShots {
    /// Accuracy of each readout.
    pub epsilon: f64,
    /// Failure probability.
    pub delta: f64,
}

/// Where a result came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// Start time of the run (RFC 3339, UTC).
    pub started: String,
    /// The command line, one argument per entry.
    pub command_line: Vec<String>,
    /// The program's version.
    pub qimpc_version: String,
    /// The git commit it was built from, or `unknown`.
    pub git_hash: String,
    /// The experiment TOML read, if any.
    pub config_file: Option<String>,
    /// The plant FMU.
    pub plant: FmuIdentity,
    /// The prediction model's FMU, when it is another one (`--model`).
    pub model: Option<FmuIdentity>,
    /// Shots per circuit execution actually used (0: exact).
    pub shots: u64,
    /// Where the shots came from, when derived from epsilon and delta.
    pub shots_from: Option<HoeffdingShots>,
    /// The saved policy the run started from (`--init-policy`,
    /// `evaluate --policy`), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_policy: Option<String>,
    /// Whether the size limits were lifted (`--allow-large`).
    pub allow_large: bool,
    /// The run's estimated cost.
    pub estimate: Estimate,
    /// The fully resolved configuration: every key, after the flags.
    pub config: Experiment,
}

/// The current time, RFC 3339 UTC to the second.
pub fn now() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()
}

fn hash_file(hasher: &mut Sha256, path: &Path) -> std::io::Result<()> {
    let mut f = std::fs::File::open(path)?;
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            return Ok(());
        }
        hasher.update(&buf[..n]);
    }
}

fn hash_folder(hasher: &mut Sha256, root: &Path, dir: &Path) -> std::io::Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)?.collect::<Result<_, _>>()?;
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let path = e.path();
        let kind = e.file_type()?;
        let rel = path.strip_prefix(root).unwrap_or(&path);
        if kind.is_dir() {
            hash_folder(hasher, root, &path)?;
        } else if kind.is_file() {
            hasher.update(rel.to_string_lossy().as_bytes());
            hasher.update([0]);
            hasher.update(e.metadata()?.len().to_le_bytes());
            hash_file(hasher, &path)?;
        }
    }
    Ok(())
}

/// SHA-256 (hex) of a file, or of a folder's files (relative path, length
/// and contents of each, in sorted order; links skipped).
pub fn sha256(path: &Path) -> std::io::Result<String> {
    let mut hasher = Sha256::new();
    if std::fs::metadata(path)?.is_dir() {
        hash_folder(&mut hasher, path, path)?;
    } else {
        hash_file(&mut hasher, path)?;
    }
    Ok(hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_a_file_is_the_standard_one() {
        let p = std::env::temp_dir().join(format!("qimpc-sha-{}", std::process::id()));
        std::fs::write(&p, "abc").unwrap();
        assert_eq!(
            sha256(&p).unwrap(),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        std::fs::remove_file(&p).unwrap();
        assert!(now().ends_with('Z') && now().len() == 20, "{}", now());
    }
}
