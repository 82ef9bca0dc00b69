//! The FMI 3.0 C types and the function signatures of the co-simulation interface, written
//! from the FMI 3.0.2 standard (`fmi3PlatformTypes.h`, `fmi3FunctionTypes.h`).
//!
//! As in [`crate::types`], every type is a C scalar alias or `#[repr(transparent)]`, so that a
//! value the other side wrote is never undefined behaviour in Rust: `fmi3Boolean` (C `bool`) is
//! carried as a `u8` and checked (0 or 1) where it is read, and `fmi3Status` is the same
//! transparent `int` as [`fmi2Status`] (FMI 3.0 keeps the values 0 to 4 and drops `fmi2Pending`).

#![allow(non_camel_case_types, non_snake_case)]

use std::os::raw::{c_char, c_int, c_void};

pub use crate::types::fmi2Status as fmi3Status;
use crate::types::fmi2Status;

/// `fmi3Instance`: an opaque pointer to one model instance.
pub type fmi3Instance = *mut c_void;
/// `fmi3InstanceEnvironment`: the importer's opaque pointer, passed back to its callbacks.
pub type fmi3InstanceEnvironment = *mut c_void;
/// `fmi3FMUState`: an opaque pointer to a saved FMU state.
pub type fmi3FMUState = *mut c_void;
/// `fmi3ValueReference` (`uint32_t`).
pub type fmi3ValueReference = u32;
/// `fmi3Float32` (`float`).
pub type fmi3Float32 = f32;
/// `fmi3Float64` (`double`).
pub type fmi3Float64 = f64;
/// `fmi3Int8`.
pub type fmi3Int8 = i8;
/// `fmi3UInt8`.
pub type fmi3UInt8 = u8;
/// `fmi3Int16`.
pub type fmi3Int16 = i16;
/// `fmi3UInt16`.
pub type fmi3UInt16 = u16;
/// `fmi3Int32`.
pub type fmi3Int32 = i32;
/// `fmi3UInt32`.
pub type fmi3UInt32 = u32;
/// `fmi3Int64`.
pub type fmi3Int64 = i64;
/// `fmi3UInt64`.
pub type fmi3UInt64 = u64;
/// `fmi3Boolean` (C `bool`, one byte): read as a byte and checked, never as a Rust `bool`.
pub type fmi3Boolean = u8;
/// `fmi3Char`.
pub type fmi3Char = c_char;
/// `fmi3String` (`const fmi3Char*`).
pub type fmi3String = *const fmi3Char;
/// `fmi3Byte` (`uint8_t`).
pub type fmi3Byte = u8;
/// `fmi3Binary` (`const fmi3Byte*`).
pub type fmi3Binary = *const fmi3Byte;
/// `fmi3Clock` (C `bool`, one byte).
pub type fmi3Clock = u8;
/// `fmi3DependencyKind` (a C enum).
pub type fmi3DependencyKind = c_int;
/// `fmi3IntervalQualifier` (a C enum).
pub type fmi3IntervalQualifier = c_int;

/// `fmi3True`.
pub const FMI3_TRUE: fmi3Boolean = 1;
/// `fmi3False`.
pub const FMI3_FALSE: fmi3Boolean = 0;

/// What `fmi3GetVersion` returns (`fmi3Version`).
pub const FMI3_VERSION: &str = "3.0";

/// The platform tuple of `binaries/<tuple>/` (FMI 3.0 §2.5.1.1) for this machine's architecture.
pub fn platform_tuple() -> String {
    format!("{}-linux", std::env::consts::ARCH)
}

/// `fmi3LogMessageCallback`: `void (*)(env, status, category, message)`; not variadic, unlike
/// FMI 2.0's logger.
pub type fmi3LogMessageCallback =
    Option<unsafe extern "C" fn(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String)>;
/// `fmi3ClockUpdateCallback`.
pub type fmi3ClockUpdateCallback = Option<unsafe extern "C" fn(fmi3InstanceEnvironment)>;
/// `fmi3IntermediateUpdateCallback`.
pub type fmi3IntermediateUpdateCallback = Option<
    unsafe extern "C" fn(
        fmi3InstanceEnvironment,
        fmi3Float64,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Float64,
    ),
>;
/// `fmi3LockPreemptionCallback` / `fmi3UnlockPreemptionCallback`.
pub type fmi3PreemptionCallback = Option<unsafe extern "C" fn()>;

macro_rules! fn_types {
    ($($name:ident = fn($($arg:ty),*) $(-> $ret:ty)?;)*) => {
        $(
            #[doc = concat!("`", stringify!($name), "`")]
            pub type $name = unsafe extern "C" fn($($arg),*) $(-> $ret)?;
        )*
    };
}

type VR = *const fmi3ValueReference;

fn_types! {
    fmi3GetVersionTYPE = fn() -> *const c_char;
    fmi3SetDebugLoggingTYPE = fn(fmi3Instance, fmi3Boolean, usize, *const fmi3String) -> fmi2Status;
    fmi3InstantiateModelExchangeTYPE = fn(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
        fmi3InstanceEnvironment, fmi3LogMessageCallback) -> fmi3Instance;
    fmi3InstantiateCoSimulationTYPE = fn(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
        fmi3Boolean, fmi3Boolean, VR, usize, fmi3InstanceEnvironment, fmi3LogMessageCallback,
        fmi3IntermediateUpdateCallback) -> fmi3Instance;
    fmi3InstantiateScheduledExecutionTYPE = fn(fmi3String, fmi3String, fmi3String, fmi3Boolean,
        fmi3Boolean, fmi3InstanceEnvironment, fmi3LogMessageCallback, fmi3ClockUpdateCallback,
        fmi3PreemptionCallback, fmi3PreemptionCallback) -> fmi3Instance;
    fmi3FreeInstanceTYPE = fn(fmi3Instance);
    fmi3EnterInitializationModeTYPE = fn(fmi3Instance, fmi3Boolean, fmi3Float64, fmi3Float64,
        fmi3Boolean, fmi3Float64) -> fmi2Status;
    fmi3ExitInitializationModeTYPE = fn(fmi3Instance) -> fmi2Status;
    fmi3EnterEventModeTYPE = fn(fmi3Instance) -> fmi2Status;
    fmi3TerminateTYPE = fn(fmi3Instance) -> fmi2Status;
    fmi3ResetTYPE = fn(fmi3Instance) -> fmi2Status;
    fmi3GetFloat64TYPE = fn(fmi3Instance, VR, usize, *mut fmi3Float64, usize) -> fmi2Status;
    fmi3GetInt32TYPE = fn(fmi3Instance, VR, usize, *mut fmi3Int32, usize) -> fmi2Status;
    fmi3GetBooleanTYPE = fn(fmi3Instance, VR, usize, *mut fmi3Boolean, usize) -> fmi2Status;
    fmi3SetFloat64TYPE = fn(fmi3Instance, VR, usize, *const fmi3Float64, usize) -> fmi2Status;
    fmi3SetInt32TYPE = fn(fmi3Instance, VR, usize, *const fmi3Int32, usize) -> fmi2Status;
    fmi3SetBooleanTYPE = fn(fmi3Instance, VR, usize, *const fmi3Boolean, usize) -> fmi2Status;
    fmi3GetFloat32TYPE = fn(fmi3Instance, VR, usize, *mut fmi3Float32, usize) -> fmi2Status;
    fmi3SetFloat32TYPE = fn(fmi3Instance, VR, usize, *const fmi3Float32, usize) -> fmi2Status;
    fmi3GetInt8TYPE = fn(fmi3Instance, VR, usize, *mut fmi3Int8, usize) -> fmi2Status;
    fmi3SetInt8TYPE = fn(fmi3Instance, VR, usize, *const fmi3Int8, usize) -> fmi2Status;
    fmi3GetUInt8TYPE = fn(fmi3Instance, VR, usize, *mut fmi3UInt8, usize) -> fmi2Status;
    fmi3SetUInt8TYPE = fn(fmi3Instance, VR, usize, *const fmi3UInt8, usize) -> fmi2Status;
    fmi3GetInt16TYPE = fn(fmi3Instance, VR, usize, *mut fmi3Int16, usize) -> fmi2Status;
    fmi3SetInt16TYPE = fn(fmi3Instance, VR, usize, *const fmi3Int16, usize) -> fmi2Status;
    fmi3GetUInt16TYPE = fn(fmi3Instance, VR, usize, *mut fmi3UInt16, usize) -> fmi2Status;
    fmi3SetUInt16TYPE = fn(fmi3Instance, VR, usize, *const fmi3UInt16, usize) -> fmi2Status;
    fmi3GetUInt32TYPE = fn(fmi3Instance, VR, usize, *mut fmi3UInt32, usize) -> fmi2Status;
    fmi3SetUInt32TYPE = fn(fmi3Instance, VR, usize, *const fmi3UInt32, usize) -> fmi2Status;
    fmi3GetInt64TYPE = fn(fmi3Instance, VR, usize, *mut fmi3Int64, usize) -> fmi2Status;
    fmi3SetInt64TYPE = fn(fmi3Instance, VR, usize, *const fmi3Int64, usize) -> fmi2Status;
    fmi3GetUInt64TYPE = fn(fmi3Instance, VR, usize, *mut fmi3UInt64, usize) -> fmi2Status;
    fmi3SetUInt64TYPE = fn(fmi3Instance, VR, usize, *const fmi3UInt64, usize) -> fmi2Status;
    fmi3GetStringTYPE = fn(fmi3Instance, VR, usize, *mut fmi3String, usize) -> fmi2Status;
    fmi3SetStringTYPE = fn(fmi3Instance, VR, usize, *const fmi3String, usize) -> fmi2Status;
    fmi3GetBinaryTYPE = fn(fmi3Instance, VR, usize, *mut usize, *mut fmi3Binary, usize) -> fmi2Status;
    fmi3SetBinaryTYPE = fn(fmi3Instance, VR, usize, *const usize, *const fmi3Binary, usize) -> fmi2Status;
    fmi3GetFMUStateTYPE = fn(fmi3Instance, *mut fmi3FMUState) -> fmi2Status;
    fmi3SetFMUStateTYPE = fn(fmi3Instance, fmi3FMUState) -> fmi2Status;
    fmi3FreeFMUStateTYPE = fn(fmi3Instance, *mut fmi3FMUState) -> fmi2Status;
    fmi3SerializedFMUStateSizeTYPE = fn(fmi3Instance, fmi3FMUState, *mut usize) -> fmi2Status;
    fmi3SerializeFMUStateTYPE = fn(fmi3Instance, fmi3FMUState, *mut fmi3Byte, usize) -> fmi2Status;
    fmi3DeserializeFMUStateTYPE = fn(fmi3Instance, *const fmi3Byte, usize, *mut fmi3FMUState) -> fmi2Status;
    fmi3EnterStepModeTYPE = fn(fmi3Instance) -> fmi2Status;
    fmi3DoStepTYPE = fn(fmi3Instance, fmi3Float64, fmi3Float64, fmi3Boolean, *mut fmi3Boolean,
        *mut fmi3Boolean, *mut fmi3Boolean, *mut fmi3Float64) -> fmi2Status;
}

/// The functions an FMI 3.0 FMU of this workspace exports: every function of
/// `fmi3Functions.h`, in its order. The FMUs implement the co-simulation interface type only;
/// the Model Exchange and Scheduled Execution functions are exported all the same (FMPy, for
/// one, resolves every symbol when it loads a binary) and refuse with a logged reason.
pub const FUNCTION_NAMES3: &[&str] = &[
    "fmi3GetVersion",
    "fmi3SetDebugLogging",
    "fmi3InstantiateModelExchange",
    "fmi3InstantiateCoSimulation",
    "fmi3InstantiateScheduledExecution",
    "fmi3FreeInstance",
    "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode",
    "fmi3EnterEventMode",
    "fmi3Terminate",
    "fmi3Reset",
    "fmi3GetFloat32",
    "fmi3GetFloat64",
    "fmi3GetInt8",
    "fmi3GetUInt8",
    "fmi3GetInt16",
    "fmi3GetUInt16",
    "fmi3GetInt32",
    "fmi3GetUInt32",
    "fmi3GetInt64",
    "fmi3GetUInt64",
    "fmi3GetBoolean",
    "fmi3GetString",
    "fmi3GetBinary",
    "fmi3GetClock",
    "fmi3SetFloat32",
    "fmi3SetFloat64",
    "fmi3SetInt8",
    "fmi3SetUInt8",
    "fmi3SetInt16",
    "fmi3SetUInt16",
    "fmi3SetInt32",
    "fmi3SetUInt32",
    "fmi3SetInt64",
    "fmi3SetUInt64",
    "fmi3SetBoolean",
    "fmi3SetString",
    "fmi3SetBinary",
    "fmi3SetClock",
    "fmi3GetNumberOfVariableDependencies",
    "fmi3GetVariableDependencies",
    "fmi3GetFMUState",
    "fmi3SetFMUState",
    "fmi3FreeFMUState",
    "fmi3SerializedFMUStateSize",
    "fmi3SerializeFMUState",
    "fmi3DeserializeFMUState",
    "fmi3GetDirectionalDerivative",
    "fmi3GetAdjointDerivative",
    "fmi3EnterConfigurationMode",
    "fmi3ExitConfigurationMode",
    "fmi3GetIntervalDecimal",
    "fmi3GetIntervalFraction",
    "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction",
    "fmi3SetIntervalDecimal",
    "fmi3SetIntervalFraction",
    "fmi3SetShiftDecimal",
    "fmi3SetShiftFraction",
    "fmi3EvaluateDiscreteStates",
    "fmi3UpdateDiscreteStates",
    "fmi3EnterContinuousTimeMode",
    "fmi3CompletedIntegratorStep",
    "fmi3SetTime",
    "fmi3SetContinuousStates",
    "fmi3GetContinuousStateDerivatives",
    "fmi3GetEventIndicators",
    "fmi3GetContinuousStates",
    "fmi3GetNominalsOfContinuousStates",
    "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfContinuousStates",
    "fmi3EnterStepMode",
    "fmi3GetOutputDerivatives",
    "fmi3DoStep",
    "fmi3ActivateModelPartition",
];

/// The `fmi3Status` values by their FMI 3.0 names (`use nsa_fmi2::types3::status3::*`).
#[allow(non_upper_case_globals)]
pub mod status3 {
    use super::fmi3Status;
    pub const fmi3OK: fmi3Status = fmi3Status::fmi2OK;
    pub const fmi3Warning: fmi3Status = fmi3Status::fmi2Warning;
    pub const fmi3Discard: fmi3Status = fmi3Status::fmi2Discard;
    pub const fmi3Error: fmi3Status = fmi3Status::fmi2Error;
    pub const fmi3Fatal: fmi3Status = fmi3Status::fmi2Fatal;
}
