//! Output files put in place whole: a finished temporary file replaces the
//! destination with one rename, so a reader never sees half a file.

use std::io;
use std::path::Path;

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
