//! Where a result comes from: the version and git commit of the build, the date of the run and
//! the machine (OS, architecture, CPU count). Written into the MCAP recordings' metadata
//! ([`crate::record::McapRecorder`]) and, by `nsa-report`, into `report.md` and the
//! `provenance` object of `summary.json`, apart from the results so that those stay bitwise
//! deterministic.

use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::OnceLock;

static COMMIT: OnceLock<String> = OnceLock::new();

/// Sets the git commit that [`Provenance::current`] reports (the CLI calls it first thing with
/// the commit its build script recorded); without it the commit is "unknown". Only the first
/// call counts.
pub fn set_commit(commit: &str) {
    let _ = COMMIT.set(commit.to_string());
}

/// The machine a run ran on.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Machine {
    /// `std::env::consts::OS` ("linux", "macos", "windows").
    pub os: String,
    /// `std::env::consts::ARCH` ("x86_64", "aarch64").
    pub arch: String,
    /// Available parallelism (logical CPUs this process may use).
    pub cpus: usize,
}

/// Version, commit, date and machine of a run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Provenance {
    /// The workspace version (`CARGO_PKG_VERSION`).
    pub version: String,
    /// `git rev-parse HEAD` at the CLI's build time (see [`set_commit`]), or "unknown" (built
    /// outside a git checkout, or a library user that did not set it).
    pub commit: String,
    /// The date and time of the run, UTC, ISO 8601 (`2026-12-15T03:04:05Z`).
    pub date: String,
    pub machine: Machine,
}

impl Provenance {
    /// The provenance of a run starting now.
    pub fn current() -> Self {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        Provenance {
            version: env!("CARGO_PKG_VERSION").to_string(),
            commit: COMMIT.get().map_or("unknown", String::as_str).to_string(),
            date: iso8601_utc(secs),
            machine: Machine {
                os: std::env::consts::OS.to_string(),
                arch: std::env::consts::ARCH.to_string(),
                cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
            },
        }
    }

    /// Flat `key → value` strings (`machine.os`, ...), as MCAP metadata records hold them.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            ("version".to_string(), self.version.clone()),
            ("commit".to_string(), self.commit.clone()),
            ("date".to_string(), self.date.clone()),
            ("machine.os".to_string(), self.machine.os.clone()),
            ("machine.arch".to_string(), self.machine.arch.clone()),
            ("machine.cpus".to_string(), self.machine.cpus.to_string()),
        ])
    }
}

/// `secs` since 1970-01-01T00:00:00Z as `YYYY-MM-DDThh:mm:ssZ` (proleptic Gregorian calendar,
/// H. Hinnant's `civil_from_days`).
pub fn iso8601_utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_are_utc_iso8601() {
        assert_eq!(iso8601_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(iso8601_utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(iso8601_utc(1_798_000_000), "2026-12-23T04:26:40Z");
        assert_eq!(iso8601_utc(4_107_542_399), "2100-02-28T23:59:59Z");
    }

    #[test]
    fn the_current_provenance_is_complete() {
        let p = Provenance::current();
        assert_eq!(p.version, env!("CARGO_PKG_VERSION"));
        assert!(
            p.commit == "unknown"
                || (p.commit.len() == 40 && p.commit.chars().all(|c| c.is_ascii_hexdigit())),
            "{}",
            p.commit
        );
        assert!(p.machine.cpus >= 1 && !p.machine.os.is_empty());
        let m = p.to_map();
        assert_eq!(m["machine.cpus"], p.machine.cpus.to_string());
        assert_eq!(m.len(), 6);
    }
}
