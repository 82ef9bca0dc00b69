//! The FMU unpack cache (`nsa_fmi2::import::cache`) with the C fixture FMU: one entry per
//! content hash, shared by concurrent loaders, never used when incomplete or corrupt, and
//! bounded by eviction that skips entries in use.

use nsa_fmi2::import::cache::{self, CacheSetting, STAMP};
use nsa_fmi2::import::{Fmu, InstanceOptions, Limits, OpenOptions, StepStatus};
use nsa_fmi2_testing::fixture::LinearFmu;
use std::path::{Path, PathBuf};

struct Env {
    work: tempfile::TempDir,
    cache: tempfile::TempDir,
}

impl Env {
    fn new() -> Self {
        Self {
            work: tempfile::tempdir().expect("tempdir"),
            cache: tempfile::tempdir().expect("tempdir"),
        }
    }
    fn build(&self, spec: &LinearFmu) -> PathBuf {
        spec.build_in(self.work.path())
    }
    fn opts(&self) -> OpenOptions {
        OpenOptions {
            cache: CacheSetting::Dir(self.cache.path().to_path_buf()),
            ..Default::default()
        }
    }
    fn open(&self, p: &Path) -> Fmu {
        Fmu::open_with(p, &self.opts()).unwrap_or_else(|e| panic!("{e}"))
    }
    /// Names in the cache directory, sorted.
    fn names(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(self.cache.path())
            .expect("read cache dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
    /// The entry directories (64 hex digits).
    fn entries(&self) -> Vec<String> {
        self.names()
            .into_iter()
            .filter(|n| n.len() == 64 && !n.contains('.'))
            .collect()
    }
}

fn sha256_of(path: &Path) -> String {
    cache::sha256_hex(&mut std::fs::File::open(path).expect("open")).expect("hash")
}

/// `y` of the integrator `dx/dt = u` after `n` steps of `h` with `u = 1`.
fn integrate(fmu: &Fmu, name: &str, n: usize) -> f64 {
    let inst = fmu
        .instantiate(name, &InstanceOptions::default())
        .expect("instantiate");
    inst.setup_experiment(None, 0.0, None).expect("setup");
    inst.enter_initialization_mode().expect("enter");
    inst.set_real(&[0], &[1.0]).expect("set u");
    inst.exit_initialization_mode().expect("exit");
    for k in 0..n {
        let st = inst.do_step(k as f64 * 0.5, 0.5, true).expect("step");
        assert_eq!(st, StepStatus::Ok);
    }
    let mut y = [0.0];
    inst.get_real(&[1], &mut y).expect("get y");
    y[0]
}

fn so_of(entry: &Path, id: &str) -> PathBuf {
    entry.join(format!(
        "binaries/{}/{id}.so",
        nsa_fmi2::import::platform_dir()
    ))
}

#[test]
fn concurrent_loaders_share_one_complete_entry_named_by_the_content_hash() {
    let env = Env::new();
    let fmu = env.build(&LinearFmu::integrator("CacheA"));
    let n = 4;
    let barrier = std::sync::Barrier::new(n);
    let dirs: Vec<(PathBuf, f64)> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..n)
            .map(|i| {
                let (env, fmu, barrier) = (&env, &fmu, &barrier);
                s.spawn(move || {
                    barrier.wait();
                    let f = env.open(fmu);
                    assert!(f.library().is_cached());
                    let y = integrate(&f, &format!("i{i}"), 4);
                    (f.library().unpacked_dir().to_path_buf(), y)
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().expect("thread")).collect()
    });
    let key = sha256_of(&fmu);
    for (dir, y) in &dirs {
        assert_eq!(*dir, env.cache.path().join(&key), "same entry for all");
        assert_eq!(*y, 2.0);
    }
    assert_eq!(env.entries(), vec![key.clone()]);
    // Nothing half-made is left: the entry, its lock file, no .tmp- or .trash- directory.
    assert_eq!(env.names(), vec![key.clone(), format!("{key}.lock")]);
    let entry = env.cache.path().join(&key);
    assert!(entry.join(STAMP).is_file());
    assert!(so_of(&entry, "CacheA").is_file());
    // A later open reuses it: the same files, untouched (a marker survives).
    std::fs::write(entry.join("resources-marker"), b"x").expect("marker");
    let stamp = std::fs::read_to_string(entry.join(STAMP)).expect("stamp");
    let f = env.open(&fmu);
    assert_eq!(f.library().unpacked_dir(), entry);
    assert!(
        entry.join("resources-marker").exists(),
        "the entry was reused"
    );
    assert_eq!(
        std::fs::read_to_string(entry.join(STAMP)).expect("stamp"),
        stamp
    );
    // Dropping the FMU keeps the entry (that is the point of a cache).
    drop(f);
    assert!(entry.join(STAMP).is_file());
}

#[test]
fn an_entry_without_its_stamp_is_unpacked_again() {
    let env = Env::new();
    let fmu = env.build(&LinearFmu::integrator("CacheB"));
    drop(env.open(&fmu));
    let entry = env.cache.path().join(sha256_of(&fmu));
    std::fs::remove_file(entry.join(STAMP)).expect("remove stamp");
    // What an interrupted unpack could leave: a binary that is not one.
    std::fs::write(so_of(&entry, "CacheB"), b"not an ELF").expect("corrupt");
    std::fs::write(entry.join("marker"), b"x").expect("marker");
    let f = env.open(&fmu);
    assert_eq!(integrate(&f, "b", 2), 1.0);
    assert!(entry.join(STAMP).is_file(), "stamp written again");
    assert!(!entry.join("marker").exists(), "the entry was redone");
    assert_eq!(env.entries().len(), 1);
}

#[test]
fn a_corrupt_entry_or_a_partial_unpack_is_never_used() {
    let env = Env::new();
    let fmu = env.build(&LinearFmu::integrator("CacheC"));
    drop(env.open(&fmu));
    let key = sha256_of(&fmu);
    let entry = env.cache.path().join(&key);
    let so = so_of(&entry, "CacheC");
    let size = std::fs::metadata(&so).expect("so").len();
    // The stamp is there but the binary was cut short (a full disk, a crash, a hand edit).
    std::fs::write(&so, b"\x7fELF").expect("truncate");
    // And a temporary unpack of an interrupted run of the same FMU.
    let partial = env.cache.path().join(format!(".tmp-{key}-interrupted"));
    std::fs::create_dir_all(partial.join("binaries")).expect("partial");
    let f = env.open(&fmu);
    assert_eq!(integrate(&f, "c", 2), 1.0, "loads the re-unpacked binary");
    assert_eq!(std::fs::metadata(&so).expect("so").len(), size);
    assert!(
        !partial.exists(),
        "the leftover of the interrupted unpack is removed"
    );
    assert_eq!(env.names(), vec![key.clone(), format!("{key}.lock")]);
}

#[test]
fn different_contents_get_different_entries() {
    let env = Env::new();
    let a = env.build(&LinearFmu::integrator("CacheD"));
    let mut other = LinearFmu::integrator("CacheD");
    other.guid = "{CacheD-0002}".into();
    let work2 = tempfile::tempdir().expect("tempdir");
    let b = work2.path().join("CacheD.fmu");
    other.build(work2.path(), &b).expect("build");
    assert_ne!(sha256_of(&a), sha256_of(&b));
    let (fa, fb) = (env.open(&a), env.open(&b));
    assert_ne!(fa.library().unpacked_dir(), fb.library().unpacked_dir());
    assert_eq!(env.entries().len(), 2);
    assert_eq!(fa.description().guid, "{CacheD-0001}");
    assert_eq!(fb.description().guid, "{CacheD-0002}");
}

#[test]
fn the_size_limit_holds_for_cached_unpacks_and_leaves_no_entry() {
    let env = Env::new();
    let fmu = env.build(&LinearFmu::integrator("CacheE"));
    let opts = OpenOptions {
        limits: Some(Limits {
            description_bytes: 1 << 20,
            unpacked_bytes: 100,
        }),
        ..env.opts()
    };
    let e = Fmu::open_with(&fmu, &opts).expect_err("over the limit");
    let msg = e.to_string();
    assert!(msg.contains("NSA_MAX_UNPACKED_BYTES"), "{msg}");
    assert!(env.entries().is_empty(), "{:?}", env.names());
    assert!(
        env.names().iter().all(|n| !n.starts_with(".tmp-")),
        "{:?}",
        env.names()
    );
}

#[test]
fn off_and_unpack_in_use_a_temporary_directory_that_is_removed() {
    let env = Env::new();
    let fmu = env.build(&LinearFmu::integrator("CacheF"));
    let parent = tempfile::tempdir().expect("tempdir");
    for opts in [
        OpenOptions {
            unpack_in: Some(parent.path().to_path_buf()),
            ..env.opts()
        },
        OpenOptions {
            cache: CacheSetting::Off,
            unpack_in: Some(parent.path().to_path_buf()),
            ..Default::default()
        },
    ] {
        let f = Fmu::open_with(&fmu, &opts).expect("open");
        assert!(!f.library().is_cached());
        assert!(f.library().unpacked_dir().starts_with(parent.path()));
        drop(f);
        assert_eq!(std::fs::read_dir(parent.path()).expect("ls").count(), 0);
    }
    assert!(env.names().is_empty(), "{:?}", env.names());
}

#[test]
fn an_unusable_named_cache_is_an_error_naming_it() {
    let env = Env::new();
    let fmu = env.build(&LinearFmu::integrator("CacheG"));
    let file = env.work.path().join("not-a-dir");
    std::fs::write(&file, b"x").expect("file");
    let opts = OpenOptions {
        cache: CacheSetting::Dir(file.join("cache")),
        ..Default::default()
    };
    let msg = Fmu::open_with(&fmu, &opts)
        .expect_err("a cache inside a file")
        .to_string();
    assert!(
        msg.contains("FMU cache") && msg.contains("not-a-dir"),
        "{msg}"
    );
}

/// A fake entry `key` last used at `age_s` seconds ago.
fn fake_entry(cache: &Path, key: &str, age_s: u64) {
    let d = cache.join(key);
    std::fs::create_dir_all(&d).expect("mkdir");
    let f = std::fs::File::create(d.join(STAMP)).expect("stamp");
    f.set_modified(std::time::SystemTime::now() - std::time::Duration::from_secs(age_s))
        .expect("mtime");
}

#[test]
fn eviction_removes_the_least_recently_used_entries_but_none_in_use() {
    let cache = tempfile::tempdir().expect("tempdir");
    let key = |c: char| c.to_string().repeat(64);
    for (c, age) in [('a', 400), ('b', 300), ('c', 200), ('d', 100), ('e', 0)] {
        fake_entry(cache.path(), &key(c), age);
    }
    // 'a' is the oldest but in use (a loaded FMU holds a shared lock on it).
    let in_use =
        std::fs::File::create(cache.path().join(format!("{}.lock", key('a')))).expect("lock file");
    in_use.lock_shared().expect("shared lock");
    cache::evict(cache.path(), &key('e'), 3);
    let left: Vec<bool> = ['a', 'b', 'c', 'd', 'e']
        .iter()
        .map(|&c| cache.path().join(key(c)).exists())
        .collect();
    // Two to remove: 'a' is skipped, so 'b' and 'c' go; 'd' and the kept 'e' stay.
    assert_eq!(left, vec![true, false, false, true, true]);
    drop(in_use);
    cache::evict(cache.path(), &key('e'), 2);
    assert!(!cache.path().join(key('a')).exists(), "evicted once free");
    // The lock files of evicted entries, and of one removed by hand, go too.
    std::fs::write(cache.path().join(format!("{}.lock", key('f'))), b"").expect("orphan");
    cache::evict(cache.path(), &key('e'), 2);
    let locks: Vec<String> = std::fs::read_dir(cache.path())
        .expect("ls")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".lock"))
        .collect();
    assert!(locks.is_empty(), "{locks:?}");
    assert!(cache.path().join(key('d')).exists() && cache.path().join(key('e')).exists());
    assert!(
        std::fs::read_dir(cache.path())
            .expect("ls")
            .flatten()
            .all(|e| !e.file_name().to_string_lossy().starts_with(".trash-")),
        "nothing left aside"
    );
}

#[test]
fn an_fmu_instantiable_once_per_process_gets_its_own_temporary_copy_per_open() {
    let env = Env::new();
    let spec = LinearFmu::integrator("CacheH");
    let so = env.work.path().join("CacheH.so");
    nsa_fmi2_testing::fixture::compile(env.work.path(), &spec.guid, false, &so).expect("cc");
    let xml = spec.model_description().replace(
        "canBeInstantiatedOnlyOncePerProcess=\"false\"",
        "canBeInstantiatedOnlyOncePerProcess=\"true\"",
    );
    assert!(xml.contains("OncePerProcess=\"true\""));
    let fmu = env.work.path().join("CacheH.fmu");
    nsa_fmi2_testing::fixture::write_fmu(
        &fmu,
        &[
            ("modelDescription.xml", xml.into_bytes()),
            (
                &format!("binaries/{}/CacheH.so", nsa_fmi2::import::platform_dir()),
                std::fs::read(&so).expect("so"),
            ),
        ],
    )
    .expect("zip");
    let (a, b) = (env.open(&fmu), env.open(&fmu));
    assert!(!a.library().is_cached() && !b.library().is_cached());
    assert_ne!(a.library().unpacked_dir(), b.library().unpacked_dir());
    assert!(env.names().is_empty(), "{:?}", env.names());
}

#[test]
fn a_cache_directory_writable_by_others_is_refused() {
    use std::os::unix::fs::PermissionsExt;
    let env = Env::new();
    let fmu = env.build(&LinearFmu::integrator("CacheI"));
    std::fs::set_permissions(env.cache.path(), std::fs::Permissions::from_mode(0o777))
        .expect("chmod");
    let msg = Fmu::open_with(&fmu, &env.opts())
        .expect_err("a world-writable cache")
        .to_string();
    assert!(
        msg.contains("writable by others") && msg.contains(&env.cache.path().display().to_string()),
        "{msg}"
    );
    assert!(env.names().is_empty(), "{:?}", env.names());
    std::fs::set_permissions(env.cache.path(), std::fs::Permissions::from_mode(0o700))
        .expect("chmod");
    assert!(env.open(&fmu).library().is_cached());
}

/// A loaded FMU holds a shared lock on its entry; a second open of the same FMU while the
/// first is loaded must reuse the entry under a shared lock too, not wait for an exclusive
/// one (which, flock locks of two open files conflicting even in one process, waited until
/// the first was unloaded: a campaign's worker threads ran one after the other). The second
/// open runs on another thread; the bound below only guards against that wait, which
/// otherwise lasts as long as the first FMU stays loaded (here: for ever).
#[test]
fn a_loaded_fmu_does_not_block_another_open_of_it() {
    let env = Env::new();
    let fmu = env.build(&LinearFmu::integrator("CacheShared"));
    let first = env.open(&fmu);
    assert_eq!(integrate(&first, "first", 4), 2.0);
    let (tx, rx) = std::sync::mpsc::channel();
    let (opts, path) = (env.opts(), fmu.clone());
    let worker = std::thread::spawn(move || {
        let second = Fmu::open_with(&path, &opts).map(|f| {
            let y = integrate(&f, "second", 4);
            (f.library().unpacked_dir().to_path_buf(), y)
        });
        let _ = tx.send(second.map_err(|e| e.to_string()));
    });
    let got = rx.recv_timeout(std::time::Duration::from_secs(120));
    // Unload the first before any assertion, so that a blocked second open ends too.
    let first_dir = first.library().unpacked_dir().to_path_buf();
    drop(first);
    let (dir, y) = got
        .expect("the second open waited while the first FMU was loaded")
        .unwrap_or_else(|e| panic!("{e}"));
    worker.join().expect("worker");
    assert_eq!(dir, first_dir, "the same entry");
    assert_eq!(y, 2.0);
}
