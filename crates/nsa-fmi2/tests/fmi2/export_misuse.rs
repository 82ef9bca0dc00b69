//! Misuse of the fixture FMU through its C functions: every call below must return the
//! status the FMI 2.0 standard asks for, log why, and not crash.

use std::ffi::CString;
use std::ptr::{null, null_mut};

use crate::export_support::*;
use nsa_fmi2::types::status::*;
use nsa_fmi2::types::*;

#[test]
fn every_cs_function_is_exported_and_version_strings_are_right() {
    let lib = unsafe { libloading::Library::new(fixture_so()) }.unwrap();
    for name in CS_FUNCTION_NAMES {
        let sym = format!("{name}\0");
        assert!(
            unsafe { lib.get::<unsafe extern "C" fn()>(sym.as_bytes()) }.is_ok(),
            "{name} is not exported"
        );
    }
    let a = api();
    let v = unsafe { std::ffi::CStr::from_ptr((a.fmi2GetVersion)()) };
    assert_eq!(v.to_str().unwrap(), "2.0");
    let p = unsafe { std::ffi::CStr::from_ptr((a.fmi2GetTypesPlatform)()) };
    assert_eq!(p.to_str().unwrap(), "default");
}

#[test]
fn instantiate_rejects_wrong_guid_type_and_null_arguments() {
    let log = Inst::try_new(
        "a",
        "{00000000-0000-0000-0000-000000000000}",
        fmi2Type::fmi2CoSimulation,
        true,
    )
    .expect_err("a wrong GUID must be refused");
    log.expect("does not match this FMU's GUID");

    let log = Inst::try_new("a", &guid(), fmi2Type::fmi2ModelExchange, true)
        .expect_err("ModelExchange must be refused");
    log.expect("Co-Simulation only");
    // A value that is no fmi2Type is named as such, not as fmi2ModelExchange.
    for bad in [7, -1] {
        let log = Inst::try_new("a", &guid(), fmi2Type(bad), true)
            .expect_err("an invalid fmuType must be refused");
        log.expect(&format!("fmuType {bad} is not an fmi2Type"));
    }
    // An empty or blank instance name is refused (it names the instance in every message).
    for blank in ["", "   ", "\t"] {
        let log = Inst::try_new(blank, &guid(), fmi2Type::fmi2CoSimulation, true)
            .expect_err("a blank instanceName must be refused");
        log.expect("instanceName is empty or blank");
    }

    // NULL callback struct, NULL instance name, NULL GUID: NULL component, no crash.
    let g = CString::new(guid()).unwrap();
    let n = CString::new("x").unwrap();
    let a = api();
    let c = unsafe {
        (a.fmi2Instantiate)(
            n.as_ptr(),
            fmi2Type::fmi2CoSimulation,
            g.as_ptr(),
            null(),
            null(),
            0,
            0,
        )
    };
    assert!(c.is_null());
    let cb = fmi2CallbackFunctions {
        logger: logger(),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: null_mut(),
    };
    let log = Box::new(Log::default());
    let cb = fmi2CallbackFunctions {
        componentEnvironment: &*log as *const Log as *mut _,
        ..cb
    };
    let c = unsafe {
        (a.fmi2Instantiate)(
            null(),
            fmi2Type::fmi2CoSimulation,
            g.as_ptr(),
            null(),
            &cb,
            0,
            0,
        )
    };
    assert!(c.is_null());
    log.expect("instanceName is NULL");
    let c = unsafe {
        (a.fmi2Instantiate)(
            n.as_ptr(),
            fmi2Type::fmi2CoSimulation,
            null(),
            null(),
            &cb,
            0,
            0,
        )
    };
    assert!(c.is_null());
    log.expect("fmuGUID is NULL");
}

#[test]
fn a_null_logger_does_not_crash() {
    let i = Inst::try_new("quiet", &guid(), fmi2Type::fmi2CoSimulation, false)
        .expect("a NULL logger is allowed");
    assert_eq!(i.step(0.0, 0.1), fmi2Error); // misuse with nobody to tell
    assert_eq!(i.setup(0.0), fmi2OK);
    assert_eq!(i.enter(), fmi2OK);
    assert_eq!(i.exit(), fmi2OK);
    assert_eq!(i.step(0.0, -1.0), fmi2Error);
    assert_eq!(i.step(0.0, 0.1), fmi2OK);
    assert!(i.log.take().is_empty());
}

#[test]
fn null_component_is_refused_by_every_function_that_takes_one() {
    let a = api();
    let vr = [0u32];
    let mut x = [0.0];
    unsafe {
        assert_eq!((a.fmi2DoStep)(null_mut(), 0.0, 0.1, 0), fmi2Error);
        assert_eq!(
            (a.fmi2GetReal)(null_mut(), vr.as_ptr(), 1, x.as_mut_ptr()),
            fmi2Error
        );
        assert_eq!(
            (a.fmi2SetReal)(null_mut(), vr.as_ptr(), 1, x.as_ptr()),
            fmi2Error
        );
        assert_eq!(
            (a.fmi2SetupExperiment)(null_mut(), 0, 0.0, 0.0, 0, 0.0),
            fmi2Error
        );
        assert_eq!((a.fmi2EnterInitializationMode)(null_mut()), fmi2Error);
        assert_eq!((a.fmi2Terminate)(null_mut()), fmi2Error);
        assert_eq!((a.fmi2Reset)(null_mut()), fmi2Error);
        assert_eq!((a.fmi2CancelStep)(null_mut()), fmi2Error);
        let mut s = null_mut();
        assert_eq!((a.fmi2GetFMUstate)(null_mut(), &mut s), fmi2Error);
        (a.fmi2FreeInstance)(null_mut()); // must simply return
    }
}

#[test]
fn calls_out_of_sequence_are_refused_and_named() {
    let i = Inst::new("seq");
    assert_eq!(i.step(0.0, 0.1), fmi2Error);
    i.log
        .expect("fmi2DoStep: not allowed in state instantiated");
    assert_eq!(i.get_real(&[vr("x")]), Err(fmi2Error));
    i.log
        .expect("fmi2GetReal: not allowed in state instantiated");
    assert_eq!(i.exit(), fmi2Error);
    i.log
        .expect("fmi2ExitInitializationMode: not allowed in state instantiated");
    assert_eq!(i.setup(0.0), fmi2OK);
    assert_eq!(i.enter(), fmi2OK);
    assert_eq!(i.setup(0.0), fmi2Error);
    i.log
        .expect("fmi2SetupExperiment: not allowed in state initializationMode");
    assert_eq!(i.step(0.0, 0.1), fmi2Error);
    i.log.expect("not allowed in state initializationMode");
    assert_eq!(i.exit(), fmi2OK);
    assert_eq!(i.enter(), fmi2Error);
    i.log
        .expect("fmi2EnterInitializationMode: not allowed in state stepComplete");
    assert_eq!(unsafe { (api().fmi2Terminate)(i.c) }, fmi2OK);
    assert_eq!(i.step(0.0, 0.1), fmi2Error);
    i.log.expect("fmi2DoStep: not allowed in state terminated");
    // Outputs stay readable after terminate.
    assert!(i.get_real(&[vr("x")]).is_ok());
}

#[test]
fn null_arrays_unknown_and_mistyped_value_references() {
    let i = Inst::initialized("vr");
    let a = api();
    unsafe {
        assert_eq!(
            (a.fmi2GetReal)(i.c, null(), 2, [0.0; 2].as_mut_ptr()),
            fmi2Error
        );
        i.log.expect("vr is NULL but nvr = 2");
        let vrs = [vr("x"), vr("v")];
        assert_eq!((a.fmi2GetReal)(i.c, vrs.as_ptr(), 2, null_mut()), fmi2Error);
        i.log.expect("value is NULL but nvr = 2");
        assert_eq!((a.fmi2SetReal)(i.c, vrs.as_ptr(), 1, null()), fmi2Error);
        i.log.expect("value is NULL but nvr = 1");
        // nvr = 0 with NULL arrays is fine.
        assert_eq!((a.fmi2GetReal)(i.c, null(), 0, null_mut()), fmi2OK);
    }
    assert_eq!(i.get_real(&[vr("x"), 999]), Err(fmi2Error));
    i.log.expect("unknown value reference 999");
    let mut n = [0i32];
    let s = unsafe { (a.fmi2GetInteger)(i.c, [vr("x")].as_ptr(), 1, n.as_mut_ptr()) };
    assert_eq!(s, fmi2Error);
    i.log.expect("is the Real variable 'x', not a Integer");
    let mut st: [fmi2String; 1] = [null()];
    let s = unsafe { (a.fmi2GetString)(i.c, [vr("x")].as_ptr(), 1, st.as_mut_ptr()) };
    assert_eq!(s, fmi2Error);
    i.log.expect("not a String");
    let s = unsafe { (a.fmi2GetInteger)(i.c, [vr("steps")].as_ptr(), 1, n.as_mut_ptr()) };
    assert_eq!(s, fmi2OK);
    assert_eq!(n[0], 0);
}

#[test]
fn set_respects_causality_variability_state_and_values() {
    let i = Inst::new("set");
    // Before initialization: parameters and inputs, not outputs.
    assert_eq!(i.set_real(&[vr("k")], &[9.0]), fmi2OK);
    assert_eq!(i.set_real(&[vr("x")], &[1.0]), fmi2Error);
    i.log.expect("'x' (vr");
    assert_eq!(i.set_real(&[vr("m")], &[f64::NAN]), fmi2Error);
    i.log.expect("is not finite");
    assert_eq!(i.set_real(&[vr("m")], &[-1.0]), fmi2Error);
    i.log.expect("outside [");
    assert_eq!(i.set_integer(&[vr("substeps")], &[0]), fmi2Error);
    i.log.expect("outside [1, 10000]");
    assert_eq!(i.set_boolean(&[vr("damping_on")], &[7]), fmi2Error);
    i.log.expect("neither fmi2True");
    // A rejected multi-value call changes nothing (validated before applying).
    assert_eq!(
        i.set_real(&[vr("c"), vr("m")], &[0.0, f64::INFINITY]),
        fmi2Error
    );
    assert_eq!(i.setup(0.0), fmi2OK);
    assert_eq!(i.enter(), fmi2OK);
    assert_eq!(i.get_real(&[vr("c"), vr("k")]).unwrap(), vec![0.4, 9.0]);
    assert_eq!(i.exit(), fmi2OK);
    // After initialization: fixed parameters no, tunable yes, inputs yes.
    assert_eq!(i.set_real(&[vr("k")], &[1.0]), fmi2Error);
    i.log.expect("cannot be set in state stepComplete");
    assert_eq!(i.set_real(&[vr("c")], &[0.1]), fmi2OK);
    assert_eq!(i.set_real(&[vr("F")], &[f64::NEG_INFINITY]), fmi2Error);
    i.log.expect("is not finite");
    // `a` depends directly on F: visible without a step.
    let a0 = i.get_real(&[vr("a")]).unwrap()[0];
    assert_eq!(i.set_real(&[vr("F")], &[2.0]), fmi2OK);
    let a1 = i.get_real(&[vr("a")]).unwrap()[0];
    assert_eq!(a1 - a0, 2.0); // m = 1
}

#[test]
fn bad_step_sizes_and_drifting_communication_points() {
    let i = Inst::initialized("step");
    for h in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        assert_eq!(i.step(0.0, h), fmi2Error, "h = {h}");
    }
    i.log.expect("communicationStepSize -0.1 must be > 0");
    assert_eq!(i.step(0.5, 0.1), fmi2Error);
    i.log.expect("is not the FMU time 0.0");
    let mut t = 0.0;
    for _ in 0..10 {
        assert_eq!(i.step(t, 0.1), fmi2OK);
        t += 0.1;
    }
    // t accumulated by the importer differs from 1.0 in the last bits: still accepted.
    assert_eq!(i.step(t * (1.0 + 1e-12), 0.1), fmi2OK);
    assert_eq!(i.step(1.1 + 1e-6, 0.1), fmi2Error);
    i.log.expect("allowed 1e-9 s");
    let mut s = fmi2Fatal;
    assert_eq!(
        unsafe { (api().fmi2GetStatus)(i.c, fmi2StatusKind::fmi2DoStepStatus, &mut s) },
        fmi2OK
    );
    assert_eq!(s, fmi2OK);
    let mut last = 0.0;
    assert_eq!(
        unsafe {
            (api().fmi2GetRealStatus)(i.c, fmi2StatusKind::fmi2LastSuccessfulTime, &mut last)
        },
        fmi2OK
    );
    assert!((last - 1.1).abs() < 1e-12);
    assert_eq!(
        unsafe { (api().fmi2GetStatus)(i.c, fmi2StatusKind::fmi2PendingStatus, &mut s) },
        fmi2Discard,
        "a status the FMU cannot give: fmi2Discard (FMI 2.0.3 §2.1.3)"
    );
    i.log.expect("fmi2PendingStatus");
}

#[test]
fn stop_time_is_enforced() {
    let i = Inst::new("stop");
    assert_eq!(
        unsafe { (api().fmi2SetupExperiment)(i.c, FMI2_FALSE, 0.0, 0.0, FMI2_TRUE, 0.25) },
        fmi2OK
    );
    assert_eq!(i.enter(), fmi2OK);
    assert_eq!(i.exit(), fmi2OK);
    assert_eq!(i.step(0.0, 0.2), fmi2OK);
    assert_eq!(i.step(0.2, 0.2), fmi2Error);
    i.log.expect("passes stopTime 0.25");
}

#[test]
fn unsupported_functions_say_so() {
    let i = Inst::initialized("unsupported");
    let a = api();
    let vr = [vr("x")];
    let mut out = [0.0];
    unsafe {
        let s = (a.fmi2GetDirectionalDerivative)(
            i.c,
            vr.as_ptr(),
            1,
            vr.as_ptr(),
            1,
            [1.0].as_ptr(),
            out.as_mut_ptr(),
        );
        assert_eq!(s, fmi2Error);
        i.log.expect("providesDirectionalDerivative");
        let s = (a.fmi2SetRealInputDerivatives)(i.c, vr.as_ptr(), 1, [1].as_ptr(), [0.0].as_ptr());
        assert_eq!(s, fmi2Error);
        i.log.expect("canInterpolateInputs");
        let s =
            (a.fmi2GetRealOutputDerivatives)(i.c, vr.as_ptr(), 1, [1].as_ptr(), out.as_mut_ptr());
        assert_eq!(s, fmi2Error);
        i.log.expect("maxOutputDerivativeOrder");
        assert_eq!((a.fmi2CancelStep)(i.c), fmi2Error);
        i.log
            .expect("fmi2CancelStep: not allowed in state stepComplete");
        // A status kind the FMU cannot give: fmi2Discard (FMI 2.0.3 §2.1.3, §4.2.3), once
        // fmi2Error.
        let mut n = 0;
        assert_eq!(
            (a.fmi2GetIntegerStatus)(i.c, fmi2StatusKind::fmi2DoStepStatus, &mut n),
            fmi2Discard
        );
        i.log.expect("not available through fmi2GetIntegerStatus");
        let mut st: fmi2String = null();
        assert_eq!(
            (a.fmi2GetStringStatus)(i.c, fmi2StatusKind::fmi2PendingStatus, &mut st),
            fmi2Discard
        );
        let mut t = 0.0;
        assert_eq!(
            (a.fmi2GetRealStatus)(i.c, fmi2StatusKind::fmi2PendingStatus, &mut t),
            fmi2Discard
        );
        let mut b = FMI2_TRUE;
        assert_eq!(
            (a.fmi2GetBooleanStatus)(i.c, fmi2StatusKind::fmi2Terminated, &mut b),
            fmi2OK
        );
        assert_eq!(b, FMI2_FALSE);
    }
    // And the instance still works.
    assert_eq!(i.step(0.0, 0.1), fmi2OK);
}

#[test]
fn debug_logging_categories_are_validated_and_honoured() {
    let i = Inst::new("log");
    let a = api();
    let bad = [CString::new("logNonsense").unwrap()];
    let ptrs: Vec<fmi2String> = bad.iter().map(|c| c.as_ptr()).collect();
    assert_eq!(
        unsafe { (a.fmi2SetDebugLogging)(i.c, FMI2_TRUE, 1, ptrs.as_ptr()) },
        fmi2Error
    );
    i.log.expect("unknown log category 'logNonsense'");
    assert_eq!(
        unsafe { (a.fmi2SetDebugLogging)(i.c, FMI2_TRUE, 1, null()) },
        fmi2Error
    );
    i.log.expect("categories is NULL but nvr = 1");

    // logCalls on: every call is logged.
    let calls = [CString::new("logCalls").unwrap()];
    let ptrs: Vec<fmi2String> = calls.iter().map(|c| c.as_ptr()).collect();
    assert_eq!(
        unsafe { (a.fmi2SetDebugLogging)(i.c, FMI2_TRUE, 1, ptrs.as_ptr()) },
        fmi2OK
    );
    assert_eq!(i.setup(0.0), fmi2OK);
    let msgs = i.log.take();
    assert!(msgs
        .iter()
        .any(|m| m.text == "fmi2SetupExperiment" && m.category == "logCalls"));

    // Everything off: a misuse is still refused but not logged.
    assert_eq!(
        unsafe { (a.fmi2SetDebugLogging)(i.c, FMI2_FALSE, 0, null()) },
        fmi2OK
    );
    i.log.take();
    assert_eq!(i.step(0.0, 0.1), fmi2Error);
    assert!(i.log.take().is_empty());
    // Only logStatusError on again.
    let err = [CString::new("logStatusError").unwrap()];
    let ptrs: Vec<fmi2String> = err.iter().map(|c| c.as_ptr()).collect();
    assert_eq!(
        unsafe { (a.fmi2SetDebugLogging)(i.c, FMI2_TRUE, 1, ptrs.as_ptr()) },
        fmi2OK
    );
    assert_eq!(i.step(0.0, 0.1), fmi2Error);
    let msgs = i.log.take();
    assert_eq!(msgs.len(), 1, "{msgs:?}");
    assert_eq!(msgs[0].category, "logStatusError");
    assert_eq!(msgs[0].status, fmi2Error);
}

#[test]
fn a_panic_in_the_model_becomes_fmi2fatal() {
    let i = Inst::initialized("panic");
    assert_eq!(i.set_boolean(&[vr("panic_on_step")], &[FMI2_TRUE]), fmi2OK);
    assert_eq!(i.step(0.0, 0.1), fmi2Fatal);
    let msgs = i
        .log
        .expect("panic in the model: fixture: panic_on_step is set");
    assert!(msgs
        .iter()
        .any(|m| m.status == fmi2Fatal && m.category == "logStatusFatal"));
    assert_eq!(i.get_real(&[vr("x")]), Err(fmi2Error));
    i.log.expect("not allowed in state fatal");
    assert_eq!(unsafe { (api().fmi2Reset)(i.c) }, fmi2Error);
    // Dropping `i` frees the fatal instance.
}

#[test]
fn a_failing_model_enters_error_and_reset_recovers() {
    let i = Inst::new("diverge");
    assert_eq!(i.set_real(&[vr("x0"), vr("k")], &[1e300, 1e300]), fmi2OK);
    assert_eq!(i.setup(0.0), fmi2OK);
    assert_eq!(i.enter(), fmi2OK);
    assert_eq!(i.exit(), fmi2OK);
    assert_eq!(i.step(0.0, 0.1), fmi2Error);
    i.log.expect("the state diverged");
    assert_eq!(i.step(0.1, 0.1), fmi2Error);
    i.log.expect("fmi2DoStep: not allowed in state error");
    assert!(
        i.get_real(&[vr("x")]).is_ok(),
        "get is allowed in state error"
    );
    assert_eq!(unsafe { (api().fmi2Reset)(i.c) }, fmi2OK);
    assert_eq!(i.setup(0.0), fmi2OK);
    assert_eq!(i.enter(), fmi2OK);
    assert_eq!(i.exit(), fmi2OK);
    assert_eq!(
        i.get_real(&[vr("x0")]).unwrap(),
        vec![1.0],
        "reset restores the start values"
    );
    assert_eq!(i.step(0.0, 0.1), fmi2OK);
}

#[test]
fn the_fixture_is_physically_right() {
    // Undamped, unforced: x(t) = cos(2t) for k = 4, m = 1, x0 = 1.
    let i = Inst::new("phys");
    assert_eq!(i.set_boolean(&[vr("damping_on")], &[FMI2_FALSE]), fmi2OK);
    assert_eq!(i.set_integer(&[vr("substeps")], &[20]), fmi2OK);
    assert_eq!(i.setup(0.0), fmi2OK);
    assert_eq!(i.enter(), fmi2OK);
    assert_eq!(i.exit(), fmi2OK);
    let h = 0.01;
    for k in 0..100 {
        assert_eq!(i.step(k as f64 * h, h), fmi2OK);
    }
    let x = i.get_real(&[vr("x")]).unwrap()[0];
    assert!((x - 2.0f64.cos()).abs() < 1e-9, "x(1) = {x}");
}

/// FMI 2.0 §4.2.2–4.2.3: a model that ends the simulation (`ModelError::Terminate`, the
/// fixture's `stop_at`) makes fmi2DoStep return fmi2Discard, fmi2GetBooleanStatus(fmi2Terminated)
/// true and fmi2GetRealStatus(fmi2LastSuccessfulTime) the time it reached, with the outputs of
/// that time; the instance is in stepFailed (no further step, fmi2Terminate allowed).
#[test]
fn a_model_can_end_the_simulation() {
    let a = api();
    let init = |name: &str, stop_at: Option<f64>| {
        let i = Inst::new(name);
        if let Some(s) = stop_at {
            assert_eq!(i.set_real(&[vr("stop_at")], &[s]), fmi2OK);
        }
        assert_eq!(i.setup(0.0), fmi2OK);
        assert_eq!(i.enter(), fmi2OK);
        assert_eq!(i.exit(), fmi2OK);
        i
    };
    let term = |i: &Inst| {
        let mut b = FMI2_FALSE;
        let s = unsafe { (a.fmi2GetBooleanStatus)(i.c, fmi2StatusKind::fmi2Terminated, &mut b) };
        assert_eq!(s, fmi2OK);
        b
    };
    let last = |i: &Inst| {
        let mut t = f64::NAN;
        let s =
            unsafe { (a.fmi2GetRealStatus)(i.c, fmi2StatusKind::fmi2LastSuccessfulTime, &mut t) };
        assert_eq!(s, fmi2OK);
        t
    };
    let i = init("ends", Some(0.25));
    let reference = init("reference", None);
    for (t, h) in [(0.0, 0.1), (0.1, 0.1)] {
        assert_eq!(i.step(t, h), fmi2OK);
        assert_eq!(reference.step(t, h), fmi2OK);
        assert_eq!(term(&i), FMI2_FALSE);
    }
    assert_eq!(i.step(0.2, 0.1), fmi2Discard);
    i.log
        .expect("ends the simulation at t = 0.25 (fmi2Terminated)");
    assert_eq!(term(&i), FMI2_TRUE);
    assert_eq!(last(&i), 0.25);
    let mut st = fmi2OK;
    assert_eq!(
        unsafe { (a.fmi2GetStatus)(i.c, fmi2StatusKind::fmi2DoStepStatus, &mut st) },
        fmi2OK
    );
    assert_eq!(st, fmi2Discard);
    // The outputs are those at 0.25: the reference stepped 0.2 -> 0.25 bit for bit.
    assert_eq!(reference.step(0.2, 0.05), fmi2OK);
    let xs = [vr("x"), vr("v")];
    assert_eq!(i.get_real(&xs).unwrap(), reference.get_real(&xs).unwrap());
    assert_eq!(i.step(0.25, 0.1), fmi2Error);
    i.log.expect("fmi2DoStep: not allowed in state stepFailed");
    assert_eq!(unsafe { (a.fmi2Terminate)(i.c) }, fmi2OK);

    // A step ending exactly at stop_at completes; the next one ends without progress.
    let j = init("exact", Some(0.2));
    assert_eq!(j.step(0.0, 0.1), fmi2OK);
    assert_eq!(j.step(0.1, 0.1), fmi2OK);
    assert_eq!(term(&j), FMI2_FALSE);
    assert_eq!(j.step(0.2, 0.1), fmi2Discard);
    assert_eq!(term(&j), FMI2_TRUE);
    assert_eq!(last(&j), 0.2);
    // fmi2Reset clears the request.
    assert_eq!(unsafe { (a.fmi2Reset)(j.c) }, fmi2OK);
    assert_eq!(j.setup(0.0), fmi2OK);
    assert_eq!(j.enter(), fmi2OK);
    assert_eq!(j.exit(), fmi2OK);
    assert_eq!(term(&j), FMI2_FALSE);
}
