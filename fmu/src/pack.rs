//! The `.fmu` packager: a built plant library plus its
//! `modelDescription.xml` as a zip archive.
//!
//! The XML comes from the library itself (the `qimpc_model_description`
//! symbol that [`export_fmu!`](crate::export_fmu) emits), so the archive's
//! description and GUID always match its binary. Layout:
//!
//! ```text
//! <id>.fmu
//! ├── modelDescription.xml
//! └── binaries/linux64/<id>.so
//! ```

use std::ffi::{CStr, c_char};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::abi::CS_FUNCTION_NAMES;

/// What can go wrong while packaging.
#[derive(Debug, thiserror::Error)]
pub enum PackError {
    /// The library could not be loaded.
    #[error("cannot load {path}: {source}")]
    Load {
        /// The library.
        path: PathBuf,
        /// Why.
        source: libloading::Error,
    },
    /// The library lacks an entry point.
    #[error("{path} does not export {symbol}: is it built with fmu::export_fmu!?")]
    MissingSymbol {
        /// The library.
        path: PathBuf,
        /// The missing symbol.
        symbol: String,
    },
    /// The description is unusable.
    #[error("{path}: bad model description: {reason}")]
    Description {
        /// The library.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// Writing the archive failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The archive.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The zip writer failed.
    #[error("cannot write {path}: {source}")]
    Zip {
        /// The archive.
        path: PathBuf,
        /// Why.
        source: zip::result::ZipError,
    },
}

/// The symbol that returns the description (not an FMI function).
pub const DESCRIPTION_SYMBOL: &str = "qimpc_model_description";

/// The symbol that returns the Model Exchange description
/// ([`crate::export::model_description_me`]).
pub const ME_DESCRIPTION_SYMBOL: &str = "qimpc_model_description_me";

/// The platform folder of the binary inside the archive.
pub const PLATFORM: &str = "linux64";

fn load(library: &Path) -> Result<libloading::Library, PackError> {
    // SAFETY: loading runs the library's initialisers; the plant libraries
    // built by this workspace have none beyond the Rust runtime's.
    unsafe { libloading::Library::new(library) }.map_err(|source| PackError::Load {
        path: library.to_path_buf(),
        source,
    })
}

/// The FMI 2.0 Co-Simulation entry points (of [`CS_FUNCTION_NAMES`]) that
/// `library` does not export.
pub fn missing_entry_points(library: &Path) -> Result<Vec<&'static str>, PackError> {
    let lib = load(library)?;
    Ok(CS_FUNCTION_NAMES
        .iter()
        .copied()
        .filter(|name| {
            // SAFETY: only the address is looked up; the type is irrelevant.
            unsafe { lib.get::<*const ()>(name.as_bytes()) }.is_err()
        })
        .collect())
}

/// Reads `modelDescription.xml` out of a plant library.
pub fn model_description_of(library: &Path) -> Result<String, PackError> {
    description_from(library, DESCRIPTION_SYMBOL)
}

/// Reads the Model Exchange `modelDescription.xml` out of a plant library.
pub fn model_description_me_of(library: &Path) -> Result<String, PackError> {
    description_from(library, ME_DESCRIPTION_SYMBOL)
}

/// Packages `library` as a Model Exchange FMU with its ME description, as
/// `out_dir/<modelIdentifier>.fmu`.
pub fn package_me(library: &Path, out_dir: &Path) -> Result<PathBuf, PackError> {
    check_entry_points(library)?;
    let xml = model_description_me_of(library)?;
    package_with_description(library, &xml, out_dir)
}

fn description_from(library: &Path, symbol: &str) -> Result<String, PackError> {
    let lib = load(library)?;
    // SAFETY: the symbol, emitted by `export_fmu!`, has exactly this type.
    let f = unsafe { lib.get::<extern "C" fn() -> *const c_char>(symbol.as_bytes()) }.map_err(
        |_| PackError::MissingSymbol {
            path: library.to_path_buf(),
            symbol: symbol.into(),
        },
    )?;
    let p = f();
    if p.is_null() {
        return Err(PackError::Description {
            path: library.to_path_buf(),
            reason: "the library returned no description".into(),
        });
    }
    // SAFETY: non-null, NUL-terminated, static in the library, which is still
    // loaded; copied before it is unloaded.
    let xml = unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
    Ok(xml)
}

/// The value of attribute `name` on the first element `element` of `xml`
/// (enough for the XML this crate writes and for hand-written descriptions:
/// attributes separated by any whitespace; no entities, no single quotes).
pub fn attribute(xml: &str, element: &str, name: &str) -> Option<String> {
    let open = format!("<{element}");
    let start = xml.match_indices(&open).map(|(i, _)| i).find(|&i| {
        xml[i + open.len()..]
            .chars()
            .next()
            .is_some_and(char::is_whitespace)
    })?;
    let end = start + xml[start..].find('>')?;
    let tag = &xml[start..end];
    let key = format!("{name}=\"");
    let at = tag
        .match_indices(&key)
        .map(|(i, _)| i)
        .find(|&i| tag[..i].ends_with(char::is_whitespace))?
        + key.len();
    let len = tag[at..].find('"')?;
    Some(tag[at..at + len].to_string())
}

/// Packages `library` as `out_dir/<modelIdentifier>.fmu` and returns the
/// archive's path. Checks that all 34 entry points are exported.
pub fn package(library: &Path, out_dir: &Path) -> Result<PathBuf, PackError> {
    check_entry_points(library)?;
    let xml = model_description_of(library)?;
    package_with_description(library, &xml, out_dir)
}

fn check_entry_points(library: &Path) -> Result<(), PackError> {
    match missing_entry_points(library)?.first() {
        Some(symbol) => Err(PackError::MissingSymbol {
            path: library.to_path_buf(),
            symbol: symbol.to_string(),
        }),
        None => Ok(()),
    }
}

/// Packages a library that carries no description of its own (an FMU not
/// built with [`export_fmu!`](crate::export_fmu), e.g. written in C) with
/// the `modelDescription.xml` text `xml`, as
/// `out_dir/<modelIdentifier>.fmu`. Checks the 34 entry points likewise.
pub fn package_foreign(library: &Path, xml: &str, out_dir: &Path) -> Result<PathBuf, PackError> {
    check_entry_points(library)?;
    package_with_description(library, xml, out_dir)
}

/// The symbol that returns the FMI 3.0 description (not an FMI function).
pub const DESCRIPTION3_SYMBOL: &str = "qimpc_model_description3";

/// The platform folder of an FMI 3.0 binary inside the archive.
pub const PLATFORM3: &str = "x86_64-linux";

/// Packages the same plant library as an FMI 3.0 Co-Simulation FMU,
/// `out_dir/<modelIdentifier>.fmu` (`binaries/x86_64-linux/`), with the
/// description from `qimpc_model_description3`. Checks the FMI 3.0 entry
/// points the host needs.
pub fn package3(library: &Path, out_dir: &Path) -> Result<PathBuf, PackError> {
    let lib = load(library)?;
    let wanted = crate::abi3::COMMON_FUNCTION_NAMES
        .iter()
        .chain(&crate::abi3::CS_FUNCTION_NAMES);
    for name in wanted {
        // SAFETY: only the address is looked up; the type is irrelevant.
        if unsafe { lib.get::<*const ()>(name.as_bytes()) }.is_err() {
            return Err(PackError::MissingSymbol {
                path: library.to_path_buf(),
                symbol: name.to_string(),
            });
        }
    }
    // SAFETY: the symbol, emitted by `export_fmu!`, has exactly this type.
    let f = unsafe { lib.get::<extern "C" fn() -> *const c_char>(DESCRIPTION3_SYMBOL.as_bytes()) }
        .map_err(|_| PackError::MissingSymbol {
            path: library.to_path_buf(),
            symbol: DESCRIPTION3_SYMBOL.into(),
        })?;
    let p = f();
    if p.is_null() {
        return Err(PackError::Description {
            path: library.to_path_buf(),
            reason: "the library returned no FMI 3.0 description".into(),
        });
    }
    // SAFETY: non-null, NUL-terminated, static in the loaded library; copied.
    let xml = unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
    drop(lib);
    package_in(library, &xml, out_dir, PLATFORM3)
}

fn package_with_description(
    library: &Path,
    xml: &str,
    out_dir: &Path,
) -> Result<PathBuf, PackError> {
    package_in(library, xml, out_dir, PLATFORM)
}

fn package_in(
    library: &Path,
    xml: &str,
    out_dir: &Path,
    platform: &str,
) -> Result<PathBuf, PackError> {
    let id = attribute(xml, "CoSimulation", "modelIdentifier")
        .or_else(|| attribute(xml, "ModelExchange", "modelIdentifier"))
        .ok_or_else(|| PackError::Description {
            path: library.to_path_buf(),
            reason: "no CoSimulation modelIdentifier".into(),
        })?;
    if id.is_empty() || id.contains(['/', '\\', '.']) {
        return Err(PackError::Description {
            path: library.to_path_buf(),
            reason: format!("modelIdentifier `{id}` is not a plain file name"),
        });
    }
    let out = out_dir.join(format!("{id}.fmu"));
    std::fs::create_dir_all(out_dir).map_err(|source| PackError::Io {
        path: out.clone(),
        source,
    })?;
    write_archive(library, xml, &id, platform, &[], &out)?;
    Ok(out)
}

/// Writes the archive `out`: `xml`, the library as
/// `binaries/<platform>/<id>.so` (`linux64` for FMI 2.0, `x86_64-linux`
/// for 3.0) and each `(name, bytes)` of `resources` as `resources/<name>`;
/// through a temporary name, so a reader never sees half an archive.
fn write_archive(
    library: &Path,
    xml: &str,
    id: &str,
    platform: &str,
    resources: &[(String, Vec<u8>)],
    out: &Path,
) -> Result<(), PackError> {
    let binary = std::fs::read(library).map_err(|source| PackError::Io {
        path: library.to_path_buf(),
        source,
    })?;
    let io = |source| PackError::Io {
        path: out.to_path_buf(),
        source,
    };
    // Removed on every error path (a full disk) by the guard's drop.
    let (staged, file) = crate::output::Staged::create(out).map_err(io)?;
    let zerr = |source| PackError::Zip {
        path: out.to_path_buf(),
        source,
    };
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default())
        .unix_permissions(0o644);
    zip.start_file("modelDescription.xml", opts).map_err(zerr)?;
    zip.write_all(xml.as_bytes()).map_err(io)?;
    zip.start_file(
        format!("binaries/{platform}/{id}.so"),
        opts.unix_permissions(0o755),
    )
    .map_err(zerr)?;
    zip.write_all(&binary).map_err(io)?;
    for (name, bytes) in resources {
        zip.start_file(format!("resources/{name}"), opts)
            .map_err(zerr)?;
        zip.write_all(bytes).map_err(io)?;
    }
    zip.finish().map_err(zerr)?;
    staged.commit(out).map_err(io)?;
    Ok(())
}

/// The symbol of an [`export_slave!`](crate::export_slave) library that
/// writes the description of the model in a resources folder.
pub const SLAVE_DESCRIPTION_SYMBOL: &str = "qimpc_slave_description";

/// Packages a run-time-sized model (a library built with
/// [`export_slave!`](crate::export_slave)) with its `resources` (file name,
/// bytes) as the archive `out`: the library writes the description of the
/// model these resources hold, so description, GUID and resources agree.
/// Returns the description.
pub fn package_slave(
    library: &Path,
    resources: &[(String, Vec<u8>)],
    out: &Path,
) -> Result<String, PackError> {
    check_entry_points(library)?;
    let describe_err = |reason: String| PackError::Description {
        path: library.to_path_buf(),
        reason,
    };
    for (name, _) in resources {
        if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
            return Err(describe_err(format!(
                "resource name `{name}` is not a plain file name"
            )));
        }
    }
    let staging = std::env::temp_dir().join(format!(
        "qimpc-pack-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0)
    ));
    let io = |source| PackError::Io {
        path: staging.clone(),
        source,
    };
    std::fs::create_dir(&staging).map_err(io)?;
    let described = (|| {
        for (name, bytes) in resources {
            std::fs::write(staging.join(name), bytes).map_err(io)?;
        }
        slave_description_of(library, &staging)
    })();
    let _ = std::fs::remove_dir_all(&staging);
    let xml = described?;
    let limit = crate::limits::MAX_DESCRIPTION_SIZE;
    if xml.len() as u64 > limit {
        return Err(describe_err(format!(
            "the modelDescription.xml of these resources would be {}, over the {} every \
             reader (this project's, fmpy's) refuses: nothing written",
            crate::limits::bytes_text(xml.len() as u64),
            crate::limits::bytes_text(limit)
        )));
    }
    let id = attribute(&xml, "CoSimulation", "modelIdentifier")
        .ok_or_else(|| describe_err("no CoSimulation modelIdentifier".into()))?;
    if id.is_empty() || id.contains(['/', '\\', '.']) {
        return Err(describe_err(format!(
            "modelIdentifier `{id}` is not a plain file name"
        )));
    }
    write_archive(library, &xml, &id, PLATFORM, resources, out)?;
    Ok(xml)
}

/// The description a slave library writes for the resources in `dir`.
fn slave_description_of(library: &Path, dir: &Path) -> Result<String, PackError> {
    let lib = load(library)?;
    type Describe = unsafe extern "C" fn(*const c_char) -> *mut c_char;
    type Free = unsafe extern "C" fn(*mut c_char);
    let missing = |symbol: &str| PackError::MissingSymbol {
        path: library.to_path_buf(),
        symbol: symbol.into(),
    };
    // SAFETY: the symbols, emitted by `export_slave!`, have exactly these types.
    let describe = unsafe { lib.get::<Describe>(SLAVE_DESCRIPTION_SYMBOL.as_bytes()) }
        .map_err(|_| missing(SLAVE_DESCRIPTION_SYMBOL))?;
    // SAFETY: as above.
    let free =
        unsafe { lib.get::<Free>(b"qimpc_slave_free") }.map_err(|_| missing("qimpc_slave_free"))?;
    let dir_c = std::ffi::CString::new(dir.as_os_str().as_encoded_bytes()).map_err(|_| {
        PackError::Description {
            path: library.to_path_buf(),
            reason: "the staging folder's path contains NUL".into(),
        }
    })?;
    // SAFETY: a NUL-terminated path; the result is freed with `free` below.
    let p = unsafe { describe(dir_c.as_ptr()) };
    if p.is_null() {
        return Err(PackError::Description {
            path: library.to_path_buf(),
            reason: "the library returned no description".into(),
        });
    }
    // SAFETY: non-null, NUL-terminated, owned by the library until freed.
    let text = unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
    // SAFETY: `p` came from `describe` and is freed once.
    unsafe { free(p) };
    match text.strip_prefix("error: ") {
        Some(reason) => Err(PackError::Description {
            path: library.to_path_buf(),
            reason: reason.into(),
        }),
        None => Ok(text),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attribute_reads_the_first_matching_element() {
        let xml = r#"<a x="1"><CoSimulation modelIdentifier="room" b="2"/><CoSimulation modelIdentifier="no"/></a>"#;
        assert_eq!(
            attribute(xml, "CoSimulation", "modelIdentifier").as_deref(),
            Some("room")
        );
        assert_eq!(attribute(xml, "CoSimulation", "c"), None);
        let xml = "<a><CoSimulationX modelIdentifier=\"no\"/><CoSimulation\n  xmodelIdentifier=\"no\"\n  modelIdentifier=\"tank\"/></a>";
        assert_eq!(
            attribute(xml, "CoSimulation", "modelIdentifier").as_deref(),
            Some("tank")
        );
        assert_eq!(attribute(xml, "Missing", "x"), None);
    }

    #[test]
    fn a_missing_library_is_a_load_error() {
        let err = model_description_of(Path::new("/nonexistent/libnothing.so")).unwrap_err();
        assert!(matches!(err, PackError::Load { .. }), "{err}");
        assert!(err.to_string().contains("/nonexistent/libnothing.so"));
    }
}
