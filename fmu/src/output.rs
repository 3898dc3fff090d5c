//! Output files put in place whole: a finished temporary file replaces the
//! destination with one rename, so a reader never sees half a file.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};

/// The temporary name an output `out` is written under before it is put in
/// place: `.<name>.<pid>.tmp` beside it.
pub fn temp_path(out: &Path) -> PathBuf {
    let dir = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    dir.join(format!(".{name}.{}.tmp", std::process::id()))
}

/// An output being written under its [`temp_path`]: the temporary file is
/// removed when this is dropped before [`Staged::commit`], so a write that
/// fails at any point (a full disk, a file size limit) leaves nothing
/// behind.
#[derive(Debug)]
pub struct Staged {
    tmp: PathBuf,
    committed: bool,
}

impl Staged {
    /// Creates (or truncates) the temporary file of `out`; returns the
    /// guard and the file to write.
    pub fn create(out: &Path) -> io::Result<(Staged, File)> {
        let tmp = temp_path(out);
        let file = File::create(&tmp)?;
        Ok((
            Staged {
                tmp,
                committed: false,
            },
            file,
        ))
    }

    /// The temporary file.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Puts the finished temporary file at `out` ([`replace`]); on an error
    /// the temporary file is removed.
    pub fn commit(mut self, out: &Path) -> io::Result<()> {
        replace(&self.tmp, out)?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Moves the finished temporary file `tmp` to `out` with one rename. An
/// `out` that exists and is neither a regular file nor a folder (`/dev/null`,
/// `/dev/stdout`, a named pipe) is written into instead, and `tmp` removed:
/// a rename would replace the device node itself.
pub fn replace(tmp: &Path, out: &Path) -> io::Result<()> {
    match std::fs::metadata(out) {
        Ok(meta) if !meta.is_file() && !meta.is_dir() => {
            let copied = std::fs::File::open(tmp).and_then(|mut from| {
                let mut to = std::fs::OpenOptions::new().write(true).open(out)?;
                io::copy(&mut from, &mut to).map(|_| ())
            });
            let _ = std::fs::remove_file(tmp);
            copied
        }
        _ => std::fs::rename(tmp, out),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_device_stays_a_device() {
        use std::os::unix::fs::FileTypeExt;
        let dir = tempfile::tempdir().unwrap();
        let tmp = dir.path().join("x.tmp");
        std::fs::write(&tmp, b"bytes").unwrap();
        replace(&tmp, Path::new("/dev/null")).unwrap();
        let kind = std::fs::metadata("/dev/null").unwrap().file_type();
        assert!(kind.is_char_device(), "/dev/null was replaced: {kind:?}");
        assert!(!tmp.exists(), "the temporary file is left behind");
    }

    #[test]
    fn a_write_that_fails_leaves_no_temporary_file() {
        use std::io::Write;
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("x.fmu");
        let failed = (|| -> io::Result<()> {
            let (staged, mut file) = Staged::create(&out)?;
            file.write_all(b"half an archive")?;
            assert!(staged.path().exists());
            Err(io::Error::other("No space left on device"))?;
            staged.commit(&out)
        })();
        assert!(failed.is_err());
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().flatten().collect();
        assert!(left.is_empty(), "left behind: {left:?}");
        let (staged, mut file) = Staged::create(&out).unwrap();
        file.write_all(b"whole").unwrap();
        staged.commit(&out).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"whole");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_file_is_replaced_by_rename() {
        let dir = tempfile::tempdir().unwrap();
        let (tmp, out) = (dir.path().join("x.tmp"), dir.path().join("x"));
        std::fs::write(&out, b"old").unwrap();
        std::fs::write(&tmp, b"new").unwrap();
        replace(&tmp, &out).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"new");
        assert!(!tmp.exists());
    }
}
