//! The FMI 2.0 co-simulation importer: open any `.fmu`, load its binary, run instances.
//!
//! [`Fmu::open`] unzips the archive into a temporary directory (removed when the FMU and all
//! its instances are gone, and on every error path, since it is a `tempfile::TempDir` from the
//! first moment), parses `modelDescription.xml` with [`crate::xml_read`], loads
//! `binaries/linux64/<modelIdentifier>.so` and resolves every function of
//! [`crate::types::CS_FUNCTION_NAMES`] up front. [`Fmu::instantiate`] returns an [`Instance`],
//! a safe wrapper whose calls return typed results and whose messages go to its own
//! [`LogSink`]. [`RawLibrary`] is the layer underneath: one binary loaded from a path with its
//! resolved [`Functions`] table, for callers (the misuse tests) that call the C functions
//! directly.

mod fixture_impl;
mod instance;
mod library;
mod logger;

pub use instance::{FmuState, Instance, InstanceOptions, StepStatus};
pub use library::{platform_dir, Functions, Library, RawLibrary};
pub use logger::{LogRecord, LogSink};

/// Builders of small C FMUs for tests and benchmarks (needs `cc` on `PATH`).
pub mod fixture {
    pub use super::fixture_impl::*;
}

use crate::description::ModelDescription;
use crate::types::fmi2Status;
use crate::xml_read::XmlError;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Everything that can go wrong while importing or running an FMU.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error("{path}: cannot read the FMU: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{path}: not a zip archive (an FMU is one): {reason}")]
    NotZip { path: PathBuf, reason: String },
    #[error("{path}: the archive has no modelDescription.xml at its root")]
    MissingModelDescription { path: PathBuf },
    #[error("{path}: {cause}")]
    Xml { path: PathBuf, cause: Box<XmlError> },
    #[error("{path}: modelDescription.xml changed after it was read (the archive was rewritten while in use)")]
    Changed { path: PathBuf },
    #[error("{path}: the FMU does not implement FMI 2.0 co-simulation (no <CoSimulation>)")]
    NotCoSimulation { path: PathBuf },
    #[error("{path}: cannot unpack: {reason}")]
    Unpack { path: PathBuf, reason: String },
    #[error("{path}: the FMU has no binary {binary} for this platform")]
    MissingBinary { path: PathBuf, binary: String },
    #[error("{path}: cannot load {binary}: {reason}")]
    LoadLibrary {
        path: PathBuf,
        binary: String,
        reason: String,
    },
    #[error("{path}: {binary} does not export the FMI 2.0 function {symbol}")]
    MissingSymbol {
        path: PathBuf,
        binary: String,
        symbol: String,
    },
    #[error("{path}: fmi2GetVersion returned '{found}', expected 2.0")]
    WrongVersion { path: PathBuf, found: String },
    #[error("{path}: the FMU may be instantiated only once per process (canBeInstantiatedOnlyOncePerProcess) and already is")]
    OnlyOncePerProcess { path: PathBuf },
    #[error("instance '{instance}' of {path}: fmi2Instantiate failed (returned NULL){}", fmt_log(.log))]
    Instantiate {
        instance: String,
        path: PathBuf,
        log: Vec<LogRecord>,
    },
    #[error("instance '{instance}': {function} returned {}{}", .status.name(), fmt_log(.log))]
    Call {
        instance: String,
        function: &'static str,
        status: fmi2Status,
        log: Vec<LogRecord>,
    },
    #[error("instance '{instance}': {function} returned the invalid status value {value}")]
    InvalidStatus {
        instance: String,
        function: &'static str,
        value: i32,
    },
    #[error("instance '{instance}': {message}")]
    Usage { instance: String, message: String },
}

fn fmt_log(log: &[LogRecord]) -> String {
    if log.is_empty() {
        String::new()
    } else {
        let lines: Vec<String> = log.iter().map(|r| format!("\n  {r}")).collect();
        format!("; FMU log:{}", lines.concat())
    }
}

/// Where and how an FMU is unpacked.
#[derive(Debug, Clone, Default)]
pub struct OpenOptions {
    /// Parent directory of the temporary unpack directory (default: the system temp dir).
    /// Tests inject their own to check that nothing is left behind.
    pub unpack_in: Option<PathBuf>,
    /// Shared libraries to load with `RTLD_GLOBAL` before the FMU binary, for FMUs that expect
    /// their host process to provide symbols (pythonfmu's binaries expect `libpython3.x.so`).
    /// Also read from the environment variable `NSA_FMI2_PRELOAD` (paths separated by `:`).
    /// Preloaded libraries stay loaded for the life of the process.
    pub preload: Vec<PathBuf>,
}

/// Loads the libraries of [`OpenOptions::preload`] and `NSA_FMI2_PRELOAD` globally, once each.
fn preload(fmu: &Path, libs: &[PathBuf]) -> Result<(), ImportError> {
    use std::sync::Mutex;
    static LOADED: Mutex<Vec<(PathBuf, libloading::os::unix::Library)>> = Mutex::new(Vec::new());
    let mut all: Vec<PathBuf> = libs.to_vec();
    if let Some(env) = std::env::var_os("NSA_FMI2_PRELOAD") {
        all.extend(std::env::split_paths(&env).filter(|p| !p.as_os_str().is_empty()));
    }
    if all.is_empty() {
        return Ok(());
    }
    let mut loaded = LOADED.lock().unwrap_or_else(|p| p.into_inner());
    for lib in all {
        if loaded.iter().any(|(p, _)| *p == lib) {
            continue;
        }
        // SAFETY: loading a library the user named explicitly for this purpose.
        let handle = unsafe {
            libloading::os::unix::Library::open(
                Some(&lib),
                libloading::os::unix::RTLD_NOW | libloading::os::unix::RTLD_GLOBAL,
            )
        }
        .map_err(|e| ImportError::LoadLibrary {
            path: fmu.to_path_buf(),
            binary: format!("preload {}", lib.display()),
            reason: e.to_string(),
        })?;
        loaded.push((lib, handle));
    }
    Ok(())
}

/// An opened FMU: its model description and its loaded binary.
pub struct Fmu {
    path: PathBuf,
    description: Arc<ModelDescription>,
    library: Arc<Library>,
    instantiated: Arc<std::sync::atomic::AtomicBool>,
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("path", &self.path)
            .field("model", &self.description.model_name)
            .finish()
    }
}

/// A model description read from an FMU's archive, with the CRC-32 that the archive declares
/// for its `modelDescription.xml`: [`Fmu::open_described`] loads the FMU from it without
/// parsing the description again, and refuses an archive whose entry changed since.
#[derive(Debug, Clone)]
pub struct DescribedFmu {
    pub path: PathBuf,
    pub description: Arc<ModelDescription>,
    pub crc32: u32,
}

fn open_archive(path: &Path) -> Result<zip::ZipArchive<std::fs::File>, ImportError> {
    let file = std::fs::File::open(path).map_err(|cause| ImportError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    zip::ZipArchive::new(file).map_err(|e| ImportError::NotZip {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// Reads only `modelDescription.xml` of an FMU, without unpacking or loading anything.
pub fn read_model_description(path: &Path) -> Result<ModelDescription, ImportError> {
    let d = read_described(path)?;
    Ok(Arc::try_unwrap(d.description).unwrap_or_else(|a| (*a).clone()))
}

/// Reads and parses `modelDescription.xml` of an FMU once, for checks and for
/// [`Fmu::open_described`].
pub fn read_described(path: &Path) -> Result<DescribedFmu, ImportError> {
    let mut archive = open_archive(path)?;
    let mut xml = Vec::new();
    let crc32;
    {
        let mut entry = archive.by_name("modelDescription.xml").map_err(|_| {
            ImportError::MissingModelDescription {
                path: path.to_path_buf(),
            }
        })?;
        crc32 = entry.crc32();
        entry
            .read_to_end(&mut xml)
            .map_err(|e| ImportError::Unpack {
                path: path.to_path_buf(),
                reason: format!("modelDescription.xml: {e}"),
            })?;
    }
    let description = crate::xml_read::parse_model_description_bytes(&xml).map_err(|source| {
        ImportError::Xml {
            path: path.to_path_buf(),
            cause: Box::new(source),
        }
    })?;
    Ok(DescribedFmu {
        path: path.to_path_buf(),
        description: Arc::new(description),
        crc32,
    })
}

impl Fmu {
    /// Opens an FMU with default options.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, ImportError> {
        Self::open_with(path, &OpenOptions::default())
    }

    /// Opens an FMU: unpack, parse, load, resolve every function.
    pub fn open_with(path: impl AsRef<Path>, opts: &OpenOptions) -> Result<Self, ImportError> {
        let described = read_described(path.as_ref())?;
        Self::open_described(&described, opts)
    }

    /// Opens an FMU whose description was already read ([`read_described`]): unpack, load,
    /// resolve every function, without parsing `modelDescription.xml` again. The archive's
    /// entry must still have the CRC-32 it had when it was read.
    pub fn open_described(
        described: &DescribedFmu,
        opts: &OpenOptions,
    ) -> Result<Self, ImportError> {
        let path = described.path.clone();
        let description = described.description.clone();
        let cs = description
            .co_simulation
            .as_ref()
            .ok_or_else(|| ImportError::NotCoSimulation { path: path.clone() })?;
        let mut builder = tempfile::Builder::new();
        builder.prefix("nsa-fmu-");
        let dir = match &opts.unpack_in {
            Some(parent) => builder.tempdir_in(parent),
            None => builder.tempdir(),
        }
        .map_err(|e| ImportError::Unpack {
            path: path.clone(),
            reason: format!("cannot create a temporary directory: {e}"),
        })?;
        // From here on `dir` is removed by its Drop on every return path.
        let mut archive = open_archive(&path)?;
        let crc_now = archive
            .by_name("modelDescription.xml")
            .map(|e| e.crc32())
            .map_err(|_| ImportError::MissingModelDescription { path: path.clone() })?;
        if crc_now != described.crc32 {
            return Err(ImportError::Changed { path });
        }
        archive
            .extract(dir.path())
            .map_err(|e| ImportError::Unpack {
                path: path.clone(),
                reason: e.to_string(),
            })?;
        preload(&path, &opts.preload)?;
        let library = Library::load(&path, dir, &cs.model_identifier)?;
        // SAFETY: a resolved FMI 2.0 function without arguments returning a static string.
        let version = unsafe { (library.functions().fmi2GetVersion)() };
        let version = if version.is_null() {
            String::new()
        } else {
            unsafe { std::ffi::CStr::from_ptr(version) }
                .to_string_lossy()
                .into_owned()
        };
        if !version.starts_with("2.") {
            return Err(ImportError::WrongVersion {
                path,
                found: version,
            });
        }
        Ok(Self {
            path,
            description,
            library: Arc::new(library),
            instantiated: Arc::new(std::sync::atomic::AtomicBool::new(false)),
        })
    }

    /// The parsed model description.
    pub fn description(&self) -> &ModelDescription {
        &self.description
    }

    /// The shared description (cheap to clone).
    pub fn description_arc(&self) -> Arc<ModelDescription> {
        self.description.clone()
    }

    /// The path the FMU was opened from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The loaded library (function table, unpack directory).
    pub fn library(&self) -> &Arc<Library> {
        &self.library
    }

    /// `file://` URI of the unpacked `resources/` directory (FMI 2.0 §2.1.7).
    pub fn resource_uri(&self) -> String {
        file_uri(&self.library.unpacked_dir().join("resources"))
    }

    /// Creates a co-simulation instance named `name`.
    pub fn instantiate(&self, name: &str, opts: &InstanceOptions) -> Result<Instance, ImportError> {
        let once = self
            .description
            .co_simulation
            .as_ref()
            .is_some_and(|c| c.can_be_instantiated_only_once_per_process);
        if once
            && self
                .instantiated
                .swap(true, std::sync::atomic::Ordering::SeqCst)
        {
            return Err(ImportError::OnlyOncePerProcess {
                path: self.path.clone(),
            });
        }
        let r = Instance::new(self, name, opts);
        if r.is_err() && once {
            self.instantiated
                .store(false, std::sync::atomic::Ordering::SeqCst);
        }
        r
    }
}

/// A percent-encoded `file://` URI of an absolute path.
pub fn file_uri(path: &Path) -> String {
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut out = String::from("file://");
    for b in abs.to_string_lossy().bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'/' | b'-' | b'_' | b'.' | b'~' => {
                out.push(b as char)
            }
            _ => out.push_str(&format!("%{b:02X}")),
        }
    }
    out
}
