//! Results of the xtask commands never replace earlier ones: each run
//! writes `results/<task>/<run-id>/` (`<run-id>` the UTC start time and a
//! suffix, as `qimpc-cosim` names its run folders) and points
//! `results/<task>/latest` at it.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// `YYYYMMDDTHHMMSSZ` of `secs` seconds after the Unix epoch (UTC).
fn stamp(secs: u64) -> String {
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Days to the civil date (H. Hinnant's algorithm, proleptic Gregorian).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// A new folder name: the UTC time and 4 hex digits from the pid and clock.
pub fn run_id() -> String {
    let now = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    let mix = (now.subsec_nanos() ^ std::process::id().rotate_left(16)).wrapping_mul(0x9E37_79B9);
    format!("{}-{:04x}", stamp(now.as_secs()), mix >> 16 & 0xffff)
}

/// A folder `parent/<run-id>` that does not exist yet, created.
pub fn new_run_dir(parent: &Path) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(parent)?;
    loop {
        let dir = parent.join(run_id());
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(anyhow::anyhow!("cannot create {}: {e}", dir.display())),
        }
    }
}

/// Points `dir`'s parent's `latest` at `dir` (a new link renamed over the
/// old one; something there that is not a link is left alone).
pub fn point_latest(dir: &Path) -> anyhow::Result<()> {
    let parent = dir.parent().unwrap_or(Path::new("."));
    let name = dir.file_name().unwrap_or_default();
    let link = parent.join("latest");
    if std::fs::symlink_metadata(&link).is_ok_and(|m| !m.file_type().is_symlink()) {
        anyhow::bail!("{} is not a symbolic link: left as it is", link.display());
    }
    let tmp = parent.join(format!(".latest.{}.tmp", std::process::id()));
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(name, &tmp)?;
    std::fs::rename(&tmp, &link)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_utc_calendar_times() {
        assert_eq!(stamp(0), "19700101T000000Z");
        assert_eq!(stamp(951_782_400), "20000229T000000Z");
        assert_eq!(stamp(1_797_940_862), "20261222T120102Z");
    }

    #[test]
    fn two_runs_get_two_folders_and_latest_the_second() {
        let d = std::env::temp_dir().join(format!("qimpc-xtask-runs-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let a = new_run_dir(&d).unwrap();
        let b = new_run_dir(&d).unwrap();
        assert_ne!(a, b);
        point_latest(&a).unwrap();
        point_latest(&b).unwrap();
        assert_eq!(
            std::fs::read_link(d.join("latest")).unwrap(),
            Path::new(b.file_name().unwrap())
        );
        std::fs::remove_dir_all(&d).unwrap();
    }
}
