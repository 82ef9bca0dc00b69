//! The FMU unpack cache: each FMU is unpacked once per content hash into
//! `<cache>/<sha256 of the .fmu file>/` and reused by every later run, so that opening an FMU
//! costs a hash, a few `stat` calls and the `dlopen` instead of inflating its binary.
//!
//! Where: [`ENV_FMU_CACHE`] (`NSA_FMU_CACHE`) names the directory, `off` (or `0`, or empty)
//! disables the cache; unset, it is `$XDG_CACHE_HOME/nsa-cosim/fmu`, else
//! `$HOME/.cache/nsa-cosim/fmu`. [`super::OpenOptions::cache`] overrides the environment.
//!
//! Safe to share between concurrent processes and threads:
//! - an entry is written into `<cache>/.tmp-<sha>-*`, completed by a stamp file
//!   ([`STAMP`], written last: the format version, the platform and every file's size), and
//!   renamed into place in one `rename(2)`; an interrupted unpack leaves only a `.tmp-` dir,
//!   which never looks complete and is removed by the next unpack of that FMU;
//! - on reuse the stamp is read and every listed file's size checked (cheap: one `stat` each);
//!   an entry without a stamp, with another format or platform, or with a missing or resized
//!   file is never used: it is moved aside and unpacked again;
//! - a complete entry is reused under a shared `flock` of `<cache>/<sha>.lock`, which the
//!   loaded FMU holds for as long as its library is loaded (so loads of one FMU by several
//!   threads or processes run side by side); unpacking, or replacing an incomplete entry,
//!   happens under the exclusive lock, so two runs never unpack the same FMU at the same
//!   time; the eviction below skips any entry whose lock it cannot take exclusively (an entry
//!   in use is never removed);
//! - the cache directory must belong to this user and be writable by no one else (it decides
//!   which binary is loaded), else opening is an error naming it;
//! - the cache is bounded: after a new entry is written, the least recently used entries past
//!   [`ENV_FMU_CACHE_ENTRIES`] (`NSA_FMU_CACHE_ENTRIES`, default
//!   [`DEFAULT_MAX_ENTRIES`]) are removed.
//!
//! Clearing the cache is removing the directory (`rm -rf ~/.cache/nsa-cosim/fmu`) while no
//! run uses it.

use super::{unzip, ImportError, Limits, ENV_MAX_UNPACKED_BYTES};
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

/// The environment variable that names the cache directory (`off`, `0` or empty: no cache).
pub const ENV_FMU_CACHE: &str = "NSA_FMU_CACHE";
/// The environment variable that bounds the number of cache entries.
pub const ENV_FMU_CACHE_ENTRIES: &str = "NSA_FMU_CACHE_ENTRIES";
/// Default bound on the number of cache entries.
pub const DEFAULT_MAX_ENTRIES: usize = 32;
/// The stamp file of a complete entry, written last.
pub const STAMP: &str = ".nsa-unpacked";
/// First line of a stamp: the layout version of an entry.
const STAMP_VERSION: &str = "nsa-fmu-cache 1";
/// Attempts to lock an entry whose lock file is replaced concurrently (by an eviction).
const LOCK_ATTEMPTS: usize = 8;

/// Where [`super::Fmu::open_with`] unpacks an FMU.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum CacheSetting {
    /// [`ENV_FMU_CACHE`], else the default directory (see the module documentation).
    #[default]
    FromEnv,
    /// No cache: a temporary directory per opened FMU, removed with it.
    Off,
    /// The cache in this directory.
    Dir(PathBuf),
}

impl CacheSetting {
    /// The cache directory, or `None` for temporary unpacks. `explicit` is true when the user
    /// named the directory (an unusable one is then an error, not a fallback).
    pub fn resolve(&self) -> Option<(PathBuf, bool)> {
        match self {
            Self::Off => None,
            Self::Dir(d) => Some((d.clone(), true)),
            Self::FromEnv => match std::env::var_os(ENV_FMU_CACHE) {
                Some(v) if v.is_empty() || v == "off" || v == "0" => None,
                Some(v) => Some((PathBuf::from(v), true)),
                None => default_dir().map(|d| (d, false)),
            },
        }
    }
}

/// `$XDG_CACHE_HOME/nsa-cosim/fmu`, else `$HOME/.cache/nsa-cosim/fmu` (absolute paths only).
pub fn default_dir() -> Option<PathBuf> {
    let abs = |v: std::ffi::OsString| Some(PathBuf::from(v)).filter(|p| p.is_absolute());
    std::env::var_os("XDG_CACHE_HOME")
        .and_then(abs)
        .or_else(|| {
            std::env::var_os("HOME")
                .and_then(abs)
                .map(|h| h.join(".cache"))
        })
        .map(|c| c.join("nsa-cosim").join("fmu"))
}

/// Whether the default cache directory exists or can be created (a read-only or missing
/// home falls back to temporary unpacks).
pub fn default_dir_usable(dir: &Path) -> bool {
    create_private_dir(dir).is_ok()
}

/// A cache entry in use: its directory and the shared lock that keeps it from eviction.
#[derive(Debug)]
pub struct CachedDir {
    dir: PathBuf,
    _lock: File,
}

impl CachedDir {
    /// The unpacked FMU (`binaries/`, `resources/`).
    pub fn path(&self) -> &Path {
        &self.dir
    }
}

/// The SHA-256 of what `r` reads to its end, as 64 lowercase hex digits.
pub fn sha256_hex(r: &mut dyn Read) -> std::io::Result<String> {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = r.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

fn is_key(name: &str) -> bool {
    name.len() == 64 && name.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
}

/// The stamp's text for the files under `dir` (relative paths with sizes, sorted).
fn stamp_text(dir: &Path, platform: &str) -> std::io::Result<String> {
    let mut files = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        for e in std::fs::read_dir(dir.join(&rel))? {
            let e = e?;
            let r = rel.join(e.file_name());
            let ty = e.file_type()?;
            if ty.is_dir() {
                stack.push(r);
            } else if ty.is_file() && r != Path::new(STAMP) {
                files.push((r.to_string_lossy().into_owned(), e.metadata()?.len()));
            }
        }
    }
    files.sort();
    let mut s = format!("{STAMP_VERSION}\nplatform {platform}\n");
    for (name, size) in files {
        // Names with a newline cannot be listed faithfully: such an entry is never reused.
        if name.contains('\n') {
            return Err(std::io::Error::other("a file name contains a newline"));
        }
        s.push_str(&format!("{size} {name}\n"));
    }
    Ok(s)
}

/// Whether `entry` is complete: a stamp of this version and platform whose every listed file
/// exists with its listed size.
fn entry_is_complete(entry: &Path, platform: &str) -> bool {
    let Ok(text) = std::fs::read_to_string(entry.join(STAMP)) else {
        return false;
    };
    let mut lines = text.lines();
    if lines.next() != Some(STAMP_VERSION) || lines.next() != Some(&format!("platform {platform}"))
    {
        return false;
    }
    lines.all(|l| {
        let Some((size, name)) = l.split_once(' ') else {
            return false;
        };
        let Ok(size) = size.parse::<u64>() else {
            return false;
        };
        let rel = Path::new(name);
        // Only plain relative names inside the entry.
        if rel.is_absolute()
            || rel
                .components()
                .any(|c| !matches!(c, std::path::Component::Normal(_)))
        {
            return false;
        }
        std::fs::symlink_metadata(entry.join(rel)).is_ok_and(|m| m.is_file() && m.len() == size)
    })
}

/// Opens and locks `<cache>/<key>.lock` (exclusively, or shared), retrying when the file was
/// replaced while waiting (an eviction unlinks the lock file of the entry it removes).
fn lock_entry(cache: &Path, key: &str, exclusive: bool) -> std::io::Result<File> {
    use std::os::unix::fs::MetadataExt;
    let path = cache.join(format!("{key}.lock"));
    for _ in 0..LOCK_ATTEMPTS {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)?;
        if exclusive {
            f.lock()?;
        } else {
            f.lock_shared()?;
        }
        let (held, now) = (f.metadata()?, std::fs::metadata(&path));
        if now.is_ok_and(|n| n.dev() == held.dev() && n.ino() == held.ino()) {
            return Ok(f);
        }
    }
    Err(std::io::Error::other(format!(
        "{}: replaced {LOCK_ATTEMPTS} times while waiting for it",
        path.display()
    )))
}

/// Removes the directory `dir` by renaming it aside first (so no one sees it half removed).
fn remove_aside(cache: &Path, dir: &Path, key: &str) -> std::io::Result<()> {
    let trash = tempfile::Builder::new()
        .prefix(&format!(".trash-{key}-"))
        .tempdir_in(cache)?;
    let target = trash.path().join("entry");
    match std::fs::rename(dir, &target) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e),
    }
    // `trash` removes itself and what was moved into it.
    Ok(())
}

/// Removes what interrupted runs left for `key` (`.tmp-<key>-*`, `.trash-<key>-*`); only
/// called under the exclusive lock of `key`, so none of it belongs to a live unpack.
fn remove_leftovers(cache: &Path, key: &str) {
    let Ok(rd) = std::fs::read_dir(cache) else {
        return;
    };
    let (tmp, trash) = (format!(".tmp-{key}-"), format!(".trash-{key}-"));
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with(&tmp) || name.starts_with(&trash) {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// The FMU at `fmu` (open as `archive`, whose file has the SHA-256 `key`) unpacked in the
/// cache `cache` (created if needed), unpacking it first unless a complete entry of the same
/// content is there. `wanted` selects the entries to unpack (the binary folder of this
/// platform and `resources/`), within `limits`.
pub fn unpack_cached(
    fmu: &Path,
    archive: &mut zip::ZipArchive<File>,
    key: &str,
    cache: &Path,
    platform: &str,
    wanted: &dyn Fn(&str) -> bool,
    limits: &Limits,
) -> Result<CachedDir, ImportError> {
    let err = |what: &str, e: &dyn std::fmt::Display| ImportError::Unpack {
        path: fmu.to_path_buf(),
        reason: format!("FMU cache {}: {what}: {e}", cache.display()),
    };
    create_private_dir(cache).map_err(|e| err("cannot create it", &e))?;
    check_private(cache).map_err(|e| err("refused", &e))?;
    let entry = cache.join(key);
    // Bounded: another run's eviction may remove the entry between the two locks below.
    for _ in 0..LOCK_ATTEMPTS {
        if let Some(dir) = unpack_locked(fmu, archive, cache, key, platform, wanted, limits)? {
            return Ok(dir);
        }
    }
    Err(err(
        "the entry was removed each time it was being opened",
        &entry.display(),
    ))
}

/// One attempt of [`unpack_cached`]; `None` when the entry vanished before it was locked
/// shared (then the caller tries again).
fn unpack_locked(
    fmu: &Path,
    archive: &mut zip::ZipArchive<File>,
    cache: &Path,
    key: &str,
    platform: &str,
    wanted: &dyn Fn(&str) -> bool,
    limits: &Limits,
) -> Result<Option<CachedDir>, ImportError> {
    let err = |what: &str, e: &dyn std::fmt::Display| ImportError::Unpack {
        path: fmu.to_path_buf(),
        reason: format!("FMU cache {}: {what}: {e}", cache.display()),
    };
    let key = key.to_string();
    let entry = cache.join(&key);
    // Reuse of a complete entry needs only the shared lock that keeps it from eviction. It
    // must not wait for the exclusive one: every loaded FMU holds a shared lock on its entry,
    // and flock locks of two open files conflict even inside one process, so an exclusive
    // request would wait until every other loader of the same FMU (the other threads of a
    // campaign, the other shards on the machine) has unloaded it.
    let shared = lock_entry(cache, &key, false).map_err(|e| err("cannot lock the entry", &e))?;
    if entry_is_complete(&entry, platform) {
        touch_stamp(&entry);
        return Ok(Some(CachedDir {
            dir: entry,
            _lock: shared,
        }));
    }
    drop(shared);
    let lock = lock_entry(cache, &key, true).map_err(|e| err("cannot lock the entry", &e))?;
    let fresh = if entry_is_complete(&entry, platform) {
        false
    } else {
        remove_leftovers(cache, &key);
        if entry.exists() {
            remove_aside(cache, &entry, &key)
                .map_err(|e| err("cannot remove an incomplete entry", &e))?;
        }
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".tmp-{key}-"))
            .tempdir_in(cache)
            .map_err(|e| err("cannot create a temporary directory", &e))?;
        unzip::extract(
            archive,
            tmp.path(),
            wanted,
            limits.unpacked_bytes,
            limits.unpacked_bytes,
        )
        .map_err(|cause| match cause {
            cause @ unzip::UnzipError::TooLarge { .. } => ImportError::TooLarge {
                path: fmu.to_path_buf(),
                cause,
                variable: ENV_MAX_UNPACKED_BYTES,
            },
            cause => ImportError::Unpack {
                path: fmu.to_path_buf(),
                reason: cause.to_string(),
            },
        })?;
        let stamp = stamp_text(tmp.path(), platform).map_err(|e| err("cannot list", &e))?;
        write_synced(&tmp.path().join(STAMP), stamp.as_bytes())
            .map_err(|e| err("cannot write the stamp", &e))?;
        // The stamp is on disk before the entry gets its name: a crash leaves either no entry
        // or a complete one.
        std::fs::rename(tmp.path(), &entry).map_err(|e| err("cannot rename the entry", &e))?;
        // Renamed away: nothing left for the TempDir to remove.
        let _ = tmp.keep();
        true
    };
    if !fresh {
        touch_stamp(&entry);
    }
    // Keep the entry from eviction while it is loaded: shared from now on. Converting an
    // flock is not atomic, so the entry is checked again under the shared lock.
    drop(lock);
    let shared = lock_entry(cache, &key, false).map_err(|e| err("cannot lock the entry", &e))?;
    if !entry_is_complete(&entry, platform) {
        return Ok(None);
    }
    if fresh {
        evict(cache, &key, max_entries());
    }
    Ok(Some(CachedDir {
        dir: entry,
        _lock: shared,
    }))
}

/// Marks a reused entry as used now: eviction removes the least recently used first, by the
/// stamp's modification time.
fn touch_stamp(entry: &Path) {
    if let Ok(f) = File::options().write(true).open(entry.join(STAMP)) {
        let _ = f.set_modified(std::time::SystemTime::now());
    }
}

fn max_entries() -> usize {
    std::env::var(ENV_FMU_CACHE_ENTRIES)
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .map_or(DEFAULT_MAX_ENTRIES, |n| n.max(1))
}

/// Removes the least recently used entries past `max` (never `keep`, never one in use).
pub fn evict(cache: &Path, keep: &str, max: usize) {
    let Ok(rd) = std::fs::read_dir(cache) else {
        return;
    };
    let mut entries: Vec<(std::time::SystemTime, String)> = rd
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            if !is_key(&name) || name == keep {
                return None;
            }
            let used = std::fs::metadata(e.path().join(STAMP))
                .and_then(|m| m.modified())
                .unwrap_or(std::time::UNIX_EPOCH);
            Some((used, name))
        })
        .collect();
    remove_orphan_locks(cache);
    // `keep` counts as one.
    let mut excess = (entries.len() + 1).saturating_sub(max);
    entries.sort();
    for (_, key) in entries {
        if excess == 0 {
            break;
        }
        let path = cache.join(format!("{key}.lock"));
        let Ok(f) = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
        else {
            continue;
        };
        // In use (shared lock held) or being unpacked: skip it.
        if f.try_lock().is_err() {
            continue;
        }
        if remove_aside(cache, &cache.join(&key), &key).is_ok() {
            // Still holding the lock: waiters see the file replaced and lock again.
            let _ = std::fs::remove_file(&path);
            excess -= 1;
        }
    }
}

/// A cache directory must belong to this process's user and be writable by no one else:
/// whoever can write into it decides which binary a later run loads.
fn check_private(dir: &Path) -> std::io::Result<()> {
    use std::os::unix::fs::MetadataExt;
    let meta = std::fs::metadata(dir)?;
    let me = std::fs::metadata("/proc/self")?.uid();
    if meta.uid() != me {
        return Err(std::io::Error::other(format!(
            "owned by user {}, not by this process's user {me}",
            meta.uid()
        )));
    }
    if meta.mode() & 0o022 != 0 {
        return Err(std::io::Error::other(format!(
            "writable by others (mode {:o}); make it private with chmod 700",
            meta.mode() & 0o7777
        )));
    }
    Ok(())
}

/// Removes the lock files of entries that no longer exist (removed by hand), unless locked.
fn remove_orphan_locks(cache: &Path) {
    let Ok(rd) = std::fs::read_dir(cache) else {
        return;
    };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(key) = name.strip_suffix(".lock").filter(|k| is_key(k)) else {
            continue;
        };
        if cache.join(key).exists() {
            continue;
        }
        let Ok(f) = File::options().write(true).open(e.path()) else {
            continue;
        };
        if f.try_lock().is_ok() && !cache.join(key).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Creates `dir` and its parents, the last one readable by its owner only.
fn create_private_dir(dir: &Path) -> std::io::Result<()> {
    use std::os::unix::fs::DirBuilderExt;
    if dir.is_dir() {
        return Ok(());
    }
    if let Some(parent) = dir.parent() {
        std::fs::create_dir_all(parent)?;
    }
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && dir.is_dir() => Ok(()),
        Err(e) => Err(e),
    }
}

fn write_synced(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let mut f = File::create(path)?;
    f.write_all(bytes)?;
    f.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_64_lowercase_hex_digits() {
        assert!(is_key(&"a".repeat(64)));
        assert!(!is_key(&"A".repeat(64)));
        assert!(!is_key(&"a".repeat(63)));
        assert!(!is_key(".tmp-x"));
    }

    #[test]
    fn a_stamp_lists_sizes_and_rejects_a_changed_file() {
        let d = tempfile::tempdir().expect("tempdir");
        std::fs::create_dir_all(d.path().join("binaries/linux64")).expect("mkdir");
        std::fs::write(d.path().join("binaries/linux64/m.so"), b"12345").expect("write");
        let text = stamp_text(d.path(), "linux64").expect("stamp");
        assert_eq!(
            text,
            "nsa-fmu-cache 1\nplatform linux64\n5 binaries/linux64/m.so\n"
        );
        assert!(!entry_is_complete(d.path(), "linux64"), "no stamp yet");
        std::fs::write(d.path().join(STAMP), &text).expect("stamp");
        assert!(entry_is_complete(d.path(), "linux64"));
        assert!(!entry_is_complete(d.path(), "darwin64"), "other platform");
        std::fs::write(d.path().join("binaries/linux64/m.so"), b"1234").expect("truncate");
        assert!(!entry_is_complete(d.path(), "linux64"), "resized file");
        std::fs::write(
            d.path().join(STAMP),
            "nsa-fmu-cache 1\nplatform linux64\n4 ../x\n",
        )
        .expect("stamp");
        assert!(!entry_is_complete(d.path(), "linux64"), "a name outside");
    }

    #[test]
    fn the_setting_off_and_a_named_dir_come_from_the_option_first() {
        assert_eq!(CacheSetting::Off.resolve(), None);
        assert_eq!(
            CacheSetting::Dir("/x".into()).resolve(),
            Some((PathBuf::from("/x"), true))
        );
    }
}
