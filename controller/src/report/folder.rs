//! A results folder as one set: written in full beside it, then swapped in
//! with one rename, under a lock that refuses a second writer.
//!
//! Without `--out` every run gets a folder of its own,
//! `results/<id>/<mode>/<run-id>/` ([`run_id`]: the UTC start time and a
//! short suffix), and `results/<id>/<mode>/latest` is a symbolic link to the
//! newest ([`point_latest`], replaced atomically). `--out DIR` refuses a
//! DIR that holds anything unless `--overwrite`, and even then only a DIR
//! whose content is an earlier result set ([`is_results`]: a
//! `summary.json` with the format tag, version and provenance a run writes,
//! and nothing a run does not write).
//!
//! For `--out results/room/receding` the run holds a `flock` on
//! `results/room/.receding.lock` (its pid inside), writes every file into
//! `results/room/.receding.<pid>.tmp/`, and publishes it by exchanging the
//! two folders atomically (`renameat2(RENAME_EXCHANGE)` on Linux; elsewhere
//! two renames), so a kill at any moment leaves the old set or the new one,
//! never a mix. [`sweep`] removes what dead processes left behind: their
//! `.tmp` folders and files, and their FMU unpack folders
//! (`qimpc-fmu-<pid>-*` in the temporary directory).

use std::fs;
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};

/// What can stop a run from using its output folder.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// `--out` names a file.
    #[error("{0} is a file, not a folder: give --out a folder (it is created if missing)")]
    IsAFile(PathBuf),
    /// `--out` names a folder that holds something other than results.
    #[error(
        "{0} is a folder that holds no qimpc results (no summary.json of a run, or files a run \
         does not write): the run would replace everything in it; give --out a new or empty \
         folder"
    )]
    NotResults(PathBuf),
    /// `--out` names a folder with an earlier result set, without `--overwrite`.
    #[error(
        "{0} holds the results of an earlier run: give --overwrite to replace them, or another \
         --out (without --out every run writes a new folder under results/<id>/<mode>/)"
    )]
    Exists(PathBuf),
    /// `--out` is a symbolic link to nothing.
    #[error(
        "{0} is a symbolic link to nothing (a dangling link): remove it, or give --out a folder"
    )]
    DanglingLink(PathBuf),
    /// The lock file's name is taken by a symbolic link or by something
    /// that is not a regular file (opening it could write elsewhere).
    #[error(
        "{0} is a symbolic link or not a regular file: a run locks its results folder with a \
         regular file of that name; remove it"
    )]
    BadLock(PathBuf),
    /// Another process writes the same folder.
    #[error(
        "{path} is being written by another qimpc-cosim (pid {pid}, lock {lock}): wait for it, \
         or give another --out"
    )]
    Locked {
        /// The results folder.
        path: PathBuf,
        /// The other process.
        pid: u32,
        /// The lock file.
        lock: PathBuf,
    },
    /// The lock could not be taken.
    #[error("cannot lock {path}: {source}")]
    Io {
        /// The lock file.
        path: PathBuf,
        /// Why.
        #[source]
        source: io::Error,
    },
}

/// `(parent, file name)` of `out`; the parent of a bare name is `.`.
fn split(out: &Path) -> (PathBuf, String) {
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf();
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "results".into());
    (parent, name)
}

/// Whether process `pid` is alive (on Unix; elsewhere: assumed alive).
pub fn alive(pid: u32) -> bool {
    fmu::host::sweep::process_alive(pid)
}

/// The `format` tag of a result set's `summary.json`.
pub const FORMAT: &str = "qimpc-results";

/// The `version` of the `summary.json` layout this program writes.
pub const FORMAT_VERSION: u32 = 1;

/// The names a result set is made of (`*.svg` pictures besides).
const RESULT_FILES: [&str; 5] = [
    "summary.json",
    "trajectory.csv",
    "policy.json",
    "circuit.txt",
    "seeds",
];

/// Whether `dir` holds a result set this program wrote: a `summary.json`
/// tagged `"format": "qimpc-results"` (or, from before the tag, one with
/// the provenance of a run: version, command line, plant), a version it
/// knows, and no file a run does not write (hidden temporary files aside).
pub fn is_results(dir: &Path) -> bool {
    let Ok(text) = fs::read_to_string(dir.join("summary.json")) else {
        return false;
    };
    let Ok(json) = serde_json::from_str::<serde_json::Value>(&text) else {
        return false;
    };
    let provenance = &json["provenance"];
    let from_a_run = provenance["qimpc_version"].is_string()
        && provenance["command_line"].is_array()
        && provenance["plant"]["sha256"].is_string();
    let tagged = match json.get("format") {
        Some(f) => {
            f.as_str() == Some(FORMAT)
                && json["version"]
                    .as_u64()
                    .is_some_and(|v| (1..=u64::from(FORMAT_VERSION)).contains(&v))
        }
        None => true, // written before the tag: the provenance must say so
    };
    if !(tagged && from_a_run) {
        return false;
    }
    let Ok(entries) = fs::read_dir(dir) else {
        return false;
    };
    entries.flatten().all(|e| {
        let name = e.file_name().to_string_lossy().into_owned();
        RESULT_FILES.contains(&name.as_str())
            || name.ends_with(".svg")
            || (name.starts_with('.') && name.ends_with(".tmp"))
    })
}

/// Checks that `out` can take a result set: missing or an empty folder;
/// with `overwrite`, also a folder holding an earlier result set
/// ([`is_results`]). A symbolic link to a folder is followed (the set
/// replaces the folder it points to); a dangling one is refused.
pub fn check_target(out: &Path, overwrite: bool) -> Result<PathBuf, FolderError> {
    let out = match fs::symlink_metadata(out) {
        Ok(m) if m.file_type().is_symlink() => {
            fs::canonicalize(out).map_err(|_| FolderError::DanglingLink(out.to_path_buf()))?
        }
        _ => out.to_path_buf(),
    };
    match fs::metadata(&out) {
        Err(_) => Ok(out),
        Ok(m) if !m.is_dir() => Err(FolderError::IsAFile(out)),
        Ok(_) => {
            let empty = fs::read_dir(&out).is_ok_and(|mut d| d.next().is_none());
            if empty {
                Ok(out)
            } else if !is_results(&out) {
                Err(FolderError::NotResults(out))
            } else if overwrite {
                Ok(out)
            } else {
                Err(FolderError::Exists(out))
            }
        }
    }
}

/// A new run's folder name: the UTC time, `20261222T120102Z`, and a
/// suffix of 4 hex digits from the pid and the clock, so that runs started
/// in the same second get folders of their own.
pub fn run_id() -> String {
    let now = std::time::SystemTime::now();
    let stamp: String = humantime::format_rfc3339_seconds(now)
        .to_string()
        .chars()
        .filter(|c| !matches!(c, '-' | ':'))
        .collect();
    let nanos = now
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let mix = (nanos ^ std::process::id().rotate_left(16)).wrapping_mul(0x9E37_79B9);
    format!("{stamp}-{:04x}", mix >> 16 & 0xffff)
}

/// A folder `parent/<run_id>` that does not exist yet.
pub fn new_run_folder(parent: &Path) -> PathBuf {
    loop {
        let dir = parent.join(run_id());
        if fs::symlink_metadata(&dir).is_err() {
            return dir;
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}

/// The name of the link to the newest run in `results/<id>/<mode>/`.
pub const LATEST: &str = "latest";

/// Points `parent/latest` at the run folder `parent/<run>`: a new link
/// made beside it, then renamed over the old one (readers see the old
/// link or the new one). Something at `latest` that is not a symbolic link
/// is left alone (an error says so).
pub fn point_latest(parent: &Path, run: &str) -> io::Result<()> {
    let link = parent.join(LATEST);
    if let Ok(m) = fs::symlink_metadata(&link)
        && !m.file_type().is_symlink()
    {
        return Err(io::Error::other(format!(
            "{} is not a symbolic link: left as it is",
            link.display()
        )));
    }
    let tmp = parent.join(format!(".{LATEST}.{}.tmp", std::process::id()));
    let _ = fs::remove_file(&tmp);
    #[cfg(unix)]
    std::os::unix::fs::symlink(run, &tmp)?;
    #[cfg(not(unix))]
    return Err(io::Error::other("symbolic links need Unix"));
    #[cfg(unix)]
    fs::rename(&tmp, &link).inspect_err(|_| {
        let _ = fs::remove_file(&tmp);
    })
}

/// The lock on a results folder: an exclusive `flock` on the file
/// `.<name>.lock` beside it (holding the pid, for the message a second
/// writer gets). The system releases it when the process ends, however it
/// ends, so a lock is never stale; the file is removed on drop (a killed
/// process leaves it, holding nothing).
#[derive(Debug)]
pub struct Lock {
    path: PathBuf,
    _file: fs::File,
}

impl Lock {
    /// Takes the lock of `out`, creating the parent folder; refused while
    /// another process holds it.
    pub fn take(out: &Path) -> Result<Lock, FolderError> {
        let (parent, name) = split(out);
        let path = parent.join(format!(".{name}.lock"));
        let io_err = |source| FolderError::Io {
            path: path.clone(),
            source,
        };
        fs::create_dir_all(&parent).map_err(io_err)?;
        for _ in 0..5 {
            let file = open_lock_file(&path)?;
            let mut file = file;
            if !try_lock(&file).map_err(io_err)? {
                let pid = fs::read_to_string(&path)
                    .ok()
                    .and_then(|s| s.trim().parse::<u32>().ok())
                    .unwrap_or(0);
                return Err(FolderError::Locked {
                    path: out.to_path_buf(),
                    pid,
                    lock: path,
                });
            }
            // The holder before us removes the file as it lets go: a lock
            // on a removed file is no lock; open the new one.
            if !same_file(&file, &path) {
                continue;
            }
            file.set_len(0).map_err(io_err)?;
            write!(file, "{}", std::process::id()).map_err(io_err)?;
            return Ok(Lock { path, _file: file });
        }
        Err(io_err(io::Error::other(
            "the lock file keeps being replaced; is another run starting?",
        )))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Opens (or creates) the lock file `path` without following a symbolic
/// link (`O_NOFOLLOW`), and refuses anything but a regular file: a link
/// planted there must not make the run truncate its target.
fn open_lock_file(path: &Path) -> Result<fs::File, FolderError> {
    let bad = || FolderError::BadLock(path.to_path_buf());
    if fs::symlink_metadata(path).is_ok_and(|m| !m.file_type().is_file()) {
        return Err(bad());
    }
    let mut options = fs::OpenOptions::new();
    options.read(true).write(true).create(true).truncate(false);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK | libc::O_CLOEXEC);
    }
    let file = options.open(path).map_err(|source| {
        #[cfg(unix)]
        if source.raw_os_error() == Some(libc::ELOOP) {
            return bad();
        }
        FolderError::Io {
            path: path.to_path_buf(),
            source,
        }
    })?;
    if !file.metadata().is_ok_and(|m| m.is_file()) {
        return Err(bad());
    }
    Ok(file)
}

/// Whether `file` is (still) the file at `path`.
fn same_file(file: &fs::File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        true
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        // Removed while still held (the file closes after this), so that a
        // next writer never locks a file that is about to go.
        let _ = fs::remove_file(&self.path);
    }
}

/// An exclusive, non-blocking lock on `file`: `Ok(false)` when another
/// open file holds it.
fn try_lock(file: &fs::File) -> io::Result<bool> {
    #[cfg(unix)]
    {
        use std::os::unix::io::AsRawFd;
        // SAFETY: the descriptor is open for the duration of the call (the
        // File is borrowed); flock has no other precondition.
        let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if r == 0 {
            return Ok(true);
        }
        let err = io::Error::last_os_error();
        if err.raw_os_error() == Some(libc::EWOULDBLOCK) {
            Ok(false)
        } else {
            Err(err)
        }
    }
    #[cfg(not(unix))]
    {
        let _ = file;
        Ok(true)
    }
}

/// The folder a result set for `out` is written into before [`publish`].
pub fn staging(out: &Path) -> PathBuf {
    let (parent, name) = split(out);
    parent.join(format!(".{name}.{}.tmp", std::process::id()))
}

/// Writes a result set with `write` into [`staging`]`(out)` and swaps it in
/// for `out`; on an error nothing at `out` changes and the staging folder
/// is removed. Call with the [`Lock`] held.
pub fn publish<T>(out: &Path, write: impl FnOnce(&Path) -> io::Result<T>) -> io::Result<T> {
    let tmp = staging(out);
    let _ = fs::remove_dir_all(&tmp);
    let result = (|| {
        if let Some(parent) = tmp.parent() {
            fs::create_dir_all(parent)?;
        }
        // Not create_dir_all: a folder or link planted at the name since is
        // an error, never written through.
        fs::create_dir(&tmp)?;
        let value = write(&tmp)?;
        swap_in(&tmp, out)?;
        Ok(value)
    })();
    let _ = fs::remove_dir_all(&tmp);
    result
}

/// Puts `tmp` at `out`; the old `out`, if any, ends at `tmp`.
fn swap_in(tmp: &Path, out: &Path) -> io::Result<()> {
    if fs::symlink_metadata(out).is_err() {
        return fs::rename(tmp, out);
    }
    #[cfg(target_os = "linux")]
    {
        use std::ffi::CString;
        use std::os::unix::ffi::OsStrExt;
        let c = |p: &Path| {
            CString::new(p.as_os_str().as_bytes()).map_err(|_| io::Error::other("NUL in path"))
        };
        let (a, b) = (c(tmp)?, c(out)?);
        // The system call itself, not glibc's renameat2 wrapper (glibc 2.28):
        // the installed binary links against glibc 2.17.
        // SAFETY: both paths are NUL-terminated strings that live across the
        // call; AT_FDCWD makes them relative to the working directory.
        let r = unsafe {
            libc::syscall(
                libc::SYS_renameat2,
                libc::AT_FDCWD,
                a.as_ptr(),
                libc::AT_FDCWD,
                b.as_ptr(),
                libc::RENAME_EXCHANGE,
            )
        };
        if r == 0 {
            return Ok(());
        }
        let err = io::Error::last_os_error();
        // Not supported by this file system: fall back to two renames.
        if !matches!(err.raw_os_error(), Some(libc::EINVAL | libc::ENOSYS)) {
            return Err(err);
        }
    }
    let (parent, name) = split(out);
    let old = parent.join(format!(".{name}.{}.old", std::process::id()));
    fs::rename(out, &old)?;
    if let Err(e) = fs::rename(tmp, out) {
        let _ = fs::rename(&old, out);
        return Err(e);
    }
    fs::rename(&old, tmp)
}

/// The pid in a name `<prefix><pid><rest>` (digits up to the first non-digit).
fn pid_after<'a>(name: &'a str, prefix: &str) -> Option<(u32, &'a str)> {
    let rest = name.strip_prefix(prefix)?;
    let end = rest.find(|c: char| !c.is_ascii_digit())?;
    Some((rest[..end].parse().ok()?, &rest[end..]))
}

/// Removes what dead processes left for `out`: staging folders and old
/// sets beside it (`.<name>.<pid>.tmp`, `.<name>.<pid>.old`), temporary
/// files inside it (`.<file>.<pid>.tmp`), and the host's unpack folders
/// (`fmu::host::sweep`). Returns what it removed.
pub fn sweep(out: &Path) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    let (parent, name) = split(out);
    let dead = |pid: u32| pid != std::process::id() && !alive(pid);
    let mut remove = |path: PathBuf| {
        let ok = match fs::symlink_metadata(&path) {
            Ok(m) if m.is_dir() => fs::remove_dir_all(&path).is_ok(),
            Ok(_) => fs::remove_file(&path).is_ok(),
            Err(_) => false,
        };
        if ok {
            removed.push(path);
        }
    };
    let entries = |dir: &Path| -> Vec<String> {
        fs::read_dir(dir)
            .map(|d| {
                d.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default()
    };
    for entry in entries(&parent) {
        if let Some((pid, rest)) = pid_after(&entry, &format!(".{name}."))
            && (rest == ".tmp" || rest == ".old")
            && dead(pid)
        {
            remove(parent.join(entry));
        }
    }
    for entry in entries(out) {
        if let Some(stem) = entry.strip_prefix('.').and_then(|e| e.strip_suffix(".tmp"))
            && let Some((_, pid)) = stem.rsplit_once('.')
            && let Ok(pid) = pid.parse::<u32>()
            && dead(pid)
        {
            remove(out.join(entry));
        }
    }
    removed.extend(fmu::host::sweep::sweep_unpack_folders());
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("qimpc-folder-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_set_replaces_the_old_one_whole() {
        let d = scratch("swap");
        let out = d.join("receding");
        publish(&out, |dir| {
            fs::write(dir.join("a"), "1")?;
            fs::write(dir.join("b"), "1")
        })
        .unwrap();
        publish(&out, |dir| fs::write(dir.join("a"), "2")).unwrap();
        assert_eq!(fs::read_to_string(out.join("a")).unwrap(), "2");
        assert!(!out.join("b").exists(), "the old set is gone whole");
        let err = publish(&out, |_| -> io::Result<()> {
            Err(io::Error::other("disk full"))
        });
        assert!(err.is_err());
        assert_eq!(fs::read_to_string(out.join("a")).unwrap(), "2");
        let names: Vec<_> = fs::read_dir(&d)
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("receding")]);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_second_writer_is_refused_until_the_first_lets_go() {
        let d = scratch("lock");
        let out = d.join("online");
        // A lock file left by a process that died holds no lock.
        fs::write(d.join(".online.lock"), format!("{}", i32::MAX)).unwrap();
        let lock = Lock::take(&out).unwrap();
        let err = Lock::take(&out).unwrap_err().to_string();
        let me = std::process::id();
        assert!(
            err.contains(&format!("another qimpc-cosim (pid {me},")),
            "{err}"
        );
        drop(lock);
        let again = Lock::take(&out).unwrap();
        drop(again);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn targets_that_are_files_or_foreign_folders_are_refused() {
        let d = scratch("target");
        fs::write(d.join("f"), "x").unwrap();
        let e = check_target(&d.join("f"), true).unwrap_err().to_string();
        assert!(e.contains("is a file, not a folder"), "{e}");
        fs::create_dir_all(d.join("docs")).unwrap();
        fs::write(d.join("docs/notes.txt"), "x").unwrap();
        let e = check_target(&d.join("docs"), true).unwrap_err().to_string();
        assert!(e.contains("holds no qimpc results"), "{e}");
        assert!(check_target(&d.join("new"), false).is_ok());
        fs::remove_dir_all(&d).unwrap();
    }

    /// A summary.json as a run writes it (the fields [`is_results`] reads).
    fn run_summary() -> String {
        serde_json::json!({
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "provenance": {
                "qimpc_version": "0.1.0",
                "command_line": ["qimpc-cosim"],
                "plant": { "sha256": "ab" }
            }
        })
        .to_string()
    }

    #[test]
    fn earlier_results_are_replaced_with_overwrite_only() {
        let d = scratch("overwrite");
        let out = d.join("set");
        fs::create_dir_all(out.join("seeds/0")).unwrap();
        fs::write(out.join("summary.json"), run_summary()).unwrap();
        fs::write(out.join("states.svg"), "<svg/>").unwrap();
        let e = check_target(&out, false).unwrap_err().to_string();
        assert!(
            e.contains("holds the results of an earlier run: give --overwrite"),
            "{e}"
        );
        assert_eq!(check_target(&out, true).unwrap(), out);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_foreign_folder_with_a_summary_json_is_refused_even_with_overwrite() {
        let d = scratch("foreign");
        // Someone's project: notes, sources and a summary.json of their own.
        let out = d.join("mine");
        fs::create_dir_all(&out).unwrap();
        fs::write(out.join("summary.json"), "{\"total\": 3}").unwrap();
        fs::write(out.join("notes.md"), "keep me").unwrap();
        for overwrite in [false, true] {
            let e = check_target(&out, overwrite).unwrap_err().to_string();
            assert!(e.contains("holds no qimpc results"), "{e}");
        }
        // A genuine summary.json does not make the notes beside it results.
        fs::write(out.join("summary.json"), run_summary()).unwrap();
        let e = check_target(&out, true).unwrap_err().to_string();
        assert!(e.contains("holds no qimpc results"), "{e}");
        // Another format or a newer version is not ours to replace.
        fs::remove_file(out.join("notes.md")).unwrap();
        let other = run_summary().replace(FORMAT, "other-results");
        fs::write(out.join("summary.json"), other).unwrap();
        assert!(check_target(&out, true).is_err());
        let newer = run_summary().replace("\"version\":1", "\"version\":99");
        fs::write(out.join("summary.json"), newer).unwrap();
        assert!(check_target(&out, true).is_err());
        fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_dangling_link_as_out_is_refused_by_name() {
        let d = scratch("dangling");
        let out = d.join("out");
        std::os::unix::fs::symlink(d.join("nowhere"), &out).unwrap();
        let e = check_target(&out, true).unwrap_err().to_string();
        assert!(
            e.contains(&format!("{} is a symbolic link to nothing", out.display())),
            "{e}"
        );
        assert!(fs::symlink_metadata(&out).unwrap().file_type().is_symlink());
        fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_planted_lock_link_is_refused_and_its_target_untouched() {
        let d = scratch("locklink");
        let victim = d.join("victim.txt");
        fs::write(&victim, "precious").unwrap();
        std::os::unix::fs::symlink(&victim, d.join(".online.lock")).unwrap();
        let e = Lock::take(&d.join("online")).unwrap_err().to_string();
        assert!(
            e.contains(&format!(
                "{} is a symbolic link",
                d.join(".online.lock").display()
            )),
            "{e}"
        );
        assert_eq!(fs::read_to_string(&victim).unwrap(), "precious");
        // A dangling link there: nothing is created through it.
        fs::remove_file(d.join(".online.lock")).unwrap();
        std::os::unix::fs::symlink(d.join("created"), d.join(".online.lock")).unwrap();
        assert!(Lock::take(&d.join("online")).is_err());
        assert!(!d.join("created").exists());
        fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn latest_follows_the_newest_run_and_run_ids_differ() {
        let d = scratch("latest");
        let a = new_run_folder(&d);
        fs::create_dir_all(&a).unwrap();
        let b = new_run_folder(&d);
        assert_ne!(a, b);
        fs::create_dir_all(&b).unwrap();
        let name = |p: &Path| p.file_name().unwrap().to_string_lossy().into_owned();
        point_latest(&d, &name(&a)).unwrap();
        point_latest(&d, &name(&b)).unwrap();
        assert_eq!(fs::read_link(d.join(LATEST)).unwrap(), Path::new(&name(&b)));
        let id = name(&a);
        assert_eq!(id.len(), "20261222T120102Z-abcd".len(), "{id}");
        assert!(id.ends_with(|c: char| c.is_ascii_hexdigit()), "{id}");
        // A real folder named latest is not replaced.
        let e = d.join("e");
        fs::create_dir_all(e.join(LATEST)).unwrap();
        assert!(point_latest(&e, "x").is_err());
        assert!(e.join(LATEST).is_dir());
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn sweep_removes_only_what_dead_processes_left() {
        let d = scratch("sweep");
        let out = d.join("receding");
        fs::create_dir_all(&out).unwrap();
        let dead = i32::MAX;
        let me = std::process::id();
        fs::create_dir_all(d.join(format!(".receding.{dead}.tmp"))).unwrap();
        fs::create_dir_all(d.join(format!(".receding.{me}.tmp"))).unwrap();
        fs::write(out.join(format!(".trajectory.csv.{dead}.tmp")), "x").unwrap();
        fs::write(out.join("summary.json"), "{}").unwrap();
        let unpack = std::env::temp_dir().join(format!("qimpc-fmu-{dead}-abc"));
        fs::create_dir_all(&unpack).unwrap();
        let removed = sweep(&out);
        // Exactly these three of this test's (other dead processes' unpack
        // folders in the temporary directory may go too).
        let ours: Vec<_> = removed
            .iter()
            .filter(|p| p.starts_with(&d) || **p == unpack)
            .collect();
        assert_eq!(ours.len(), 3, "{removed:?}");
        assert!(!unpack.exists());
        assert!(d.join(format!(".receding.{me}.tmp")).exists());
        assert!(out.join("summary.json").exists());
        fs::remove_dir_all(&d).unwrap();
    }
}
