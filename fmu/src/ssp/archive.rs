//! The `.ssp` archive: `SystemStructure.ssd` and the components' FMUs
//! under `resources/`.

use std::collections::{HashMap, HashSet};
use std::fs::File;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::{SSD_FILE, SspError, SystemStructure, parse_ssd, write_ssd};
use crate::host::Fmu;

/// Writes the archive `out`: the SSD of `system` and each `(source, file)`
/// of `fmus` (a component's `source` and the FMU to store there), through
/// a temporary name.
pub fn write_ssp(
    out: &Path,
    system: &SystemStructure,
    fmus: &[(String, PathBuf)],
) -> Result<(), SspError> {
    let io = |path: &Path, source| SspError::Io {
        path: path.to_path_buf(),
        source,
    };
    let zerr = |e: zip::result::ZipError| SspError::Archive {
        path: out.to_path_buf(),
        message: e.to_string(),
    };
    let given: HashSet<&str> = fmus.iter().map(|(s, _)| s.as_str()).collect();
    for c in &system.components {
        if !given.contains(c.source.as_str()) {
            return Err(SspError::System(format!(
                "component `{}`: no FMU given for its source {}",
                c.name, c.source
            )));
        }
    }
    // Removed on every error path (a full disk) by the guard's drop.
    let (staged, file) =
        crate::output::Staged::create(out).map_err(|e| io(&crate::output::temp_path(out), e))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default())
        .unix_permissions(0o644);
    zip.start_file(SSD_FILE, opts).map_err(zerr)?;
    zip.write_all(write_ssd(system).as_bytes())
        .map_err(|e| io(out, e))?;
    // FMUs are zip archives already: stored, not compressed again.
    let stored = opts.compression_method(zip::CompressionMethod::Stored);
    for (source, path) in fmus {
        check_source(source).map_err(SspError::System)?;
        let bytes = std::fs::read(path).map_err(|e| io(path, e))?;
        zip.start_file(source.as_str(), stored).map_err(zerr)?;
        zip.write_all(&bytes).map_err(|e| io(out, e))?;
    }
    zip.finish().map_err(zerr)?;
    staged.commit(out).map_err(|e| io(out, e))?;
    Ok(())
}

/// Whether the FMU may have one instance per process only.
fn once_per_process(fmu: &Fmu) -> bool {
    let md = fmu.description();
    if md.has_co_simulation {
        md.co_simulation.can_be_instantiated_only_once_per_process
    } else {
        md.model_exchange
            .as_ref()
            .is_some_and(|m| m.can_be_instantiated_only_once_per_process)
    }
}

/// A component source this crate reads: `resources/<plain name>`.
fn check_source(source: &str) -> Result<(), String> {
    let name = source.strip_prefix("resources/").unwrap_or("");
    if name.is_empty()
        || name.contains(['/', '\\', '\0'])
        || name.starts_with('.')
        || name.chars().any(char::is_control)
    {
        return Err(format!(
            "component source `{source}`: expected resources/<file name> inside the archive"
        ));
    }
    Ok(())
}

/// An opened SSP archive: its system and one opened FMU per component.
pub struct SspArchive {
    /// The system.
    pub system: SystemStructure,
    /// The FMU of each component, in the order of `system.components`
    /// (components naming the same source share one).
    pub fmus: Vec<Arc<Fmu>>,
    /// How many archives were copied out and opened: one per distinct source.
    pub unpacked: usize,
    /// Where the components' archives were copied out.
    _dir: tempfile::TempDir,
}

impl SspArchive {
    /// Reads the SSD of the archive `path` and opens the FMU of every
    /// component (each distinct source once, through [`Fmu::open`], with
    /// its checks; at most [`DEFAULT_MAX_UNPACKED_SIZE`] copied out in all).
    ///
    /// [`DEFAULT_MAX_UNPACKED_SIZE`]: crate::limits::DEFAULT_MAX_UNPACKED_SIZE
    pub fn open(path: &Path) -> Result<Self, SspError> {
        let arch = |message: String| SspError::Archive {
            path: path.to_path_buf(),
            message,
        };
        let file = File::open(path).map_err(|source| SspError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut zip =
            zip::ZipArchive::new(file).map_err(|e| arch(format!("not an SSP archive: {e}")))?;
        let text = {
            let entry = zip
                .by_name(SSD_FILE)
                .map_err(|_| arch(format!("no {SSD_FILE}")))?;
            let bytes =
                crate::limits::read_limited_from(entry, crate::limits::MAX_DESCRIPTION_SIZE)
                    .map_err(|e| arch(format!("{SSD_FILE}: {e}")))?;
            String::from_utf8(bytes).map_err(|_| arch(format!("{SSD_FILE} is not UTF-8")))?
        };
        let system = parse_ssd(&text, &format!("{}!{SSD_FILE}", path.display()))?;
        let dir = unpack_dir().map_err(|source| SspError::Io {
            path: std::env::temp_dir(),
            source,
        })?;
        // Each distinct source is copied out and opened once, however many
        // components name it; all of them together within one unpack limit.
        let limit = crate::limits::DEFAULT_MAX_UNPACKED_SIZE;
        let mut total = 0u64;
        let mut opened: HashMap<&str, (&str, Arc<Fmu>)> = HashMap::new();
        let mut fmus = Vec::with_capacity(system.components.len());
        for c in &system.components {
            check_source(&c.source).map_err(&arch)?;
            if let Some((first, fmu)) = opened.get(c.source.as_str()) {
                if once_per_process(fmu) {
                    return Err(SspError::System(format!(
                        "components `{first}` and `{}` both run {}, whose FMU declares \
                         canBeInstantiatedOnlyOncePerProcess",
                        c.name, c.source
                    )));
                }
                fmus.push(Arc::clone(fmu));
                continue;
            }
            let mut entry = zip
                .by_name(&c.source)
                .map_err(|_| arch(format!("component `{}`: no entry {}", c.name, c.source)))?;
            let target = dir.path().join(format!("{}.fmu", opened.len()));
            let mut out = File::create(&target).map_err(|source| SspError::Io {
                path: target.clone(),
                source,
            })?;
            let room = limit - total;
            let n = std::io::copy(&mut (&mut entry).take(room + 1), &mut out)
                .map_err(|e| arch(format!("component `{}`: {}: {e}", c.name, c.source)))?;
            if n > room {
                return Err(arch(format!(
                    "component `{}`: {} takes the components' archives over {} in all",
                    c.name,
                    c.source,
                    crate::limits::bytes_text(limit)
                )));
            }
            total += n;
            drop(out);
            let fmu = Fmu::open(&target).map_err(|source| SspError::Fmu {
                component: c.name.clone(),
                source,
            })?;
            opened.insert(&c.source, (&c.name, Arc::clone(&fmu)));
            fmus.push(fmu);
        }
        let unpacked = opened.len();
        Ok(Self {
            system,
            fmus,
            unpacked,
            _dir: dir,
        })
    }
}

/// A new unpack folder `qimpc-ssp-<pid>-*` in the temporary directory: what
/// a crashed process leaves is swept at the next start (`host::sweep`).
fn unpack_dir() -> std::io::Result<tempfile::TempDir> {
    tempfile::Builder::new()
        .prefix(&format!("qimpc-ssp-{}-", std::process::id()))
        .tempdir()
}

#[cfg(test)]
mod tests {
    /// The unpack folder names this process, so that `host::sweep` tells a
    /// dead process's leftovers from a live one's.
    #[test]
    fn the_unpack_folder_names_the_process() {
        let dir = super::unpack_dir().unwrap();
        let name = dir.path().file_name().unwrap().to_str().unwrap();
        assert_eq!(
            crate::host::sweep::owner_pid(name),
            Some(std::process::id()),
            "{name}"
        );
    }
}
