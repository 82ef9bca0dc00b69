//! Bounded reading of zip archives (FMUs, SSPs): an entry is refused when its declared size
//! is above the limit, and reading stops as soon as the inflated stream passes the limit (a
//! zip's declared size can lie). Extraction keeps every file inside the target directory
//! (names that climb out with `..` or are absolute are refused) and refuses symbolic links.

use std::io::Read;
use std::path::Path;

/// Why a bounded zip read failed; the caller adds the archive's path.
#[derive(Debug)]
pub enum UnzipError {
    /// The entry does not exist.
    Missing,
    /// The entry's declared or inflated size is above `limit`.
    TooLarge {
        entry: String,
        /// The size in the entry's header.
        declared: u64,
        limit: u64,
        /// `true` when the header was within the limit but the stream inflated past it.
        inflated: bool,
    },
    /// Anything else (corrupt data, a write error, a refused name), as a message.
    Other(String),
}

impl std::fmt::Display for UnzipError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Missing => write!(f, "no such entry"),
            Self::TooLarge {
                entry,
                declared,
                limit,
                inflated: false,
            } => write!(
                f,
                "entry {entry} declares {declared} bytes, more than the limit of {limit} bytes"
            ),
            Self::TooLarge {
                entry,
                declared,
                limit,
                inflated: true,
            } => write!(
                f,
                "entry {entry} inflates past the limit of {limit} bytes (its header declares {declared} bytes)"
            ),
            Self::Other(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for UnzipError {}

/// Copies at most `limit` bytes of `reader` into `out`; one byte more is an error.
fn copy_bounded(
    reader: &mut dyn Read,
    out: &mut dyn std::io::Write,
    entry: &str,
    declared: u64,
    limit: u64,
) -> Result<u64, UnzipError> {
    let mut bounded = reader.take(limit.saturating_add(1));
    let n =
        std::io::copy(&mut bounded, out).map_err(|e| UnzipError::Other(format!("{entry}: {e}")))?;
    if n > limit {
        return Err(UnzipError::TooLarge {
            entry: entry.to_string(),
            declared,
            limit,
            inflated: true,
        });
    }
    Ok(n)
}

/// Reads the entry `name` whole, refusing it above `limit` bytes (declared or inflated).
pub fn read_entry<R: Read + std::io::Seek>(
    archive: &mut zip::ZipArchive<R>,
    name: &str,
    limit: u64,
) -> Result<Vec<u8>, UnzipError> {
    let mut entry = archive.by_name(name).map_err(|_| UnzipError::Missing)?;
    let declared = entry.size();
    if declared > limit {
        return Err(UnzipError::TooLarge {
            entry: name.to_string(),
            declared,
            limit,
            inflated: false,
        });
    }
    // The declared size is only a hint (bounded by the limit) for the allocation.
    let mut buf = Vec::with_capacity(declared.min(1 << 20) as usize);
    copy_bounded(&mut entry, &mut buf, name, declared, limit)?;
    Ok(buf)
}

/// Extracts the entries for which `wanted(name)` holds into `dir`, refusing any entry whose
/// declared or inflated size is above `entry_limit`, and stopping when all extracted entries
/// together pass `total_limit`. Returns the number of bytes written.
pub fn extract<R: Read + std::io::Seek>(
    archive: &mut zip::ZipArchive<R>,
    dir: &Path,
    wanted: &dyn Fn(&str) -> bool,
    entry_limit: u64,
    total_limit: u64,
) -> Result<u64, UnzipError> {
    let mut total = 0u64;
    for i in 0..archive.len() {
        let mut entry = archive
            .by_index(i)
            .map_err(|e| UnzipError::Other(format!("entry {i}: {e}")))?;
        let name = entry
            .name()
            .map(|n| n.into_owned())
            .unwrap_or_else(|_| String::from_utf8_lossy(entry.name_raw()).into_owned());
        if !wanted(&name) {
            continue;
        }
        let rel = entry.enclosed_name().ok_or_else(|| {
            UnzipError::Other(format!(
                "entry {name} would be written outside the unpack directory"
            ))
        })?;
        if entry.is_symlink() {
            return Err(UnzipError::Other(format!(
                "entry {name} is a symbolic link (refused)"
            )));
        }
        let target = dir.join(&rel);
        if entry.is_dir() {
            std::fs::create_dir_all(&target)
                .map_err(|e| UnzipError::Other(format!("{name}: {e}")))?;
            continue;
        }
        let declared = entry.size();
        if declared > entry_limit {
            return Err(UnzipError::TooLarge {
                entry: name,
                declared,
                limit: entry_limit,
                inflated: false,
            });
        }
        if let Some(parent) = target.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|e| UnzipError::Other(format!("{name}: {e}")))?;
        }
        let mut out = std::fs::File::create(&target)
            .map_err(|e| UnzipError::Other(format!("{name}: {e}")))?;
        let room = entry_limit.min(total_limit.saturating_sub(total));
        let n = copy_bounded(&mut entry, &mut out, &name, declared, room).map_err(|e| {
            match e {
                UnzipError::TooLarge { .. } if room < entry_limit => UnzipError::Other(format!(
                    "the extracted entries pass the limit of {total_limit} bytes in all (at entry {name})"
                )),
                UnzipError::TooLarge {
                    entry,
                    declared,
                    inflated,
                    ..
                } => UnzipError::TooLarge {
                    entry,
                    declared,
                    limit: entry_limit,
                    inflated,
                },
                e => e,
            }
        })?;
        total += n;
        #[cfg(unix)]
        if let Some(mode) = entry.unix_mode() {
            use std::os::unix::fs::PermissionsExt;
            // Owner may always read and write; execute bits as archived; nothing special.
            let mode = (mode & 0o755) | 0o600;
            let _ = std::fs::set_permissions(&target, std::fs::Permissions::from_mode(mode));
        }
    }
    Ok(total)
}
