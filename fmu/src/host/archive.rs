//! Opening an FMU: unpack (or copy) into a private temporary directory,
//! parse the description, load the library.

use std::ffi::CString;
use std::fs;
use std::io::{self, Read};
use std::marker::PhantomData;
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

use crate::desc::{ModelDescription, VarType};

use super::instance::{Instance, InstanceOptions, Refs};
use super::library::Library;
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
    library: Library,
    description: ModelDescription,
    resource_uri: CString,
    dir: tempfile::TempDir,
    source: PathBuf,
}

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
        let dir = tempfile::Builder::new()
            .prefix(&format!("qimpc-fmu-{}-", std::process::id()))
            .tempdir()
            .map_err(|e| io_err(std::env::temp_dir(), e))?;
        let meta = fs::metadata(source).map_err(|e| io_err(source, e))?;
        if meta.is_dir() {
            copy_folder(source, dir.path(), options.max_unpacked_size)?;
        } else {
            unpack(source, dir.path(), options.max_unpacked_size)?;
        }
        let description = ModelDescription::read(dir.path())?;
        let binary = dir.path().join(description.linux64_binary());
        if !binary.is_file() {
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
        let library = Library::load(&binary)?;
        let resource_uri = CString::new(file_uri(&dir.path().join("resources")))
            .map_err(|_| io_err(dir.path(), io::Error::other("path contains NUL")))?;
        Ok(Arc::new(Self {
            library,
            description,
            resource_uri,
            dir,
            source: source.to_path_buf(),
        }))
    }

    /// The parsed `modelDescription.xml`.
    pub fn description(&self) -> &ModelDescription {
        &self.description
    }

    /// The private directory the FMU was unpacked into.
    pub fn dir(&self) -> &Path {
        self.dir.path()
    }

    /// The archive or folder this FMU was opened from.
    pub fn source(&self) -> &Path {
        &self.source
    }

    /// The loaded shared library.
    pub fn library_path(&self) -> &Path {
        &self.library.path
    }

    pub(crate) fn library(&self) -> &Library {
        &self.library
    }

    pub(crate) fn resource_uri(&self) -> &CString {
        &self.resource_uri
    }

    /// Creates a Co-Simulation instance with default options.
    pub fn instantiate(self: &Arc<Self>, name: &str) -> Result<Instance, Error> {
        Instance::new(self.clone(), name, &InstanceOptions::default())
    }

    /// Creates a Co-Simulation instance.
    pub fn instantiate_with(
        self: &Arc<Self>,
        name: &str,
        options: &InstanceOptions,
    ) -> Result<Instance, Error> {
        Instance::new(self.clone(), name, options)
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
        let mut vrs = Vec::with_capacity(names.len());
        for name in names {
            let name = name.as_ref();
            let v = self
                .description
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
            fmu: self as *const Self as usize,
            _t: PhantomData,
        })
    }
}

/// The platforms an FMU (archive or folder) has binaries for, as fmpy's
/// `supported_platforms` lists them: the folders under `binaries/` holding a
/// file, and `c-code` when `sources/` has a `.c` file. Nothing is unpacked.
pub fn platforms(path: &Path) -> Result<Vec<String>, Error> {
    let names: Vec<String> = if path.is_dir() {
        let mut names = vec![];
        let mut stack = vec![PathBuf::new()];
        while let Some(rel) = stack.pop() {
            let dir = path.join(&rel);
            for e in fs::read_dir(&dir).map_err(|e| io_err(&dir, e))? {
                let e = e.map_err(|e| io_err(&dir, e))?;
                let r = rel.join(e.file_name());
                if e.path().is_dir() {
                    stack.push(r);
                } else {
                    names.push(r.to_string_lossy().replace('\\', "/"));
                }
            }
        }
        names
    } else {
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

/// Whether the link at `rel` (relative to the root) pointing to `target`
/// stays inside the root, judged lexically.
fn link_stays_inside(rel: &Path, target: &str) -> bool {
    let target = target.replace('\\', "/");
    if target.starts_with('/') || target.as_bytes().get(1) == Some(&b':') {
        return false;
    }
    let mut depth: Vec<&str> = rel
        .parent()
        .map(|p| {
            p.components()
                .filter_map(|c| match c {
                    Component::Normal(s) => s.to_str(),
                    _ => None,
                })
                .collect()
        })
        .unwrap_or_default();
    for part in target.split('/') {
        match part {
            "" | "." => {}
            ".." => {
                if depth.pop().is_none() {
                    return false;
                }
            }
            p => depth.push(p),
        }
    }
    true
}

/// Refuses a path below `root` that passes through a symbolic link already
/// created (so a link to `.` cannot be used to escape with a second link).
fn check_no_link_on_path(root: &Path, rel: &Path, entry: &str) -> Result<(), Error> {
    let mut p = root.to_path_buf();
    let mut comps = rel.components().peekable();
    while let Some(c) = comps.next() {
        if comps.peek().is_none() {
            break;
        }
        p.push(c);
        if fs::symlink_metadata(&p).is_ok_and(|m| m.file_type().is_symlink()) {
            return Err(Error::UnsafeEntry {
                entry: entry.to_string(),
                reason: "path passes through a link".into(),
            });
        }
    }
    Ok(())
}

/// Unpacks a zip archive into `dest`, refusing zip-slip entries and
/// archives larger than `limit` once unpacked.
fn unpack(archive: &Path, dest: &Path, limit: u64) -> Result<(), Error> {
    let zip_err = |entry: Option<&str>, e: &dyn std::fmt::Display| Error::Archive {
        path: archive.to_path_buf(),
        entry: entry.map(str::to_string),
        message: e.to_string(),
    };
    let file = fs::File::open(archive).map_err(|e| io_err(archive, e))?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| zip_err(None, &e))?;

    // First pass: names and declared sizes, before anything is written.
    let mut total: u64 = 0;
    for i in 0..zip.len() {
        let entry = zip
            .by_index_raw(i)
            .map_err(|e| zip_err(Some(&format!("#{i}")), &e))?;
        let name = entry.name().to_string();
        safe_relative(&name)?;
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
        check_no_link_on_path(dest, &rel, &name)?;
        let out = dest.join(&rel);
        if entry.is_dir() {
            fs::create_dir_all(&out).map_err(|e| io_err(&out, e))?;
            continue;
        }
        if let Some(parent) = out.parent() {
            fs::create_dir_all(parent).map_err(|e| io_err(parent, e))?;
        }
        if entry.is_symlink() {
            let mut target = String::new();
            entry
                .by_ref()
                .take(4096)
                .read_to_string(&mut target)
                .map_err(|e| zip_err(Some(&name), &e))?;
            if !link_stays_inside(&rel, &target) {
                return Err(Error::UnsafeEntry {
                    entry: name,
                    reason: format!("link to \"{target}\" leaves the directory"),
                });
            }
            std::os::unix::fs::symlink(&target, &out).map_err(|e| io_err(&out, e))?;
            continue;
        }
        let mut f = fs::File::create(&out).map_err(|e| io_err(&out, e))?;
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

/// Copies an extracted FMU folder into `dest`. Links are followed only when
/// they resolve inside the folder.
fn copy_folder(src: &Path, dest: &Path, limit: u64) -> Result<(), Error> {
    let root = src.canonicalize().map_err(|e| io_err(src, e))?;
    let mut total = 0u64;
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        let dir = root.join(&rel);
        for entry in fs::read_dir(&dir).map_err(|e| io_err(&dir, e))? {
            let entry = entry.map_err(|e| io_err(&dir, e))?;
            let rel_child = rel.join(entry.file_name());
            let path = entry.path();
            let real = path.canonicalize().map_err(|e| io_err(&path, e))?;
            if !real.starts_with(&root) {
                return Err(Error::UnsafeEntry {
                    entry: rel_child.display().to_string(),
                    reason: format!("link to {} leaves the directory", real.display()),
                });
            }
            let out = dest.join(&rel_child);
            let meta = fs::metadata(&real).map_err(|e| io_err(&real, e))?;
            if meta.is_dir() {
                fs::create_dir_all(&out).map_err(|e| io_err(&out, e))?;
                stack.push(rel_child);
            } else {
                total = total.saturating_add(meta.len());
                if total > limit {
                    return Err(Error::TooLarge {
                        entry: rel_child.display().to_string(),
                        limit,
                    });
                }
                fs::copy(&real, &out).map_err(|e| io_err(&real, e))?;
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
    fn links_are_judged_from_their_folder() {
        assert!(link_stays_inside(
            Path::new("binaries/linux64/m.so"),
            "../../resources/x"
        ));
        assert!(!link_stays_inside(Path::new("binaries/m.so"), "../../x"));
        assert!(!link_stays_inside(Path::new("a"), "/etc/passwd"));
        assert!(link_stays_inside(Path::new("a"), "."));
    }

    #[test]
    fn file_uris_are_escaped() {
        assert_eq!(file_uri(Path::new("/tmp/a b/r")), "file:///tmp/a%20b/r");
    }
}
