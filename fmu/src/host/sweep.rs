//! Unpack folders of processes that died: an FMU that crashes its host
//! (a signal, `exit`, an abort) leaves the host's private copy of it in
//! the temporary directory. [`sweep_unpack_folders`] removes those of dead
//! processes; [`super::Fmu::open`] runs it once per process.

use std::path::{Path, PathBuf};

/// The prefixes of the folders swept, each followed by `<pid>-`: the host's
/// FMU copies and SSP unpack folders.
pub const UNPACK_PREFIXES: [&str; 2] = ["qimpc-fmu-", "qimpc-ssp-"];

/// Whether process `pid` exists (on Unix, `kill(pid, 0)`; a process of
/// another user counts as alive). Elsewhere every process counts as alive.
pub fn process_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return false;
        };
        if pid <= 0 {
            return false;
        }
        // SAFETY: signal 0 only checks that the process exists.
        let r = unsafe { libc::kill(pid, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// The pid in `name` = `<prefix><pid>-...`, for one of [`UNPACK_PREFIXES`].
pub(crate) fn owner_pid(name: &str) -> Option<u32> {
    UNPACK_PREFIXES.iter().find_map(|p| {
        let (pid, rest) = name.strip_prefix(p)?.split_once('-')?;
        (!rest.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
            .then(|| pid.parse().ok())
            .flatten()
    })
}

/// Removes, from the folder `tmp`, the unpack folders (`qimpc-fmu-<pid>-*`,
/// `qimpc-ssp-<pid>-*`) of processes that no longer run, when they are
/// real folders (not links) of this user. Returns what it removed.
pub fn sweep_unpack_folders_in(tmp: &Path) -> Vec<PathBuf> {
    let mut removed = vec![];
    let Ok(entries) = std::fs::read_dir(tmp) else {
        return removed;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(owner_pid) else {
            continue;
        };
        if pid == std::process::id() || process_alive(pid) {
            continue;
        }
        let path = entry.path();
        let Ok(meta) = std::fs::symlink_metadata(&path) else {
            continue;
        };
        if !meta.is_dir() || !owned_by_me(&meta) {
            continue;
        }
        if std::fs::remove_dir_all(&path).is_ok() {
            removed.push(path);
        }
    }
    removed
}

/// [`sweep_unpack_folders_in`] the system's temporary directory.
pub fn sweep_unpack_folders() -> Vec<PathBuf> {
    sweep_unpack_folders_in(&std::env::temp_dir())
}

/// Runs [`sweep_unpack_folders`] once in this process.
pub(crate) fn sweep_once() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = sweep_unpack_folders();
    });
}

#[cfg(unix)]
fn owned_by_me(meta: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    // SAFETY: geteuid has no preconditions.
    meta.uid() == unsafe { libc::geteuid() }
}

#[cfg(not(unix))]
fn owned_by_me(_: &std::fs::Metadata) -> bool {
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_folders_of_dead_processes_go() {
        let tmp = tempfile::tempdir().unwrap();
        let dead = i32::MAX as u32;
        let me = std::process::id();
        let mk = |n: &str| {
            let p = tmp.path().join(n);
            std::fs::create_dir_all(p.join("binaries")).unwrap();
            p
        };
        let gone = [
            mk(&format!("qimpc-fmu-{dead}-abc")),
            mk(&format!("qimpc-ssp-{dead}-xyz")),
        ];
        let kept = [
            mk(&format!("qimpc-fmu-{me}-abc")),
            mk("qimpc-fmu-notapid-abc"),
            mk(&format!("qimpc-fmu-{dead}")),
            mk(&format!("other-{dead}-abc")),
        ];
        // A file and a link of the pattern are left alone.
        std::fs::write(tmp.path().join(format!("qimpc-fmu-{dead}-file")), "x").unwrap();
        #[cfg(unix)]
        std::os::unix::fs::symlink(&kept[0], tmp.path().join(format!("qimpc-fmu-{dead}-link")))
            .unwrap();
        let mut removed = sweep_unpack_folders_in(tmp.path());
        removed.sort();
        assert_eq!(removed, gone.to_vec());
        assert!(kept.iter().all(|p| p.exists()));
        assert!(tmp.path().join(format!("qimpc-fmu-{dead}-file")).exists());
        assert!(kept[0].join("binaries").exists(), "the link's target stays");
    }
}
