//! The FMI 3.0 co-simulation API over the same [`Instance`] as FMI 2.0: one generic function
//! per `fmi3*` function, wrapped by [`crate::export_fmu!`] in the `extern "C"` symbol of that
//! name. One FMU library exports both APIs (the standard prefixes every function with its
//! version, so the two sets coexist); an instance is created by one API and used through it.
//!
//! The state machine is FMI 2.0's with FMI 3.0's names (FMI 3.0 §4.2.5): `instantiated`,
//! `initializationMode`, `stepMode` (FMI 2.0's `stepComplete`), `stepDiscarded` (after
//! `fmi3Discard` or a requested termination), `terminated`, `error`, `fatal`. Event mode,
//! configuration mode, clocks, intermediate update and early return on request are not
//! provided (`hasEventMode="false"`, `providesIntermediateUpdate="false"`,
//! `mightReturnEarlyFromDoStep="false"`, no structural parameters, no clocks): their functions
//! return `fmi3Error` with the reason in the log and change nothing.
//!
//! Every variable is a scalar, so `nValues` of the typed get/set functions must equal
//! `nValueReferences`. FMI 3.0 requires one independent variable: `time` (Float64, value
//! reference [`VariableTable::fmi3_time_vr`], after the table's own), readable with
//! `fmi3GetFloat64`, never settable.

use std::ffi::{CStr, CString};
use std::panic::catch_unwind;

use super::*;
use crate::types3::*;

fn flag(b: fmi3Boolean) -> bool {
    b != FMI3_FALSE
}

/// The FMI 3.0 name of a base type (the variable element of `modelDescription.xml`).
fn type_name3(b: BaseType) -> &'static str {
    crate::xml_write::fmi3_type_name(b)
}

impl<M: Exported> Instance<M> {
    /// Checks that `vr` names a variable of FMI 3.0 type `want` (`time` is Float64).
    fn check3(&self, vr: fmi3ValueReference, want: &str) -> Result<(), Failure> {
        let time = self.table.fmi3_time_vr();
        let (have, name) = if vr == time {
            ("Float64", "time")
        } else {
            match self.table.by_vr(vr) {
                Some(v) => (type_name3(v.accessor.base_type()), v.name.as_str()),
                None => {
                    return Err(Failure::error(format!(
                        "unknown value reference {vr} (this FMU has the variables vr 0..{time}, {time} being time)"
                    )))
                }
            }
        };
        if have != want {
            return Err(Failure::error(format!(
                "value reference {vr} is the {have} variable '{name}', not a {want}"
            )));
        }
        Ok(())
    }
}

/// `nValues` must equal `nValueReferences`: every variable of these FMUs is a scalar.
fn scalar_count(nvr: usize, n_values: usize) -> Result<(), Failure> {
    if nvr != n_values {
        return Err(Failure::error(format!(
            "nValues = {n_values} but nValueReferences = {nvr} (every variable of this FMU is a scalar, so the two are equal)"
        )));
    }
    Ok(())
}

/// A refusal of a function this FMU does not provide, with the capability that says so.
fn unsupported(why: &str) -> Outcome {
    Err(Failure::error(format!("not supported by this FMU ({why})")))
}

pub fn get_version() -> *const std::os::raw::c_char {
    c"3.0".as_ptr()
}

/// # Safety
/// `categories` must be NULL or point to `n` C strings.
pub unsafe fn set_debug_logging<M: Exported>(
    c: fmi3Instance,
    logging_on: fmi3Boolean,
    n: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi3SetDebugLogging", MASK_SET_DEBUG_LOGGING, |inst| {
            inst.set_logging(flag(logging_on), n, categories)
        })
    }
}

/// Logs `msg` through `log` (if any) for an instantiation that failed, and returns NULL.
fn refuse(
    log: fmi3LogMessageCallback,
    env: fmi3InstanceEnvironment,
    name: &CString,
    fname: &str,
    msg: &str,
) -> fmi3Instance {
    emit(
        Logger::Fmi3(log),
        env,
        name,
        fmi2Status::fmi2Error,
        LogCategory::StatusError,
        &format!("{fname}: {msg}"),
    );
    std::ptr::null_mut()
}

/// The instance name, if it is a non-blank C string (FMI 3.0 §2.3.1: it identifies the instance
/// in every message), else the reason.
///
/// # Safety
/// `p` must be NULL or a C string.
unsafe fn instance_name(p: fmi3String) -> Result<CString, &'static str> {
    if p.is_null() {
        return Err("instanceName is NULL");
    }
    // SAFETY: non-NULL C string from the importer.
    let name = unsafe { CStr::from_ptr(p) }.to_owned();
    if name.to_string_lossy().trim().is_empty() {
        return Err("instanceName is empty or blank");
    }
    Ok(name)
}

/// # Safety
/// Pointers must be NULL or valid C strings; `required` NULL or valid for `n_required`.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_co_simulation<M: Exported>(
    instance_name_: fmi3String,
    token: fmi3String,
    _resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    early_return_allowed: fmi3Boolean,
    _required: *const fmi3ValueReference,
    n_required: usize,
    env: fmi3InstanceEnvironment,
    log: fmi3LogMessageCallback,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    const F: &str = "fmi3InstantiateCoSimulation";
    let r = catch_unwind(|| {
        let anon = CString::new("?").unwrap_or_default();
        // SAFETY: forwarded contract.
        let name = match unsafe { instance_name(instance_name_) } {
            Ok(n) => n,
            Err(why) => return refuse(log, env, &anon, F, why),
        };
        let fail = |msg: String| refuse(log, env, &name, F, &msg);
        let table = match table_or_reason::<M>() {
            Ok(t) => t,
            Err(e) => return fail(format!("the variable table is invalid: {e}")),
        };
        if token.is_null() {
            return fail("instantiationToken is NULL".into());
        }
        // SAFETY: non-NULL C string.
        let given = unsafe { CStr::from_ptr(token) }.to_string_lossy();
        if given != table.guid() {
            return fail(format!(
                "instantiationToken {given} does not match this FMU's {} (modelDescription.xml of another version?)",
                table.guid()
            ));
        }
        if flag(event_mode_used) {
            return fail(
                "eventModeUsed is true, but this FMU has no event mode (hasEventMode=\"false\")"
                    .into(),
            );
        }
        if n_required > 0 {
            return fail(format!(
                "{n_required} requiredIntermediateVariables, but this FMU provides no intermediate update (providesIntermediateUpdate=\"false\")"
            ));
        }
        let mut inst = Instance::<M>::boxed(
            name.clone(),
            Logger::Fmi3(log),
            env,
            flag(logging_on),
            table,
        );
        inst.early_return_allowed = flag(early_return_allowed);
        inst.fmi3 = true;
        inst.log(fmi2Status::fmi2OK, LogCategory::Calls, F);
        Box::into_raw(inst) as fmi3Instance
    });
    r.unwrap_or(std::ptr::null_mut())
}

/// `fmi3InstantiateModelExchange` / `fmi3InstantiateScheduledExecution`: refused (NULL), with
/// the reason logged through `log`.
///
/// # Safety
/// `name` must be NULL or a C string.
pub unsafe fn instantiate_other(
    fname: &str,
    name: fmi3String,
    env: fmi3InstanceEnvironment,
    log: fmi3LogMessageCallback,
) -> fmi3Instance {
    let r = catch_unwind(|| {
        // SAFETY: forwarded contract.
        let n = unsafe { instance_name(name) }.unwrap_or_else(|_| c"?".to_owned());
        refuse(
            log,
            env,
            &n,
            fname,
            "this FMU implements the Co-Simulation interface only (use fmi3InstantiateCoSimulation)",
        )
    });
    r.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// `c` must be NULL or a live instance of this model; it is invalid afterwards.
pub unsafe fn free_instance<M: Exported>(c: fmi3Instance) {
    // SAFETY: forwarded contract.
    unsafe { free_instance_as::<M>("fmi3FreeInstance", c) }
}

/// `fmi3EnterInitializationMode`: FMI 2.0's `fmi2SetupExperiment` and
/// `fmi2EnterInitializationMode` in one call.
///
/// # Safety
/// `c` must be NULL or a live instance of this model.
pub unsafe fn enter_initialization_mode<M: Exported>(
    c: fmi3Instance,
    _tolerance_defined: fmi3Boolean,
    _tolerance: fmi3Float64,
    start_time: fmi3Float64,
    stop_time_defined: fmi3Boolean,
    stop_time: fmi3Float64,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(
            c,
            "fmi3EnterInitializationMode",
            MASK_ENTER_INITIALIZATION_MODE,
            |inst| {
                inst.setup(start_time, flag(stop_time_defined).then_some(stop_time))?;
                inst.enter_initialization()
            },
        )
    }
}

/// # Safety
/// `c` must be NULL or a live instance of this model.
pub unsafe fn exit_initialization_mode<M: Exported>(c: fmi3Instance) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(
            c,
            "fmi3ExitInitializationMode",
            MASK_EXIT_INITIALIZATION_MODE,
            |inst| inst.exit_initialization(),
        )
    }
}

/// # Safety
/// `c` must be NULL or a live instance of this model.
pub unsafe fn terminate<M: Exported>(c: fmi3Instance) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi3Terminate", MASK_TERMINATE, |inst| {
            inst.state = FmiState::Terminated;
            OK
        })
    }
}

/// # Safety
/// `c` must be NULL or a live instance of this model.
pub unsafe fn reset<M: Exported>(c: fmi3Instance) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe { call::<M>(c, "fmi3Reset", MASK_RESET, |inst| inst.reset_all()) }
}

/// A function this FMU does not provide: `fmi3Error`, the reason in the log, nothing changed
/// (in any state but `fatal`, where every call but `fmi3FreeInstance` is refused).
///
/// # Safety
/// `c` must be NULL or a live instance of this model.
pub unsafe fn refused<M: Exported>(c: fmi3Instance, fname: &str, why: &str) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe { call::<M>(c, fname, MASK_SET_DEBUG_LOGGING, |_| unsupported(why)) }
}

/// # Safety
/// `vr` and `value` must be NULL or valid for `nvr` / `n_values` elements.
pub unsafe fn get_float64<M: Exported>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    value: *mut fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi3GetFloat64", MASK_GET, |inst| {
            scalar_count(nvr, n_values)?;
            let vrs = in_slice(vr, nvr, "valueReferences")?;
            let out = out_slice(value, nvr, "values")?;
            for &r in vrs {
                inst.check3(r, "Float64")?;
            }
            let time = inst.table.fmi3_time_vr();
            inst.get_values(vrs, out, BaseType::Real, Some(time), |v| match v {
                Val::R(x) => x,
                _ => f64::NAN,
            })
        })
    }
}

/// # Safety
/// `vr` and `value` must be NULL or valid for `nvr` / `n_values` elements.
pub unsafe fn get_int32<M: Exported>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    value: *mut fmi3Int32,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi3GetInt32", MASK_GET, |inst| {
            scalar_count(nvr, n_values)?;
            let vrs = in_slice(vr, nvr, "valueReferences")?;
            let out = out_slice(value, nvr, "values")?;
            for &r in vrs {
                inst.check3(r, "Int32")?;
            }
            inst.get_values(vrs, out, BaseType::Integer, None, |v| match v {
                Val::I(x) => x,
                _ => 0,
            })
        })
    }
}

/// # Safety
/// `vr` and `value` must be NULL or valid for `nvr` / `n_values` elements.
pub unsafe fn get_boolean<M: Exported>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    value: *mut fmi3Boolean,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi3GetBoolean", MASK_GET, |inst| {
            scalar_count(nvr, n_values)?;
            let vrs = in_slice(vr, nvr, "valueReferences")?;
            let out = out_slice(value, nvr, "values")?;
            for &r in vrs {
                inst.check3(r, "Boolean")?;
            }
            inst.get_values(vrs, out, BaseType::Boolean, None, |v| match v {
                Val::B(true) => FMI3_TRUE,
                _ => FMI3_FALSE,
            })
        })
    }
}

/// # Safety
/// `vr` and `value` must be NULL or valid for `nvr` / `n_values` elements.
pub unsafe fn set_float64<M: Exported>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    value: *const fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi3SetFloat64", MASK_SET, |inst| {
            scalar_count(nvr, n_values)?;
            let vrs = in_slice(vr, nvr, "valueReferences")?;
            let vals = in_slice(value, nvr, "values")?;
            let time = inst.table.fmi3_time_vr();
            for &r in vrs {
                inst.check3(r, "Float64")?;
                if r == time {
                    return Err(Failure::error(format!(
                        "value reference {r} is the independent variable 'time', which cannot be set (fmi3DoStep advances it)"
                    )));
                }
            }
            inst.set_values(vrs, vals, BaseType::Real, |x| Ok(Val::R(x)))
        })
    }
}

/// # Safety
/// `vr` and `value` must be NULL or valid for `nvr` / `n_values` elements.
pub unsafe fn set_int32<M: Exported>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    value: *const fmi3Int32,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi3SetInt32", MASK_SET, |inst| {
            scalar_count(nvr, n_values)?;
            let vrs = in_slice(vr, nvr, "valueReferences")?;
            let vals = in_slice(value, nvr, "values")?;
            for &r in vrs {
                inst.check3(r, "Int32")?;
            }
            inst.set_values(vrs, vals, BaseType::Integer, |x| Ok(Val::I(x)))
        })
    }
}

/// # Safety
/// `vr` and `value` must be NULL or valid for `nvr` / `n_values` elements.
pub unsafe fn set_boolean<M: Exported>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    value: *const fmi3Boolean,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi3SetBoolean", MASK_SET, |inst| {
            scalar_count(nvr, n_values)?;
            let vrs = in_slice(vr, nvr, "valueReferences")?;
            let vals = in_slice(value, nvr, "values")?;
            for &r in vrs {
                inst.check3(r, "Boolean")?;
            }
            inst.set_values(vrs, vals, BaseType::Boolean, |x| match x {
                FMI3_TRUE => Ok(Val::B(true)),
                FMI3_FALSE => Ok(Val::B(false)),
                other => Err(format!("{other} is neither fmi3True (1) nor fmi3False (0)")),
            })
        })
    }
}

/// A typed get or set of a type no variable of this FMU has (Float32, the 8/16/64-bit and
/// unsigned integers, String, Binary): the arguments are checked as for the other types, then
/// every value reference is refused with its reason (unknown, or of another type); with
/// `nValueReferences = 0` the call succeeds and does nothing.
///
/// # Safety
/// `vr` must be NULL or valid for `nvr` elements; `values` NULL or valid for `n_values`.
// The C function's five arguments plus its name, type and direction.
#[allow(clippy::too_many_arguments)]
pub unsafe fn absent_type<M: Exported>(
    c: fmi3Instance,
    fname: &str,
    type_name: &str,
    setter: bool,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const std::os::raw::c_void,
    n_values: usize,
) -> fmi3Status {
    let mask = if setter { MASK_SET } else { MASK_GET };
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, fname, mask, |inst| {
            scalar_count(nvr, n_values)?;
            let vrs = in_slice(vr, nvr, "valueReferences")?;
            in_slice(values as *const u8, n_values, "values")?;
            for &r in vrs {
                inst.check3(r, type_name)?;
            }
            OK
        })
    }
}

/// # Safety
/// `state` must be NULL or a valid pointer to an `fmi3FMUState`.
pub unsafe fn get_fmu_state<M: Exported>(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe { get_fmu_state_as::<M>("fmi3GetFMUState", c, state) }
}

/// # Safety
/// As [`call`]; `state` is checked against this instance's states.
pub unsafe fn set_fmu_state<M: Exported>(c: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe { set_fmu_state_as::<M>("fmi3SetFMUState", c, state) }
}

/// # Safety
/// `state` must be NULL or a valid pointer to an `fmi3FMUState`.
pub unsafe fn free_fmu_state<M: Exported>(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe { free_fmu_state_as::<M>("fmi3FreeFMUState", c, state) }
}

/// # Safety
/// `size` must be NULL or valid.
pub unsafe fn serialized_fmu_state_size<M: Exported>(
    c: fmi3Instance,
    state: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe { serialized_fmu_state_size_as::<M>("fmi3SerializedFMUStateSize", c, state, size) }
}

/// # Safety
/// `bytes` must be NULL or valid for `size` bytes.
pub unsafe fn serialize_fmu_state<M: Exported>(
    c: fmi3Instance,
    state: fmi3FMUState,
    bytes: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe { serialize_fmu_state_as::<M>("fmi3SerializeFMUState", c, state, bytes, size) }
}

/// # Safety
/// `bytes` must be NULL or valid for `size` bytes; `state` NULL or valid.
pub unsafe fn deserialize_fmu_state<M: Exported>(
    c: fmi3Instance,
    bytes: *const fmi3Byte,
    size: usize,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe { de_serialize_fmu_state_as::<M>("fmi3DeserializeFMUState", c, bytes, size, state) }
}

/// `fmi3DoStep` (FMI 3.0 §4.2.1). The model steps to `tc + h` (`earlyReturn` false,
/// `lastSuccessfulTime = tc + h`) or ends the simulation at some `t` in `[tc, tc + h]`
/// (`terminateSimulation` true, `lastSuccessfulTime = t`, `earlyReturn` true if `t < tc + h`
/// and the importer allowed early return; the instance is then in `stepDiscarded`, where
/// `fmi3Terminate` leads on). `eventHandlingNeeded` is always false (no event mode). On
/// `fmi3Discard`/`fmi3Error` the output arguments still hold the FMU's time.
///
/// # Safety
/// `c` must be NULL or a live instance of this model; the output pointers NULL or valid.
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: Exported>(
    c: fmi3Instance,
    tc: fmi3Float64,
    h: fmi3Float64,
    _no_set_prior: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut fmi3Float64,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi3DoStep", MASK_DO_STEP, |inst| {
            non_null(event_handling_needed, "eventHandlingNeeded")?;
            non_null(terminate_simulation, "terminateSimulation")?;
            non_null(early_return, "earlyReturn")?;
            non_null(last_successful_time, "lastSuccessfulTime")?;
            let r = inst.step(tc, h);
            *event_handling_needed = FMI3_FALSE;
            *terminate_simulation = FMI3_FALSE;
            *early_return = FMI3_FALSE;
            *last_successful_time = inst.time;
            match r? {
                Stepped::Completed => OK,
                Stepped::Terminated(message) => {
                    *terminate_simulation = FMI3_TRUE;
                    if inst.early_return_allowed && inst.time < tc + h {
                        *early_return = FMI3_TRUE;
                    }
                    inst.log(
                        fmi2Status::fmi2OK,
                        LogCategory::StatusWarning,
                        &format!(
                            "fmi3DoStep: the model ends the simulation at t = {:?} (terminateSimulation): {message}",
                            inst.time
                        ),
                    );
                    OK
                }
            }
        })
    }
}
