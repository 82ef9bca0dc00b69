//! The loaded shared library of an FMU and its table of FMI 2.0 or FMI 3.0 functions, resolved
//! all at once at load time (a missing symbol is an [`ImportError::MissingSymbol`], never a later panic).
//!
//! [`RawLibrary`] is the bare layer: any FMI 2.0 binary loaded from a path, with its
//! [`Functions`] table. The safe importer ([`Library`], under [`super::Fmu`]) wraps one; tests
//! that call the C functions directly (to check misuse handling) load one themselves.

#![allow(non_snake_case)]

use super::ImportError;
use crate::types::*;
use crate::types3::*;
use std::os::raw::c_void;
use std::path::{Path, PathBuf};

/// A table of C functions resolved from a binary by name, all at load time.
pub trait FunctionTable: Copy + Sized {
    /// The standard the table belongs to, for error messages ("FMI 2.0", "FMI 3.0").
    const STANDARD: &'static str;

    /// # Safety
    /// `lib` must be a binary whose symbols have the standard's signatures.
    unsafe fn resolve(
        lib: &libloading::Library,
        fmu: &Path,
        binary: &str,
    ) -> Result<Self, ImportError>;
}

macro_rules! function_table {
    ($(#[$doc:meta])* $name:ident, $standard:literal; $($field:ident : $ty:ident),* $(,)?) => {
        $(#[$doc])*
        #[derive(Clone, Copy)]
        pub struct $name {
            $(pub $field: $ty,)*
        }

        impl FunctionTable for $name {
            const STANDARD: &'static str = $standard;

            unsafe fn resolve(
                lib: &libloading::Library,
                fmu: &Path,
                binary: &str,
            ) -> Result<Self, ImportError> {
                Ok(Self {
                    $($field: {
                        let ptr = symbol_address(lib, fmu, binary, stringify!($field))?;
                        // SAFETY: `ptr` is the non-null address of the symbol of this name;
                        // the caller vouches that it has the standard's signature `$ty`
                        // (the `...TYPE` typedefs of the standard's function-types header); a
                        // function pointer and a data pointer have the same size on the
                        // supported platforms.
                        unsafe { std::mem::transmute::<*mut c_void, $ty>(ptr) }
                    },)*
                })
            }
        }

        impl $name {
            /// The names in the order of the table.
            pub const NAMES: &'static [&'static str] = &[$(stringify!($field)),*];
        }
    };
}

function_table! {
    /// Every FMI 2.0 co-simulation function of one FMU binary.
    Functions, "FMI 2.0";
    fmi2GetTypesPlatform: fmi2GetTypesPlatformTYPE,
    fmi2GetVersion: fmi2GetVersionTYPE,
    fmi2SetDebugLogging: fmi2SetDebugLoggingTYPE,
    fmi2Instantiate: fmi2InstantiateTYPE,
    fmi2FreeInstance: fmi2FreeInstanceTYPE,
    fmi2SetupExperiment: fmi2SetupExperimentTYPE,
    fmi2EnterInitializationMode: fmi2EnterInitializationModeTYPE,
    fmi2ExitInitializationMode: fmi2ExitInitializationModeTYPE,
    fmi2Terminate: fmi2TerminateTYPE,
    fmi2Reset: fmi2ResetTYPE,
    fmi2GetReal: fmi2GetRealTYPE,
    fmi2GetInteger: fmi2GetIntegerTYPE,
    fmi2GetBoolean: fmi2GetBooleanTYPE,
    fmi2GetString: fmi2GetStringTYPE,
    fmi2SetReal: fmi2SetRealTYPE,
    fmi2SetInteger: fmi2SetIntegerTYPE,
    fmi2SetBoolean: fmi2SetBooleanTYPE,
    fmi2SetString: fmi2SetStringTYPE,
    fmi2GetFMUstate: fmi2GetFMUstateTYPE,
    fmi2SetFMUstate: fmi2SetFMUstateTYPE,
    fmi2FreeFMUstate: fmi2FreeFMUstateTYPE,
    fmi2SerializedFMUstateSize: fmi2SerializedFMUstateSizeTYPE,
    fmi2SerializeFMUstate: fmi2SerializeFMUstateTYPE,
    fmi2DeSerializeFMUstate: fmi2DeSerializeFMUstateTYPE,
    fmi2GetDirectionalDerivative: fmi2GetDirectionalDerivativeTYPE,
    fmi2SetRealInputDerivatives: fmi2SetRealInputDerivativesTYPE,
    fmi2GetRealOutputDerivatives: fmi2GetRealOutputDerivativesTYPE,
    fmi2DoStep: fmi2DoStepTYPE,
    fmi2CancelStep: fmi2CancelStepTYPE,
    fmi2GetStatus: fmi2GetStatusTYPE,
    fmi2GetRealStatus: fmi2GetRealStatusTYPE,
    fmi2GetIntegerStatus: fmi2GetIntegerStatusTYPE,
    fmi2GetBooleanStatus: fmi2GetBooleanStatusTYPE,
    fmi2GetStringStatus: fmi2GetStringStatusTYPE,
}

function_table! {
    /// The FMI 3.0 co-simulation functions the importer calls (scalar access to every type but
    /// Clock, FMU state, one step): what an FMI 3.0 binary must export to be imported (the
    /// standard requires every one of them; an FMU without a type returns an error there).
    Functions3, "FMI 3.0";
    fmi3GetVersion: fmi3GetVersionTYPE,
    fmi3SetDebugLogging: fmi3SetDebugLoggingTYPE,
    fmi3InstantiateCoSimulation: fmi3InstantiateCoSimulationTYPE,
    fmi3FreeInstance: fmi3FreeInstanceTYPE,
    fmi3EnterInitializationMode: fmi3EnterInitializationModeTYPE,
    fmi3ExitInitializationMode: fmi3ExitInitializationModeTYPE,
    fmi3Terminate: fmi3TerminateTYPE,
    fmi3Reset: fmi3ResetTYPE,
    fmi3GetFloat64: fmi3GetFloat64TYPE,
    fmi3GetInt32: fmi3GetInt32TYPE,
    fmi3GetBoolean: fmi3GetBooleanTYPE,
    fmi3SetFloat64: fmi3SetFloat64TYPE,
    fmi3SetInt32: fmi3SetInt32TYPE,
    fmi3SetBoolean: fmi3SetBooleanTYPE,
    fmi3GetFloat32: fmi3GetFloat32TYPE,
    fmi3SetFloat32: fmi3SetFloat32TYPE,
    fmi3GetInt8: fmi3GetInt8TYPE,
    fmi3SetInt8: fmi3SetInt8TYPE,
    fmi3GetUInt8: fmi3GetUInt8TYPE,
    fmi3SetUInt8: fmi3SetUInt8TYPE,
    fmi3GetInt16: fmi3GetInt16TYPE,
    fmi3SetInt16: fmi3SetInt16TYPE,
    fmi3GetUInt16: fmi3GetUInt16TYPE,
    fmi3SetUInt16: fmi3SetUInt16TYPE,
    fmi3GetUInt32: fmi3GetUInt32TYPE,
    fmi3SetUInt32: fmi3SetUInt32TYPE,
    fmi3GetInt64: fmi3GetInt64TYPE,
    fmi3SetInt64: fmi3SetInt64TYPE,
    fmi3GetUInt64: fmi3GetUInt64TYPE,
    fmi3SetUInt64: fmi3SetUInt64TYPE,
    fmi3GetString: fmi3GetStringTYPE,
    fmi3SetString: fmi3SetStringTYPE,
    fmi3GetBinary: fmi3GetBinaryTYPE,
    fmi3SetBinary: fmi3SetBinaryTYPE,
    fmi3GetFMUState: fmi3GetFMUStateTYPE,
    fmi3SetFMUState: fmi3SetFMUStateTYPE,
    fmi3FreeFMUState: fmi3FreeFMUStateTYPE,
    fmi3SerializedFMUStateSize: fmi3SerializedFMUStateSizeTYPE,
    fmi3SerializeFMUState: fmi3SerializeFMUStateTYPE,
    fmi3DeserializeFMUState: fmi3DeserializeFMUStateTYPE,
    fmi3DoStep: fmi3DoStepTYPE,
}

/// The non-null address of the symbol `name` of `lib`, or [`ImportError::MissingSymbol`].
fn symbol_address(
    lib: &libloading::Library,
    path: &Path,
    binary: &str,
    name: &str,
) -> Result<*mut c_void, ImportError> {
    let missing = || ImportError::MissingSymbol {
        path: path.to_path_buf(),
        binary: binary.to_string(),
        symbol: name.to_string(),
    };
    // SAFETY: reading a symbol's address as a data pointer; nothing is called or dereferenced.
    let sym: libloading::Symbol<'_, *mut c_void> =
        unsafe { lib.get(name.as_bytes()) }.map_err(|_| missing())?;
    let ptr: *mut c_void = *sym;
    if ptr.is_null() {
        return Err(missing());
    }
    Ok(ptr)
}

/// A shared library loaded from a path with every FMI 2.0 co-simulation function resolved
/// ([`Functions`]): the raw C interface, without instance bookkeeping, status checks or
/// logging. The function pointers stay valid as long as this value lives.
///
/// It dereferences to its function table, so `(raw.fmi2DoStep)(c, t, h, FMI2_TRUE)` calls the
/// binary directly (every call is `unsafe`: the caller keeps the FMI 2.0 calling rules).
pub struct RawLibraryOf<F> {
    fns: F,
    lib: libloading::Library,
    /// The FMU (or the binary itself) that errors name.
    origin: PathBuf,
    /// How errors name the binary (`binaries/linux64/x.so` inside an FMU, or the file name).
    binary: String,
}

/// An FMI 2.0 binary ([`RawLibraryOf`] with the [`Functions`] table).
pub type RawLibrary = RawLibraryOf<Functions>;
/// An FMI 3.0 binary ([`RawLibraryOf`] with the [`Functions3`] table).
pub type RawLibrary3 = RawLibraryOf<Functions3>;

impl<F: FunctionTable> RawLibraryOf<F> {
    /// Loads the binary at `path` and resolves every function of the table `F`
    /// ([`crate::types::CS_FUNCTION_NAMES`] for [`Functions`]).
    pub fn load(path: &Path) -> Result<Self, ImportError> {
        let binary = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        Self::load_as(path, path, binary)
    }

    /// Loads `binary_path`; errors name `origin` (the FMU) and `binary` (its name there).
    fn load_as(binary_path: &Path, origin: &Path, binary: String) -> Result<Self, ImportError> {
        // SAFETY: loading an FMU binary runs its initialisers; that is what importing an FMU
        // means. RTLD_LOCAL (libloading's default) keeps its symbols out of the global scope so
        // that two FMUs exporting the same fmi2* names cannot clash.
        let lib = unsafe { libloading::Library::new(binary_path) }.map_err(|e| {
            ImportError::LoadLibrary {
                path: origin.to_path_buf(),
                binary: binary.clone(),
                reason: with_hint(error_chain(&e)),
            }
        })?;
        // SAFETY: the symbols are those of the standard of `F`, with its signatures.
        let fns = unsafe { F::resolve(&lib, origin, &binary)? };
        Ok(Self {
            fns,
            lib,
            origin: origin.to_path_buf(),
            binary,
        })
    }

    /// The function table.
    pub fn functions(&self) -> &F {
        &self.fns
    }

    /// Another symbol of the binary (beyond the FMI 2.0 functions), as a value of type `T`,
    /// or [`ImportError::MissingSymbol`] if it is absent or NULL.
    ///
    /// # Safety
    /// `T` must be a pointer-sized type matching the symbol (e.g. its `extern "C" fn` type),
    /// and the value must not be used after this library is dropped.
    pub unsafe fn symbol<T: Copy>(&self, name: &str) -> Result<T, ImportError> {
        const {
            assert!(std::mem::size_of::<T>() == std::mem::size_of::<*mut c_void>());
        }
        let ptr = symbol_address(&self.lib, &self.origin, &self.binary, name)?;
        // SAFETY: same size (checked above); the caller vouches for the type.
        Ok(unsafe { std::mem::transmute_copy::<*mut c_void, T>(&ptr) })
    }
}

impl<F> std::ops::Deref for RawLibraryOf<F> {
    type Target = F;

    fn deref(&self) -> &F {
        &self.fns
    }
}

// SAFETY: `Functions` holds plain C function pointers; the FMI 2.0 standard lets different
// instances of an FMU be used from different threads (one thread per instance at a time),
// which `Instance` enforces by being `Send` but not `Sync`. Callers of the raw table keep the
// same rule.
unsafe impl<F: Send> Send for RawLibraryOf<F> {}
// SAFETY: shared references only read the function table and the library handle (both
// immutable after load); calling a function through them is `unsafe` and keeps the rule above.
unsafe impl<F: Sync> Sync for RawLibraryOf<F> {}

/// Where an FMU was unpacked: a temporary directory of its own (removed with it) or an entry
/// of the unpack cache (kept, and locked against eviction while loaded).
#[derive(Debug)]
pub enum Unpacked {
    Temp(tempfile::TempDir),
    Cached(super::cache::CachedDir),
}

impl Unpacked {
    /// The unpacked FMU directory.
    pub fn path(&self) -> &Path {
        match self {
            Self::Temp(t) => t.path(),
            Self::Cached(c) => c.path(),
        }
    }
}

/// The binary of a loaded FMU, by the FMI version it implements.
pub enum Api {
    /// An FMI 2.0 binary (`binaries/linux64/`).
    Fmi2(RawLibrary),
    /// An FMI 3.0 binary (`binaries/<arch>-linux/`).
    Fmi3(RawLibrary3),
}

/// A loaded FMU binary with its function table and the unpacked FMU directory.
///
/// Field order matters: the library is unloaded before the unpacked directory is removed
/// (or, for a cache entry, before its lock is released).
pub struct Library {
    pub(crate) api: Api,
    pub(crate) unpacked: Unpacked,
    pub(crate) binary_path: PathBuf,
}

impl Library {
    /// Loads `binaries/<platform>/<model_identifier>.so` from the unpacked directory, with the
    /// FMI 2.0 table (`fmi3` false, platform `linux64`) or the FMI 3.0 one (`fmi3` true,
    /// platform [`crate::types3::platform_tuple`]).
    pub(crate) fn load(
        fmu: &Path,
        unpacked: Unpacked,
        model_identifier: &str,
        fmi3: bool,
    ) -> Result<Self, ImportError> {
        let platform = if fmi3 {
            platform_tuple()
        } else {
            platform_dir().to_string()
        };
        let rel = format!("binaries/{platform}/{model_identifier}.so");
        let binary_path = unpacked.path().join(&rel);
        if !binary_path.is_file() {
            return Err(ImportError::MissingBinary {
                path: fmu.to_path_buf(),
                binary: rel,
            });
        }
        let api = if fmi3 {
            Api::Fmi3(RawLibrary3::load_as(&binary_path, fmu, rel)?)
        } else {
            Api::Fmi2(RawLibrary::load_as(&binary_path, fmu, rel)?)
        };
        Ok(Self {
            api,
            unpacked,
            binary_path,
        })
    }

    /// The binary and its function table, by FMI version.
    pub fn api(&self) -> &Api {
        &self.api
    }

    /// The FMI 2.0 function table (`None` for an FMI 3.0 binary).
    pub fn functions(&self) -> Option<&Functions> {
        match &self.api {
            Api::Fmi2(raw) => Some(raw.functions()),
            Api::Fmi3(_) => None,
        }
    }

    /// Where the binary was loaded from (inside the unpack directory).
    pub fn binary_path(&self) -> &Path {
        &self.binary_path
    }

    /// The directory the FMU was unpacked into: a temporary one (removed when the last user
    /// drops) or an entry of the unpack cache ([`super::cache`]).
    pub fn unpacked_dir(&self) -> &Path {
        self.unpacked.path()
    }

    /// Whether the FMU was unpacked into the cache (not a temporary directory).
    pub fn is_cached(&self) -> bool {
        matches!(self.unpacked, Unpacked::Cached(_))
    }
}

/// An error and its sources on one line (libloading puts dlerror() text in the source).
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cur = c.source();
    }
    s
}

/// The FMI 2.0 platform folder of this build.
pub fn platform_dir() -> &'static str {
    if cfg!(all(target_os = "linux", target_pointer_width = "64")) {
        "linux64"
    } else if cfg!(all(target_os = "linux", target_pointer_width = "32")) {
        "linux32"
    } else if cfg!(all(target_os = "macos", target_pointer_width = "64")) {
        "darwin64"
    } else if cfg!(all(windows, target_pointer_width = "64")) {
        "win64"
    } else {
        "unknown"
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn table_matches_the_standard_list() {
        assert_eq!(
            super::Functions::NAMES,
            &crate::types::CS_FUNCTION_NAMES[..]
        );
    }
}

/// A load error with what to do about the common case: a binary that expects its host to
/// provide symbols (pythonfmu's FMUs need libpython's, e.g. `_Py_NoneStruct`).
fn with_hint(reason: String) -> String {
    if let Some(i) = reason.find("undefined symbol: ") {
        let sym = reason[i + "undefined symbol: ".len()..]
            .split(|c: char| c.is_whitespace() || c == ',' || c == ')')
            .next()
            .unwrap_or("");
        let lib = if sym.starts_with("Py") || sym.starts_with("_Py") {
            "libpython3.x.so (pythonfmu FMUs expect their host to be Python)"
        } else {
            "the shared library that defines it"
        };
        format!(
            "{reason}; the binary expects its host process to provide `{sym}`: load {lib} first \
             with `--preload LIB.so` (or NSA_FMI2_PRELOAD, or OpenOptions::preload)"
        )
    } else {
        reason
    }
}

#[cfg(test)]
mod hint_tests {
    use super::with_hint;

    #[test]
    fn an_undefined_python_symbol_points_at_preload() {
        let r = with_hint("/tmp/x/PyPlant.so: undefined symbol: _Py_NoneStruct".into());
        assert!(
            r.contains("`_Py_NoneStruct`") && r.contains("--preload") && r.contains("libpython"),
            "{r}"
        );
        let other = with_hint("/tmp/x/a.so: undefined symbol: foo_bar".into());
        assert!(
            other.contains("`foo_bar`") && other.contains("--preload"),
            "{other}"
        );
        assert_eq!(with_hint("no such file".into()), "no such file");
    }
}
