//! Every call of the real FMUs does bounded work: steps that would need
//! more than a million RK4 substeps or controller samples, periods below the declared minimum,
//! communication points far from the FMU time and restored states whose clock is far away or
//! NaN are refused with `fmi2Error` and a reason, instead of hanging. Each call runs under a
//! watchdog, so a regression fails the test instead of hanging CI.

use std::sync::mpsc;
use std::time::Duration;

use crate::fmu_support::*;
use nsa_fmi2::export::serialize::{frame, unframe};
use nsa_fmi2::types::status::*;

/// Runs `f` in a thread and fails if it does not finish within 10 s (the libraries are built
/// and loaded before the clock starts).
fn within_10s<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let _ = (controller(), plant());
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(Duration::from_secs(10)) {
        Ok(v) => v,
        Err(e) => panic!("{what}: did not return within 10 s ({e})"),
    }
}

/// The text of the logged message that contains `needle` (fails if there is none).
fn logged(log: &Log, needle: &str) -> String {
    log.expect(needle)
        .into_iter()
        .find(|m| m.text.contains(needle))
        .map(|m| m.text)
        .unwrap_or_default()
}

/// The declared `min` of the Real variable `name` in the library's model description.
fn declared_min(lib: &Lib, name: &str) -> Option<f64> {
    let md = nsa_fmi2::xml_read::parse_model_description(&lib.xml).unwrap();
    let v = md.model_variables.iter().find(|v| v.name == name).unwrap();
    match v.kind {
        nsa_fmi2::description::VariableType::Real { min, .. } => min,
        ref other => panic!("{name} is not a Real: {other:?}"),
    }
}

fn initialized(lib: &'static Lib, name: &str, t0: f64) -> Inst {
    let i = Inst::new(lib, name);
    i.setup(t0);
    i.enter();
    i.exit();
    i
}

/// The serialized current state of `i` with its FMU time replaced, re-sealed with a valid
/// checksum (the checksum guards against corruption, not against a crafted state).
fn state_with_time(i: &Inst, time: f64) -> Vec<u8> {
    let s = get_state(i);
    let bytes = serialize(i, s);
    let (mut part, payload) = unframe(&i.lib.guid, &bytes).expect("own state");
    part.time = time;
    frame(&i.lib.guid, &part, payload)
}

#[test]
fn plant_refuses_steps_beyond_the_substep_limit_quickly() {
    within_10s("plant huge steps", || {
        let p = initialized(plant(), "p", 0.0);
        for h in [1e6, 1e300] {
            assert_eq!(p.step(0.0, h), fmi2Error, "h = {h}");
            let m = logged(&p.log, "RK4 substeps");
            assert!(m.contains("limit of 1000000"), "{m}");
            assert!(m.contains("max_substep"), "{m}");
        }
        // Refused before any effect: the instance steps on normally.
        assert_eq!(p.step(0.0, 1e-3), fmi2OK, "{:?}", p.log.take());
    });
}

#[test]
fn plant_max_substep_below_the_declared_minimum_is_refused() {
    within_10s("plant max_substep", || {
        let p = Inst::new(plant(), "p");
        let vr = [plant().vr("max_substep")];
        let set = |v: f64| unsafe { (plant().api.fmi2SetReal)(p.c, vr.as_ptr(), 1, [v].as_ptr()) };
        assert_eq!(set(1e-9), fmi2Error);
        p.log.expect("max_substep");
        // The declared minimum is usable: 1000 substeps for a 1 ms step.
        assert_eq!(set(1e-6), fmi2OK, "{:?}", p.log.take());
        p.setup(0.0);
        p.enter();
        p.exit();
        assert_eq!(p.step(0.0, 1e-3), fmi2OK, "{:?}", p.log.take());
    });
    assert_eq!(declared_min(plant(), "max_substep"), Some(1e-6));
}

#[test]
fn controller_refuses_steps_beyond_the_sample_limit_quickly() {
    within_10s("controller huge steps", || {
        let c = initialized(controller(), "c", 0.0);
        for h in [1e6, 1e300] {
            assert_eq!(c.step(0.0, h), fmi2Error, "h = {h}");
            let m = logged(&c.log, "samples of Ts");
            assert!(m.contains("limit of 1000000"), "{m}");
        }
        assert_eq!(c.step(0.0, 1e-3), fmi2OK, "{:?}", c.log.take());
    });
}

#[test]
fn controller_ts_below_the_declared_minimum_is_refused() {
    let c = Inst::new(controller(), "c");
    let vr = [controller().vr("Ts")];
    let set = |v: f64| unsafe { (controller().api.fmi2SetReal)(c.c, vr.as_ptr(), 1, [v].as_ptr()) };
    assert_eq!(set(1e-9), fmi2Error);
    c.log.expect("Ts");
    assert_eq!(set(1e-6), fmi2OK, "{:?}", c.log.take());
    assert_eq!(declared_min(controller(), "Ts"), Some(1e-6));
}

#[test]
fn communication_point_is_checked_with_an_absolute_tolerance() {
    within_10s("controller at startTime -1e20", || {
        let c = initialized(controller(), "c", -1e20);
        // A relative tolerance of 1e-9 |t| accepted this tc, 1e10 s from the FMU time, and the
        // controller then caught up 1e13 samples.
        assert_eq!(c.step(-1e20 + 1e10, 1e-3), fmi2Error);
        c.log.expect("is not the FMU time");
    });
    let p = initialized(plant(), "p", 1e6);
    assert_eq!(p.step(1e6 + 1e-6, 1e-3), fmi2Error);
    p.log.expect("is not the FMU time");
    // Within the tolerance (1 ns): accepted.
    assert_eq!(p.step(1e6 + 1e-10, 1e-3), fmi2OK, "{:?}", p.log.take());
}

#[test]
fn controller_refuses_to_catch_up_a_far_restored_clock() {
    within_10s("controller restored at t = 1e300", || {
        let c = initialized(controller(), "c", 0.0);
        let bytes = state_with_time(&c, 1e300);
        let s = deserialize(&c, &bytes).expect("a sealed state with a finite time");
        c.ok(unsafe { (controller().api.fmi2SetFMUstate)(c.c, s) }, "set");
        assert_eq!(c.step(1e300, 1e290), fmi2Error);
        c.log.expect("samples of Ts");
    });
}

#[test]
fn a_restored_nan_time_does_not_bypass_the_communication_point_check() {
    let c = initialized(controller(), "c", 0.0);
    let bytes = state_with_time(&c, f64::NAN);
    // Refused when deserialized (a restored state is validated as fmi2Set* validates its
    // values); fmi2DoStep refuses a non-finite FMU time as well.
    assert_eq!(deserialize(&c, &bytes), Err(fmi2Error));
    c.log.expect("the time NaN is not finite");
}

// ---------------------------------------------------------------------------------------------
// A deserialized FMU state is validated as fmi2Set* would validate it.
// ---------------------------------------------------------------------------------------------

/// The byte offset of the settable variable `name` in the model payload (the settable
/// variables, parameters and inputs, come first, in XML order) and its base type.
fn payload_offset(lib: &Lib, name: &str) -> (usize, nsa_fmi2::description::BaseType) {
    use nsa_fmi2::description::{BaseType, Causality};
    let md = nsa_fmi2::xml_read::parse_model_description(&lib.xml).unwrap();
    let mut at = 0;
    for v in &md.model_variables {
        if !matches!(v.causality, Causality::Parameter | Causality::Input) {
            continue;
        }
        let base = v.kind.base_type();
        if v.name == name {
            return (at, base);
        }
        at += match base {
            BaseType::Real => 8,
            BaseType::Integer | BaseType::Enumeration => 4,
            BaseType::Boolean => 1,
            other => panic!("{name}: the controller has no {other:?} variables"),
        };
    }
    panic!("{name} is not settable");
}

/// The serialized current state of `i` with the payload bytes of `name` replaced by `value`,
/// re-sealed with a valid checksum.
fn state_with_value(i: &Inst, name: &str, value: &[u8]) -> Vec<u8> {
    let s = get_state(i);
    let bytes = serialize(i, s);
    let (part, payload) = unframe(&i.lib.guid, &bytes).expect("own state");
    let (at, _) = payload_offset(i.lib, name);
    let mut payload = payload.to_vec();
    payload[at..at + value.len()].copy_from_slice(value);
    frame(&i.lib.guid, &part, &payload)
}

#[test]
fn restored_parameters_are_range_checked_like_fmi2_set() {
    let c = initialized(controller(), "c", 0.0);
    // Unchanged re-sealed state: accepted (the helper is right).
    let ok = state_with_value(&c, "law", &1i32.to_le_bytes());
    assert!(deserialize(&c, &ok).is_ok(), "{:?}", c.log.take());
    for (name, bytes) in [
        ("law", 7i32.to_le_bytes().to_vec()),
        ("configuration", 7i32.to_le_bytes().to_vec()),
        ("Ts", 1e-300f64.to_le_bytes().to_vec()),
        ("Ts", f64::NAN.to_le_bytes().to_vec()),
    ] {
        let bad = state_with_value(&c, name, &bytes);
        assert_eq!(deserialize(&c, &bad), Err(fmi2Error), "{name}");
        logged(&c.log, name);
    }
    let p = initialized(plant(), "p", 0.0);
    let bad = state_with_value(&p, "configuration", &7i32.to_le_bytes());
    assert_eq!(deserialize(&p, &bad), Err(fmi2Error));
    let m = logged(&p.log, "configuration");
    assert!(m.contains("outside"), "{m}");
    let bad = state_with_value(&p, "max_substep", &1e-300f64.to_le_bytes());
    assert_eq!(deserialize(&p, &bad), Err(fmi2Error));
    logged(&p.log, "max_substep");
}

#[test]
fn restored_fmi_states_must_be_savable() {
    let c = initialized(controller(), "c", 0.0);
    let bytes = serialize(&c, get_state(&c));
    let (mut part, payload) = unframe(&c.lib.guid, &bytes).expect("own state");
    part.fmi_state = nsa_fmi2::export::FmiState::Fatal.to_byte();
    let bad = frame(&c.lib.guid, &part, payload);
    assert_eq!(deserialize(&c, &bad), Err(fmi2Error));
    c.log.expect("FMI state fatal cannot have been saved");
}
