//! Sessions: a unique id per server run and the recording files named after it.

use std::fs::OpenOptions;
use std::io::ErrorKind;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::Context as _;

/// Creates `dir` if needed and reserves a fresh `<stem>.rrd` in it, where `stem` starts with
/// `session_id`. Never returns the path of an existing file: the file is created with
/// `create_new`, so two servers started in the same second get different names.
pub fn reserve_recording(dir: &Path, session_id: &str) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the recordings folder {}", dir.display()))?;
    for n in 1..1000 {
        let name = if n == 1 {
            format!("{session_id}.rrd")
        } else {
            format!("{session_id}-{n}.rrd")
        };
        let path = dir.join(name);
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(_) => return Ok(path),
            Err(e) if e.kind() == ErrorKind::AlreadyExists => continue,
            Err(e) => {
                return Err(e).with_context(|| format!("cannot create {}", path.display()));
            }
        }
    }
    anyhow::bail!(
        "cannot find a free recording name for session {session_id} in {}",
        dir.display()
    )
}

/// A session id from the current UTC time: `session-YYYYMMDD-HHMMSS`.
pub fn new_session_id() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    session_id_at(secs)
}

/// The current UTC time as `YYYY-MM-DDTHH:MM:SSZ`.
pub(crate) fn utc_now_text() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    utc_text(secs)
}

/// A Unix time as `YYYY-MM-DDTHH:MM:SSZ`.
pub(crate) fn utc_text(unix_secs: u64) -> String {
    let (y, m, d) = civil_from_days((unix_secs / 86_400) as i64);
    let rem = unix_secs % 86_400;
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

fn session_id_at(unix_secs: u64) -> String {
    let days = (unix_secs / 86_400) as i64;
    let rem = unix_secs % 86_400;
    let (y, m, d) = civil_from_days(days);
    format!(
        "session-{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// The proleptic Gregorian date of a day count since 1970-01-01 (Howard Hinnant's algorithm).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn session_ids_are_utc_timestamps() {
        assert_eq!(session_id_at(0), "session-19700101-000000");
        // 2026-12-12 05:30:15 UTC.
        assert_eq!(session_id_at(1_797_053_415), "session-20261212-053015");
        // A leap day.
        assert_eq!(session_id_at(951_782_400), "session-20000229-000000");
        assert_eq!(utc_text(1_797_053_415), "2026-12-12T05:30:15Z");
    }

    #[test]
    fn never_reuses_a_recording_name() {
        let dir = tempfile::tempdir().unwrap();
        let first = reserve_recording(dir.path(), "s").unwrap();
        std::fs::write(&first, b"earlier recording").unwrap();
        let second = reserve_recording(dir.path(), "s").unwrap();
        assert_ne!(first, second);
        assert_eq!(std::fs::read(&first).unwrap(), b"earlier recording");
        assert_eq!(second.file_name().unwrap(), "s-2.rrd");
    }
}
