//! Reading config text: bounded reads, plain names, the line of a key,
//! and the magnitudes every config value is held to.

use std::path::Path;

/// The largest learning rate accepted: beyond it an update turns the angles
/// into noise (and 1e308 into infinity).
pub const MAX_LR: f64 = 1e3;

/// The largest magnitude of a cost target or initial state and the largest
/// cost weight accepted: beyond them a squared error times a weight
/// overflows to infinity and the gradient to NaN.
pub const MAX_COST_MAGNITUDE: f64 = 1e12;

/// The largest experiment TOML read (1 MiB): a config is a few hundred bytes.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// Reads at most `limit` bytes of the text file `path`; a larger file (or an
/// endless one like `/dev/zero`) is an error naming the limit.
pub fn read_bounded(path: &Path, limit: u64) -> std::io::Result<String> {
    use std::io::Read as _;
    let f = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    f.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(std::io::Error::other(format!(
            "larger than {limit} bytes: not an experiment config"
        )));
    }
    String::from_utf8(bytes).map_err(|_| std::io::Error::other("not UTF-8 text"))
}

/// Whether `id` can name a results folder: 1 to 64 of `A-Z a-z 0-9 _ - .`,
/// not starting with a dot (no `..`, no `/`, no absolute path).
pub fn is_plain_name(id: &str) -> bool {
    !id.is_empty()
        && id.len() <= 64
        && !id.starts_with('.')
        && id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
}

/// The line (1-based) of the key `path` (`["cost", "target", "T4"]`) in the
/// TOML `text`, if it is there.
pub fn key_line(text: &str, path: &[&str]) -> Option<usize> {
    let doc = toml::de::DeTable::parse(text).ok()?;
    let mut table = doc.get_ref();
    let mut span = None;
    for (i, key) in path.iter().enumerate() {
        let (k, v) = table.iter().find(|(k, _)| k.get_ref().as_ref() == *key)?;
        span = Some(k.span());
        if i + 1 < path.len() {
            match v.get_ref() {
                toml::de::DeValue::Table(t) => table = t,
                _ => return None,
            }
        }
    }
    let start = span?.start;
    Some(text[..start.min(text.len())].matches('\n').count() + 1)
}
