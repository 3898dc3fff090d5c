//! Opening an FMU: unpack (or copy) into a private temporary directory,
//! parse the description, load the library.

use std::collections::HashMap;
use std::ffi::CString;
use std::fs;
use std::io::{self, Read};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::desc::{DescError, ModelDescription, VarType};

use super::fmi3::library::Library as Library3;
use super::fmi3::{Instance3, Instance3Options};
use super::instance::{Instance, InstanceOptions, Refs};
use super::library::{Interfaces, Library};
use super::{DEFAULT_MAX_UNPACKED_SIZE, Error};

/// How to open an FMU.
#[derive(Debug, Clone)]
pub struct OpenOptions {
    /// Refuse archives (or folders) whose files add up to more bytes than this.
    pub max_unpacked_size: u64,
}

impl Default for OpenOptions {
    fn default() -> Self {
        Self {
            max_unpacked_size: DEFAULT_MAX_UNPACKED_SIZE,
        }
    }
}

/// An opened FMU: its private unpacked copy, its description and its loaded
/// library. Always handled as `Arc<Fmu>`: every [`Instance`] keeps one, so
/// the directory and the library cannot go away before the instances.
pub struct Fmu {
    // Field order is drop order: unload the library, then delete the files.
    /// The FMI 2.0 library (`None` for FMI 3.0).
    library: Option<Library>,
    /// The FMI 3.0 library (`None` for FMI 2.0).
    library3: Option<Library3>,
    description: ModelDescription,
    resource_uri: CString,
    dir: tempfile::TempDir,
    source: PathBuf,
    /// `source` as text (named by [`super::in_call`]).
    label: String,
    /// Unique in the process, never reused (unlike an address): ties
    /// [`Refs`] to this FMU.
    id: u64,
}

/// The next [`Fmu`] identity.
static NEXT_FMU_ID: AtomicU64 = AtomicU64::new(1);

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("source", &self.source)
            .field("model", &self.description.model_name)
            .field("dir", &self.dir.path())
            .finish()
    }
}

impl Fmu {
    /// Opens a `.fmu` archive or an extracted FMU folder with the default
    /// [`OpenOptions`].
    pub fn open(path: impl AsRef<Path>) -> Result<Arc<Self>, Error> {
        Self::open_with(path, &OpenOptions::default())
    }

    /// Opens a `.fmu` archive or an extracted FMU folder: unpacks (or
    /// copies) it into a private temporary directory, parses
    /// `modelDescription.xml`, loads `binaries/linux64/<modelIdentifier>.so`
    /// and resolves its entry points.
    pub fn open_with(path: impl AsRef<Path>, options: &OpenOptions) -> Result<Arc<Self>, Error> {
        let source = path.as_ref();
        let meta = fs::metadata(source).map_err(|e| io_err(source, e))?;
        if !meta.is_dir() && !meta.is_file() {
            return Err(Error::NotAnFmu {
                path: source.to_path_buf(),
                reason: "neither a .fmu archive nor a folder".into(),
            });
        }
        // What crashed earlier runs left behind (see [`super::sweep`]).
        super::sweep::sweep_once();
        let dir = tempfile::Builder::new()
            .prefix(&format!("qimpc-fmu-{}-", std::process::id()))
            .tempdir()
            .map_err(|e| io_err(std::env::temp_dir(), e))?;
        if meta.is_dir() {
            copy_folder(source, dir.path(), options.max_unpacked_size)?;
        } else {
            unpack(source, dir.path(), options.max_unpacked_size)?;
        }
        // Errors name the archive or folder the user gave, not the copy.
        let text = crate::limits::read_inside_limited(
            &dir.path().join("modelDescription.xml"),
            crate::limits::MAX_DESCRIPTION_SIZE,
        )
        .map_err(|e| DescError::Read {
            path: source.display().to_string(),
            message: if e.kind() == io::ErrorKind::NotFound {
                "there is no modelDescription.xml".into()
            } else {
                format!("modelDescription.xml: {e}")
            },
        })?;
        let text = String::from_utf8(text).map_err(|e| DescError::Read {
            path: source.display().to_string(),
            message: format!("modelDescription.xml is not UTF-8: {e}"),
        })?;
        let description = ModelDescription::parse(&text)?;
        let binary = dir.path().join(description.linux64_binary());
        let is_file = fs::symlink_metadata(&binary).is_ok_and(|m| m.is_file());
        if !is_file {
            let present = fs::read_dir(dir.path().join("binaries"))
                .map(|rd| {
                    let mut names: Vec<String> = rd
                        .filter_map(|e| e.ok())
                        .map(|e| e.file_name().to_string_lossy().into_owned())
                        .collect();
                    names.sort();
                    names.join(", ")
                })
                .unwrap_or_default();
            return Err(Error::MissingBinary {
                expected: description.linux64_binary(),
                present: if present.is_empty() {
                    "none".into()
                } else {
                    present
                },
            });
        }
        let (library, library3) = if description.is_fmi3() {
            let lib = Library3::load(
                &binary,
                description.has_co_simulation,
                description.has_model_exchange,
            )?;
            (None, Some(lib))
        } else {
            let lib = Library::load(
                &binary,
                Interfaces {
                    co_simulation: description.has_co_simulation,
                    model_exchange: description.has_model_exchange,
                },
            )?;
            (Some(lib), None)
        };
        let resource_uri = CString::new(file_uri(&dir.path().join("resources")))
            .map_err(|_| io_err(dir.path(), io::Error::other("path contains NUL")))?;
        Ok(Arc::new(Self {
            library,
            library3,
            description,
            resource_uri,
            dir,
            source: source.to_path_buf(),
            label: source.display().to_string(),
            id: next_id(),
        }))
    }

    /// The identity [`Refs`] carry.
    pub(crate) fn id(&self) -> u64 {
        self.id
    }

    /// The parsed `modelDescription.xml`.
    pub fn description(&self) -> &ModelDescription {
        &self.description
    }

    /// The private directory the FMU was unpacked into.
    pub fn dir(&self) -> &Path {
        self.dir.path()
    }

    /// The archive or folder as text, for messages.
    pub(crate) fn label(&self) -> &str {
        &self.label
    }

    /// The archive or folder this FMU was opened from.
    pub fn source(&self) -> &Path {
        &self.source
    }

    /// The loaded shared library.
    pub fn library_path(&self) -> &Path {
        match (&self.library, &self.library3) {
            (Some(l), _) => &l.path,
            (None, Some(l)) => &l.path,
            (None, None) => Path::new(""),
        }
    }

    /// The FMI 2.0 library. Only instances of an FMI 2.0 FMU call it, and
    /// [`Instance::new`] refuses an FMI 3.0 one, so it is always there.
    pub(crate) fn library(&self) -> &Library {
        self.library
            .as_ref()
            .expect("an FMI 2.0 Instance exists only for an FMI 2.0 FMU")
    }

    /// The FMI 3.0 library; [`Instance3::new`] refuses an FMI 2.0 FMU.
    pub(crate) fn library3(&self) -> &Library3 {
        self.library3
            .as_ref()
            .expect("an Instance3 exists only for an FMI 3.0 FMU")
    }

    /// Whether this is an FMI 3.0 FMU (drive it through [`Fmu::instantiate3`]).
    pub fn is_fmi3(&self) -> bool {
        self.library3.is_some()
    }

    /// Creates an FMI 3.0 Co-Simulation instance.
    pub fn instantiate3(
        self: &Arc<Self>,
        name: &str,
        options: &Instance3Options,
    ) -> Result<Instance3, Error> {
        if !self.is_fmi3() {
            return Err(Error::Unsupported(
                "FMI 3.0 calls on an FMI 2.0 FMU (use instantiate)",
            ));
        }
        Instance3::new(self.clone(), name, options)
    }

    /// Creates an FMI 3.0 Model Exchange instance.
    pub fn instantiate3_me(
        self: &Arc<Self>,
        name: &str,
        options: &Instance3Options,
    ) -> Result<Instance3, Error> {
        if !self.is_fmi3() {
            return Err(Error::Unsupported(
                "FMI 3.0 calls on an FMI 2.0 FMU (use instantiate)",
            ));
        }
        Instance3::new_me(self.clone(), name, options)
    }

    pub(crate) fn resource_uri(&self) -> &CString {
        &self.resource_uri
    }

    /// Creates a Co-Simulation instance with default options.
    pub fn instantiate(self: &Arc<Self>, name: &str) -> Result<Instance, Error> {
        self.instantiate_with(name, &InstanceOptions::default())
    }

    /// Creates a Model Exchange instance (the FMU must declare
    /// `<ModelExchange>`).
    pub fn instantiate_me(
        self: &Arc<Self>,
        name: &str,
        options: &InstanceOptions,
    ) -> Result<super::MeInstance, Error> {
        if !self.description.has_model_exchange {
            return Err(Error::Unsupported(
                "Model Exchange (the FMU has no <ModelExchange> element)",
            ));
        }
        super::MeInstance::new(Instance::new(
            self.clone(),
            name,
            options,
            crate::abi::fmi2Type::fmi2ModelExchange,
        )?)
    }

    /// Creates a Co-Simulation instance.
    pub fn instantiate_with(
        self: &Arc<Self>,
        name: &str,
        options: &InstanceOptions,
    ) -> Result<Instance, Error> {
        if !self.description.has_co_simulation {
            return Err(Error::Unsupported(
                "Co-Simulation (the FMU has no <CoSimulation> element; use Model Exchange)",
            ));
        }
        Instance::new(
            self.clone(),
            name,
            options,
            crate::abi::fmi2Type::fmi2CoSimulation,
        )
    }

    /// Resolves Real variables by name once, for the step loop.
    pub fn real_refs<S: AsRef<str>>(&self, names: &[S]) -> Result<Refs<f64>, Error> {
        self.refs(names, &[VarType::Real], "Real")
    }

    /// Resolves Integer (or Enumeration) variables by name once.
    pub fn integer_refs<S: AsRef<str>>(&self, names: &[S]) -> Result<Refs<i32>, Error> {
        self.refs(names, &[VarType::Integer, VarType::Enumeration], "Integer")
    }

    /// Resolves Boolean variables by name once.
    pub fn boolean_refs<S: AsRef<str>>(&self, names: &[S]) -> Result<Refs<bool>, Error> {
        self.refs(names, &[VarType::Boolean], "Boolean")
    }

    fn refs<T, S: AsRef<str>>(
        &self,
        names: &[S],
        types: &[VarType],
        requested: &'static str,
    ) -> Result<Refs<T>, Error> {
        if self.is_fmi3() {
            return super::fmi3::refs(&self.description, self.id, names, types, requested);
        }
        refs_in(&self.description, self.id, names, types, requested)
    }
}

/// A fresh FMU identity (for [`Refs`]), never reused in the process.
pub(crate) fn next_id() -> u64 {
    NEXT_FMU_ID.fetch_add(1, Ordering::Relaxed)
}

/// FMI 2.0 [`Refs`] of `names` in `md`, tied to identity `id`: each name
/// must be a variable of one of `types`.
pub(crate) fn refs_in<T, S: AsRef<str>>(
    md: &ModelDescription,
    id: u64,
    names: &[S],
    types: &[VarType],
    requested: &'static str,
) -> Result<Refs<T>, Error> {
    let mut vrs = Vec::with_capacity(names.len());
    for name in names {
        let name = name.as_ref();
        let v = md
            .variable(name)
            .ok_or_else(|| Error::UnknownVariable(name.to_string()))?;
        if !types.contains(&v.ty) {
            return Err(Error::TypeMismatch {
                name: name.to_string(),
                actual: v.ty.name(),
                requested,
            });
        }
        vrs.push(v.value_reference);
    }
    Ok(Refs {
        vrs,
        names: names.iter().map(|n| n.as_ref().to_string()).collect(),
        fmu: id,
        _t: PhantomData,
        elements: None,
    })
}

/// The platforms an FMU (archive or folder) has binaries for, as fmpy's
/// `supported_platforms` lists them: the folders under `binaries/` holding a
/// file, and `c-code` when `sources/` has a `.c` file. Nothing is unpacked;
/// in a folder, links are not followed.
pub fn platforms(path: &Path) -> Result<Vec<String>, Error> {
    let names: Vec<String> = if path.is_dir() {
        let mut names = vec![];
        let mut stack = vec![PathBuf::new()];
        while let Some(rel) = stack.pop() {
            let dir = path.join(&rel);
            for e in fs::read_dir(&dir).map_err(|e| io_err(&dir, e))? {
                let e = e.map_err(|e| io_err(&dir, e))?;
                let r = rel.join(e.file_name());
                let ty = e.file_type().map_err(|err| io_err(e.path(), err))?;
                if ty.is_dir() {
                    stack.push(r);
                } else if ty.is_file() {
                    names.push(r.to_string_lossy().replace('\\', "/"));
                }
            }
        }
        names
    } else {
        check_zip_magic(path)?;
        let file = fs::File::open(path).map_err(|e| io_err(path, e))?;
        let zip = zip::ZipArchive::new(file).map_err(|e| Error::Archive {
            path: path.to_path_buf(),
            entry: None,
            message: e.to_string(),
        })?;
        zip.file_names().map(str::to_string).collect()
    };
    let mut out: Vec<String> = vec![];
    if names
        .iter()
        .any(|n| n.starts_with("sources/") && n.ends_with(".c"))
    {
        out.push("c-code".into());
    }
    for n in &names {
        let parts: Vec<&str> = n.split('/').collect();
        if parts.len() == 3 && parts[0] == "binaries" && !parts[2].is_empty() {
            let p = parts[1].to_string();
            if !out.contains(&p) {
                out.push(p);
            }
        }
    }
    Ok(out)
}

fn io_err(path: impl Into<PathBuf>, source: io::Error) -> Error {
    Error::Io {
        path: path.into(),
        source,
    }
}

/// `file://` URI of an absolute path, percent-encoding what RFC 3986 does
/// not allow unescaped.
fn file_uri(path: &Path) -> String {
    let mut uri = String::from("file://");
    for b in path.to_string_lossy().bytes() {
        if b.is_ascii_alphanumeric() || b"/-._~".contains(&b) {
            uri.push(b as char);
        } else {
            uri.push_str(&format!("%{b:02X}"));
        }
    }
    uri
}

/// Checks an entry name and returns its path relative to the unpack
/// directory (`None` for the root itself).
fn safe_relative(name: &str) -> Result<Option<PathBuf>, Error> {
    let unsafe_entry = |reason: &str| Error::UnsafeEntry {
        entry: name.to_string(),
        reason: reason.to_string(),
    };
    if name.contains('\0') {
        return Err(unsafe_entry("the name contains NUL"));
    }
    let normalized = name.replace('\\', "/");
    if normalized.starts_with('/') {
        return Err(unsafe_entry("absolute path"));
    }
    let bytes = normalized.as_bytes();
    if bytes.len() >= 2 && bytes[1] == b':' && bytes[0].is_ascii_alphabetic() {
        return Err(unsafe_entry("absolute path (drive letter)"));
    }
    let mut rel = PathBuf::new();
    for part in normalized.split('/') {
        match part {
            "" | "." => {}
            ".." => return Err(unsafe_entry("path contains `..`")),
            p => rel.push(p),
        }
    }
    Ok((rel.components().next().is_some()).then_some(rel))
}

/// Creates the folder `rel` below `root` one component at a time, refusing
/// any component that exists as something else than a folder (a file, or a
/// link, which is never followed).
fn make_dirs(root: &Path, rel: &Path, entry: &str) -> Result<(), Error> {
    let mut p = root.to_path_buf();
    for c in rel.components() {
        p.push(c);
        match fs::symlink_metadata(&p) {
            Ok(m) if m.is_dir() => {}
            Ok(_) => {
                return Err(Error::UnsafeEntry {
                    entry: entry.to_string(),
                    reason: format!("\"{}\" is not a folder", c.as_os_str().to_string_lossy()),
                });
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                fs::create_dir(&p).map_err(|e| io_err(&p, e))?;
            }
            Err(e) => return Err(io_err(&p, e)),
        }
    }
    Ok(())
}

/// Creates a new file: fails if anything (a file, a link) is there already,
/// and never follows a link.
fn create_new(path: &Path) -> Result<fs::File, Error> {
    use std::os::unix::fs::OpenOptionsExt;
    fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
        .map_err(|e| io_err(path, e))
}

/// Refuses a path that is not a zip archive, with the path the user gave.
fn check_zip_magic(archive: &Path) -> Result<(), Error> {
    let mut magic = [0u8; 4];
    let n = fs::File::open(archive)
        .and_then(|mut f| {
            let mut n = 0;
            while n < 4 {
                match f.read(&mut magic[n..])? {
                    0 => break,
                    k => n += k,
                }
            }
            Ok(n)
        })
        .map_err(|e| io_err(archive, e))?;
    // Local file header, or the end record of an empty archive.
    if n < 4 || !(magic == *b"PK\x03\x04" || magic == *b"PK\x05\x06") {
        return Err(Error::NotAnFmu {
            path: archive.to_path_buf(),
            reason: "not a zip archive".into(),
        });
    }
    Ok(())
}

/// Unpacks a zip archive into `dest`. Refused before anything is written:
/// names that leave the directory (absolute, `..`, NUL), symbolic links
/// (an FMU has no use for them), names repeated after normalisation, and
/// archives larger than `limit` once unpacked. Files are created new,
/// without following links.
fn unpack(archive: &Path, dest: &Path, limit: u64) -> Result<(), Error> {
    let zip_err = |entry: Option<&str>, e: &dyn std::fmt::Display| Error::Archive {
        path: archive.to_path_buf(),
        entry: entry.map(str::to_string),
        message: e.to_string(),
    };
    check_zip_magic(archive)?;
    let file = fs::File::open(archive).map_err(|e| io_err(archive, e))?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| zip_err(None, &e))?;

    // First pass: names, kinds and declared sizes, before anything is written.
    let mut total: u64 = 0;
    let mut seen: HashMap<PathBuf, bool> = HashMap::new();
    for i in 0..zip.len() {
        let entry = zip
            .by_index_raw(i)
            .map_err(|e| zip_err(Some(&format!("#{i}")), &e))?;
        let name = entry.name().to_string();
        let unsafe_entry = |reason: &str| Error::UnsafeEntry {
            entry: name.clone(),
            reason: reason.to_string(),
        };
        let rel = safe_relative(&name)?;
        if entry.is_symlink() {
            return Err(unsafe_entry("symbolic links are not allowed in an FMU"));
        }
        if let Some(rel) = rel {
            let is_dir = entry.is_dir();
            match seen.insert(rel, is_dir) {
                Some(true) if is_dir => {}
                Some(_) => {
                    return Err(unsafe_entry("the name occurs twice in the archive"));
                }
                None => {}
            }
        }
        total = total.saturating_add(entry.size());
        if total > limit {
            return Err(Error::TooLarge { entry: name, limit });
        }
    }

    // Second pass: extract, counting the bytes actually written.
    let mut written: u64 = 0;
    for i in 0..zip.len() {
        let mut entry = zip
            .by_index(i)
            .map_err(|e| zip_err(Some(&format!("#{i}")), &e))?;
        let name = entry.name().to_string();
        let Some(rel) = safe_relative(&name)? else {
            continue;
        };
        if entry.is_dir() {
            make_dirs(dest, &rel, &name)?;
            continue;
        }
        if let Some(parent) = rel.parent() {
            make_dirs(dest, parent, &name)?;
        }
        let out = dest.join(&rel);
        let mut f = create_new(&out)?;
        let budget = limit - written;
        let n = io::copy(&mut entry.by_ref().take(budget + 1), &mut f)
            .map_err(|e| zip_err(Some(&name), &e))?;
        if n > budget {
            return Err(Error::TooLarge { entry: name, limit });
        }
        written += n;
    }
    Ok(())
}

/// Copies an extracted FMU folder into `dest`. Symbolic links and special
/// files (FIFOs, devices, sockets) anywhere below it are refused.
fn copy_folder(src: &Path, dest: &Path, limit: u64) -> Result<(), Error> {
    use std::os::unix::fs::OpenOptionsExt;
    let root = src.to_path_buf();
    let mut total = 0u64;
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        let dir = root.join(&rel);
        for entry in fs::read_dir(&dir).map_err(|e| io_err(&dir, e))? {
            let entry = entry.map_err(|e| io_err(&dir, e))?;
            let rel_child = rel.join(entry.file_name());
            let path = entry.path();
            let refuse = |reason: &str| Error::UnsafeEntry {
                entry: rel_child.display().to_string(),
                reason: format!("{reason} (in {})", src.display()),
            };
            // Not followed: the type of the entry itself.
            let ty = entry.file_type().map_err(|e| io_err(&path, e))?;
            let out = dest.join(&rel_child);
            if ty.is_symlink() {
                return Err(refuse("symbolic links are not allowed in an FMU"));
            } else if ty.is_dir() {
                fs::create_dir(&out).map_err(|e| io_err(&out, e))?;
                stack.push(rel_child);
            } else if ty.is_file() {
                let mut from = fs::OpenOptions::new()
                    .read(true)
                    .custom_flags(libc::O_NOFOLLOW)
                    .open(&path)
                    .map_err(|e| io_err(&path, e))?;
                let mut to = create_new(&out)?;
                let budget = limit - total;
                let n = io::copy(&mut (&mut from).take(budget + 1), &mut to)
                    .map_err(|e| io_err(&path, e))?;
                if n > budget {
                    return Err(Error::TooLarge {
                        entry: rel_child.display().to_string(),
                        limit,
                    });
                }
                total += n;
            } else {
                return Err(refuse("not a regular file or folder"));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entry_names_are_checked() {
        assert_eq!(
            safe_relative("binaries/linux64/m.so").unwrap(),
            Some(PathBuf::from("binaries/linux64/m.so"))
        );
        assert_eq!(safe_relative("./").unwrap(), None);
        for (bad, why) in [
            ("/etc/passwd", "absolute"),
            ("C:\\x", "drive"),
            ("a/../../x", "`..`"),
            ("..\\x", "`..`"),
        ] {
            let e = safe_relative(bad).unwrap_err().to_string();
            assert!(e.contains(bad) && e.contains(why), "{e}");
        }
    }

    #[test]
    fn file_uris_are_escaped() {
        assert_eq!(file_uri(Path::new("/tmp/a b/r")), "file:///tmp/a%20b/r");
    }
}
