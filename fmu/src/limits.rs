//! The size and depth limits applied to what comes from outside (FMU
//! archives and folders, their descriptions, input tables, the states an FMU
//! serializes), and one way to read a file under a size cap.
//!
//! | What | Limit |
//! |---|---|
//! | `modelDescription.xml`, from any source | [`MAX_DESCRIPTION_SIZE`] = 64 MiB |
//! | XML element nesting of a description | [`MAX_XML_DEPTH`] = 256 |
//! | total unpacked size of an FMU | [`DEFAULT_MAX_UNPACKED_SIZE`] = 1 GiB |
//! | a state from `fmi2SerializedFMUstateSize` | [`MAX_SERIALIZED_STATE_SIZE`] = 256 MiB |
//! | a CSV input table | [`MAX_TABLE_SIZE`] = 256 MiB, lines of at most [`MAX_TABLE_LINE`] = 1 MiB, at most [`MAX_TABLE_COLUMNS`] = 65 536 columns |
//! | values of FMI 3.0 variables (array elements), one and all | [`MAX_ARRAY_VALUES`] = 1 048 576 |
//! | rows of a `simulate` run | [`DEFAULT_MAX_ROWS`] = 1 000 000 (raise it with `SimulateOptions::max_rows`, `--max-rows`) |
//! | values (rows x columns) of a `simulate` run | [`max_values`]: [`DEFAULT_MAX_VALUES`] = 2^25, raised with the row limit |

use std::io::{self, Read};
use std::path::Path;

/// The largest `modelDescription.xml` read, from an archive entry, an
/// unpacked file or a folder FMU (64 MiB).
pub const MAX_DESCRIPTION_SIZE: u64 = 64 << 20;

/// The deepest element nesting accepted in a `modelDescription.xml` (256).
/// FMI 2.0 descriptions nest about 6 deep (vendor annotations a few more);
/// the limit keeps the recursive DOM builders far from the stack's end.
pub const MAX_XML_DEPTH: usize = 256;

/// The most values the FMI 3.0 variables of a description may hold, each
/// and together (array elements count one each): a `<Dimension>` of 1e18
/// is refused before anything is allocated.
pub const MAX_ARRAY_VALUES: usize = 1 << 20;

/// The default limit on the total unpacked size of an FMU (1 GiB).
pub const DEFAULT_MAX_UNPACKED_SIZE: u64 = 1 << 30;

/// The largest serialized FMU state the host allocates (256 MiB): an FMU
/// reporting more from `fmi2SerializedFMUstateSize` is refused.
pub const MAX_SERIALIZED_STATE_SIZE: usize = 256 << 20;

/// The largest CSV input table read (256 MiB).
pub const MAX_TABLE_SIZE: u64 = 256 << 20;

/// The longest line of a CSV input table (1 MiB).
pub const MAX_TABLE_LINE: u64 = 1 << 20;

/// The most columns of a CSV input table, the time included (65 536).
pub const MAX_TABLE_COLUMNS: usize = 1 << 16;

/// The default limit on the rows a `simulate` run records (1 000 000: about
/// 32 bytes per value, so 10 columns take some 300 MiB).
pub const DEFAULT_MAX_ROWS: u64 = 1_000_000;

/// The most values (rows x columns, the time included) a `simulate` run
/// records at the default row limit (2^25, about 1 GiB at 32 bytes a
/// value): a million-element output array fits in a few rows, not in a
/// thousand.
pub const DEFAULT_MAX_VALUES: u64 = 1 << 25;

/// The value limit of a run whose row limit is `max_rows`: the default
/// [`DEFAULT_MAX_VALUES`], raised in proportion when the row limit is
/// raised above [`DEFAULT_MAX_ROWS`].
pub fn max_values(max_rows: u64) -> u64 {
    let scaled = DEFAULT_MAX_VALUES as f64 * (max_rows as f64 / DEFAULT_MAX_ROWS as f64);
    (scaled.min(u64::MAX as f64) as u64).max(DEFAULT_MAX_VALUES)
}

/// The most continuous states or event indicators a Model Exchange FMU may
/// declare (the host allocates arrays of these lengths).
pub const MAX_ME_ARRAY_LEN: usize = 1 << 20;

/// The most event-update iterations (`fmi2NewDiscreteStates` asking for
/// another) at one time instant before the host gives up.
pub const MAX_EVENT_ITERATIONS: u32 = 1000;

/// The most events within one communication step before the host gives up
/// (an FMU whose events never settle, or chatter without end).
pub const MAX_EVENTS_PER_STEP: u32 = 100_000;

/// `n` bytes for a message: "64 MiB", "1 GiB", "4096 bytes".
pub fn bytes_text(n: u64) -> String {
    if n >= 1 << 30 && n % (1 << 30) == 0 {
        format!("{} GiB", n >> 30)
    } else if n >= 1 << 20 && n % (1 << 20) == 0 {
        format!("{} MiB", n >> 20)
    } else {
        format!("{n} bytes")
    }
}

/// The error of a read that went over its cap.
pub fn too_large(limit: u64) -> io::Error {
    io::Error::new(
        io::ErrorKind::InvalidData,
        format!("larger than the limit of {}", bytes_text(limit)),
    )
}

/// Reads at most `limit` bytes from `reader`; more is an error
/// ([`too_large`]). Nothing beyond `limit + 1` bytes is read, so an endless
/// source (`/dev/zero`) costs `limit` bytes of memory at most.
pub fn read_limited_from(reader: impl Read, limit: u64) -> io::Result<Vec<u8>> {
    let mut bytes = vec![];
    reader
        .take(limit.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(limit));
    }
    Ok(bytes)
}

/// Reads the file at `path` (at most `limit` bytes: more is an error, and
/// no more than that is read). Folders are refused.
///
/// The one helper for every file read whole from outside (descriptions,
/// configs): `fmu::limits::read_to_string_limited(path, limit)`.
pub fn read_limited(path: &Path, limit: u64) -> io::Result<Vec<u8>> {
    let file = std::fs::File::open(path)?;
    if file.metadata()?.is_dir() {
        return Err(io::Error::new(io::ErrorKind::IsADirectory, "is a folder"));
    }
    read_limited_from(file, limit)
}

/// [`read_limited`] as UTF-8 text.
pub fn read_to_string_limited(path: &Path, limit: u64) -> io::Result<String> {
    String::from_utf8(read_limited(path, limit)?)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("not UTF-8 text: {e}")))
}

/// Reads a file found inside an FMU: a symbolic link or anything but a
/// regular file is refused (so a link to `/dev/zero` or to a file outside
/// is never opened), then at most `limit` bytes are read.
#[cfg(unix)]
pub fn read_inside_limited(path: &Path, limit: u64) -> io::Result<Vec<u8>> {
    use std::os::unix::fs::OpenOptionsExt;
    let meta = std::fs::symlink_metadata(path)?;
    if meta.file_type().is_symlink() {
        return Err(io::Error::other("is a symbolic link"));
    }
    if !meta.is_file() {
        return Err(io::Error::other("is not a regular file"));
    }
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)?;
    read_limited_from(file, limit)
}

/// Where the depth check of [`check_xml_depth`] failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TooDeep {
    /// The 1-based line of the element that went past the limit.
    pub line: usize,
    /// The limit.
    pub limit: usize,
}

/// Checks, without building a tree and without recursion, that no element
/// of the XML `text` is nested deeper than `limit`. Comments, CDATA,
/// processing instructions, the DOCTYPE and quoted attribute values are
/// skipped; malformed text is left for the parser to report.
pub fn check_xml_depth(text: &str, limit: usize) -> Result<(), TooDeep> {
    let b = text.as_bytes();
    let find = |from: usize, pat: &[u8]| -> usize {
        b[from.min(b.len())..]
            .windows(pat.len())
            .position(|w| w == pat)
            .map_or(b.len(), |p| from + p + pat.len())
    };
    let mut depth = 0usize;
    let mut i = 0;
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = find(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = find(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = find(i + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            // DOCTYPE (with an internal subset in brackets) or stray markup.
            let mut j = i + 2;
            let mut brackets = 0usize;
            while j < b.len() {
                match b[j] {
                    b'[' => brackets += 1,
                    b']' => brackets = brackets.saturating_sub(1),
                    b'>' if brackets == 0 => break,
                    _ => {}
                }
                j += 1;
            }
            i = j + 1;
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i = find(i + 2, b">");
        } else {
            // A start tag: find its end outside quoted attribute values.
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (None, q @ (b'"' | b'\'')) => quote = Some(q),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            let self_closing = j > i + 1 && j < b.len() && b[j - 1] == b'/';
            if !self_closing {
                depth += 1;
                if depth > limit {
                    let line = 1 + b[..i].iter().filter(|&&c| c == b'\n').count();
                    return Err(TooDeep { line, limit });
                }
            }
            i = j + 1;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_counts_elements_only() {
        let ok = r#"<?xml version="1.0"?><!-- <a><a><a> --><r a="<x>" b='>'><s/><t><![CDATA[<u><u>]]></t></r>"#;
        assert_eq!(check_xml_depth(ok, 2), Ok(()));
        assert_eq!(check_xml_depth(ok, 1), Err(TooDeep { line: 1, limit: 1 }));
        let deep = format!("<r>\n{}{}</r>", "<a>".repeat(300), "</a>".repeat(300));
        assert_eq!(
            check_xml_depth(&deep, 256),
            Err(TooDeep {
                line: 2,
                limit: 256
            })
        );
        assert_eq!(check_xml_depth(&deep, 301), Ok(()));
        // Siblings do not add up.
        assert_eq!(check_xml_depth(&"<a></a>".repeat(1000), 1), Ok(()));
        // Truncated text ends the scan without a panic.
        for cut in [
            "<a",
            "<!--",
            "<![CDATA[",
            "<?x",
            "<!DOCTYPE [",
            "</",
            "<a b=\"",
        ] {
            let _ = check_xml_depth(cut, 4);
        }
    }

    #[test]
    fn reads_are_capped() {
        let zero = Path::new("/dev/zero");
        if zero.exists() {
            let e = read_limited(zero, 1000).unwrap_err();
            assert_eq!(e.to_string(), "larger than the limit of 1000 bytes");
        }
        assert_eq!(read_limited_from(&b"abc"[..], 3).unwrap(), b"abc");
        assert!(read_limited_from(&b"abcd"[..], 3).is_err());
        assert_eq!(bytes_text(64 << 20), "64 MiB");
        assert_eq!(bytes_text(1 << 30), "1 GiB");
        assert!(read_limited(Path::new("/"), 10).is_err());
    }
}
