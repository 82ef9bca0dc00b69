//! The export-sequence fuzzer's FMI 3.0 model: random FMI 3.0 call sequences (legal ones and
//! ones that break the state machine, bad arguments, FMU states taken, restored, serialized
//! and freed) drive the real `fmi3*` functions of the fixture FMU, and every returned status
//! and every output argument of `fmi3DoStep` is compared with a reference model of the FMI 3.0
//! co-simulation state machine without event mode (FMI 3.0 §4.2.5: `instantiated`,
//! `initializationMode`, `stepMode`, `terminated`; written here from the standard,
//! independently of the layer's masks). The layer's documented choices that the standard
//! leaves open are part of the model: the getters are refused in `instantiated` (as in FMI
//! 2.0), the independent variable `time` is never settable, event mode and step-mode entry are
//! refused (`hasEventMode="false"`). quickcheck shrinks a failing sequence to a minimal one.
//!
//! CI runs `NSA_FUZZ_SEQUENCES` sequences (default 3 000), as for FMI 2.0
//! ([`super::export_sequences`]); a watchdog fails the test if the run takes too long.

use std::ptr::null_mut;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

use crate::export_support::*;
use nsa_fmi2::types3::status3::*;
use nsa_fmi2::types3::*;
use nsa_fmi2_testing::fmi3::{Api3, Inst3};
use quickcheck::{Arbitrary, Gen, TestResult};

/// The states of FMI 3.0's co-simulation state chart (no event mode) a synchronous FMU can be
/// in outside `error`/`fatal`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum S {
    Instantiated,
    Init,
    Step,
    Terminated,
}

/// One call of a sequence.
#[derive(Debug, Clone)]
enum Call {
    /// fmi3EnterInitializationMode(start 0, stop).
    Enter {
        stop: Option<f64>,
    },
    Exit,
    /// The input F (settable in instantiated, initializationMode, stepMode).
    SetInput(f64),
    /// The fixed parameter k (settable in instantiated and initializationMode only).
    SetFixed(f64),
    /// An output (gettable from initializationMode on).
    GetOutput,
    /// The independent variable time (gettable as an output; its value is the FMU's time).
    GetTime,
    /// fmi3SetFloat64 of time: always refused.
    SetTime,
    /// fmi3SetFloat64 with nValues != nValueReferences: always refused.
    BadNValues,
    /// A value reference the FMU does not have.
    SetUnknown,
    /// fmi3DoStep at the FMU's time with step `h`.
    Step(f64),
    /// fmi3DoStep at a communication point that is not the FMU's time.
    StepDrifted,
    Terminate,
    Reset,
    GetState,
    SetState(usize),
    FreeState(usize),
    /// Serialize saved state i and deserialize it as a new one.
    Roundtrip(usize),
    /// fmi3EnterEventMode / fmi3EnterStepMode: always refused (no event mode).
    EventMode(bool),
}

impl Arbitrary for Call {
    fn arbitrary(g: &mut Gen) -> Call {
        let pick = |g: &mut Gen, xs: &[f64]| *g.choose(xs).unwrap_or(&0.0);
        let idx = usize::arbitrary(g) % 4;
        match u8::arbitrary(g) % 21 {
            0..=2 => Call::Enter {
                stop: if bool::arbitrary(g) {
                    Some(pick(g, &[0.25, 1.0, -1.0, f64::NAN]))
                } else {
                    None
                },
            },
            3 | 4 => Call::Exit,
            5 => Call::SetInput(pick(g, &[0.0, 1.0, -2.5, f64::NAN, f64::INFINITY])),
            6 => Call::SetFixed(pick(g, &[1.0, 9.0])),
            7 => Call::GetOutput,
            8 => Call::GetTime,
            9 => {
                if bool::arbitrary(g) {
                    Call::SetTime
                } else {
                    Call::BadNValues
                }
            }
            10 => Call::SetUnknown,
            11..=13 => Call::Step(pick(
                g,
                &[0.1, 0.05, 2.0, 0.0, -0.1, f64::NAN, f64::INFINITY, 1e-300],
            )),
            14 => Call::StepDrifted,
            15 => Call::Terminate,
            16 => Call::Reset,
            17 => Call::GetState,
            18 => Call::SetState(idx),
            19 => {
                if bool::arbitrary(g) {
                    Call::FreeState(idx)
                } else {
                    Call::Roundtrip(idx)
                }
            }
            _ => Call::EventMode(bool::arbitrary(g)),
        }
    }
}

/// The reference model: state, time, stop time.
#[derive(Debug, Clone)]
struct Model {
    s: S,
    t: f64,
    stop: Option<f64>,
}

const START: Model = Model {
    s: S::Instantiated,
    t: 0.0,
    stop: None,
};

struct Saved {
    ptr: fmi3FMUState,
    model: Model,
}

static CALLS: AtomicU64 = AtomicU64::new(0);
static SEQUENCES: AtomicU64 = AtomicU64::new(0);

fn api3() -> &'static Api3 {
    static API: OnceLock<Api3> = OnceLock::new();
    API.get_or_init(|| fixture().api3())
}

/// FMI 3.0's `time`: the value reference after the table's variables.
fn time_vr() -> u32 {
    let md = nsa_fmi2::xml_read::parse_model_description(&xml()).expect("fixture XML");
    md.model_variables.len() as u32
}

fn allowed_step(m: &Model, h: f64) -> bool {
    h.is_finite() && h > 0.0 && m.t + h > m.t && m.stop.is_none_or(|stop| m.t + h <= stop + 1e-9)
}

fn ok_if(ok: bool) -> fmi3Status {
    if ok {
        fmi3OK
    } else {
        fmi3Error
    }
}

/// Runs one sequence; returns the first disagreement with the model.
fn run(calls: &[Call]) -> Result<(), String> {
    SEQUENCES.fetch_add(1, Ordering::Relaxed);
    let a = api3();
    let i = Inst3::new(a, "seq3", &guid());
    let mut m = START;
    let mut saved: Vec<Saved> = Vec::new();
    let (f, k, x, time) = (vr("F"), vr("k"), vr("x"), time_vr());
    let mut out = Ok(());
    for (n, call) in calls.iter().enumerate() {
        CALLS.fetch_add(1, Ordering::Relaxed);
        let before = m.clone();
        let mut extra = None;
        let (got, want): (fmi3Status, fmi3Status) = match call {
            Call::Enter { stop } => {
                let (def, st) = stop.map_or((FMI3_FALSE, 0.0), |s| (FMI3_TRUE, s));
                let got =
                    unsafe { (a.fmi3EnterInitializationMode)(i.c, FMI3_FALSE, 0.0, 0.0, def, st) };
                let ok = m.s == S::Instantiated && stop.is_none_or(|s| s >= 0.0);
                if ok {
                    m = Model {
                        s: S::Init,
                        t: 0.0,
                        stop: *stop,
                    };
                }
                (got, ok_if(ok))
            }
            Call::Exit => {
                let got = unsafe { (a.fmi3ExitInitializationMode)(i.c) };
                let ok = m.s == S::Init;
                if ok {
                    m.s = S::Step;
                }
                (got, ok_if(ok))
            }
            Call::SetInput(v) => {
                let got = i.set_f64(&[f], &[*v]);
                (
                    got,
                    ok_if(matches!(m.s, S::Instantiated | S::Init | S::Step) && v.is_finite()),
                )
            }
            Call::SetFixed(v) => {
                let got = i.set_f64(&[k], &[*v]);
                (got, ok_if(matches!(m.s, S::Instantiated | S::Init)))
            }
            Call::GetOutput | Call::GetTime => {
                let r = if matches!(call, Call::GetTime) {
                    time
                } else {
                    x
                };
                let got = match i.get_f64(&[r]) {
                    Ok(v) if r == time && v[0] != m.t => {
                        extra = Some(format!("time reads {} but the FMU's time is {}", v[0], m.t));
                        fmi3Fatal
                    }
                    Ok(v) if v[0].is_finite() => fmi3OK,
                    Ok(_) => fmi3Fatal, // a non-finite output never conforms
                    Err(s) => s,
                };
                (got, ok_if(matches!(m.s, S::Init | S::Step | S::Terminated)))
            }
            Call::SetTime => (i.set_f64(&[time], &[1.0]), fmi3Error),
            Call::BadNValues => {
                let v = [1.0, 2.0];
                let got = unsafe { (a.fmi3SetFloat64)(i.c, [f].as_ptr(), 1, v.as_ptr(), 2) };
                (got, fmi3Error)
            }
            Call::SetUnknown => (i.set_f64(&[987_654], &[1.0]), fmi3Error),
            Call::Step(h) => {
                let r = i.step(m.t, *h);
                let ok = m.s == S::Step && allowed_step(&m, *h);
                if ok {
                    m.t += h;
                    let want = (false, false, false, m.t);
                    let have = (
                        r.event_handling_needed,
                        r.terminate,
                        r.early_return,
                        r.last_successful_time,
                    );
                    if have != want {
                        extra = Some(format!(
                            "fmi3DoStep's outputs {have:?}, the model's {want:?}"
                        ));
                    }
                }
                (
                    if extra.is_some() { fmi3Fatal } else { r.status },
                    ok_if(ok),
                )
            }
            Call::StepDrifted => (i.step(m.t + 0.5, 0.1).status, fmi3Error),
            Call::Terminate => {
                let got = unsafe { (a.fmi3Terminate)(i.c) };
                let ok = m.s == S::Step;
                if ok {
                    m.s = S::Terminated;
                }
                (got, ok_if(ok))
            }
            Call::Reset => {
                let got = unsafe { (a.fmi3Reset)(i.c) };
                m = START;
                (got, fmi3OK)
            }
            Call::GetState => {
                let (got, p) = i.get_state();
                if got == fmi3OK {
                    saved.push(Saved {
                        ptr: p,
                        model: m.clone(),
                    });
                }
                (got, fmi3OK)
            }
            Call::SetState(j) => match saved.get(*j) {
                Some(sv) => {
                    let got = unsafe { (a.fmi3SetFMUState)(i.c, sv.ptr) };
                    m = sv.model.clone();
                    (got, fmi3OK)
                }
                None => continue,
            },
            Call::FreeState(j) => {
                if *j >= saved.len() {
                    continue;
                }
                let mut sv = saved.remove(*j);
                (unsafe { (a.fmi3FreeFMUState)(i.c, &mut sv.ptr) }, fmi3OK)
            }
            Call::Roundtrip(j) => {
                let Some(sv) = saved.get(*j) else { continue };
                let mut size = 0usize;
                let s1 = unsafe { (a.fmi3SerializedFMUStateSize)(i.c, sv.ptr, &mut size) };
                let mut bytes = vec![0u8; size];
                let s2 =
                    unsafe { (a.fmi3SerializeFMUState)(i.c, sv.ptr, bytes.as_mut_ptr(), size) };
                let mut p: fmi3FMUState = null_mut();
                let s3 = unsafe { (a.fmi3DeserializeFMUState)(i.c, bytes.as_ptr(), size, &mut p) };
                let worst = [s1, s2, s3]
                    .into_iter()
                    .max_by_key(|s| s.0)
                    .unwrap_or(fmi3OK);
                if s3 == fmi3OK {
                    let model = sv.model.clone();
                    saved.push(Saved { ptr: p, model });
                }
                (worst, fmi3OK)
            }
            Call::EventMode(step) => {
                let got = unsafe {
                    if *step {
                        (a.fmi3EnterStepMode)(i.c)
                    } else {
                        (a.fmi3EnterEventMode)(i.c)
                    }
                };
                (got, fmi3Error)
            }
        };
        if got != want || extra.is_some() {
            out = Err(format!(
                "call {n} {call:?} in state {:?} (t = {}): got {got:?}, the standard asks {want:?}{}; log: {:?}",
                before.s,
                before.t,
                extra.map(|e| format!(" ({e})")).unwrap_or_default(),
                i.log.take()
            ));
            break;
        }
        let _ = i.log.take();
    }
    for mut sv in saved.drain(..) {
        unsafe { (a.fmi3FreeFMUState)(i.c, &mut sv.ptr) };
    }
    out
}

fn prop(calls: Vec<Call>) -> TestResult {
    match run(&calls) {
        Ok(()) => TestResult::passed(),
        Err(e) => TestResult::error(e),
    }
}

#[test]
fn random_fmi3_call_sequences_get_the_statuses_the_standard_asks_for() {
    // Warm the fixture (build + load) outside the watchdog's budget.
    let _ = api3();
    fuzz_sequences("FMI 3.0", prop as fn(Vec<Call>) -> TestResult);
    eprintln!(
        "export_sequences3: {} sequences, {} calls, 0 crashes, 0 hangs, 0 non-conforming statuses",
        SEQUENCES.load(Ordering::Relaxed),
        CALLS.load(Ordering::Relaxed)
    );
}

/// Instantiation refuses what this FMU does not provide, with the reason, and returns NULL:
/// event mode, intermediate variables, a wrong instantiation token, a blank name.
#[test]
fn fmi3_instantiation_refuses_what_the_fmu_does_not_provide() {
    use nsa_fmi2_testing::fmi3::logger3;
    use nsa_fmi2_testing::Log;
    use std::ffi::CString;
    let a = api3();
    let token = CString::new(guid()).unwrap();
    let vrs = [0u32];
    for (name, tok, event, n_required, why) in [
        ("a", token.as_c_str(), FMI3_TRUE, 0, "hasEventMode"),
        (
            "a",
            token.as_c_str(),
            FMI3_FALSE,
            1,
            "providesIntermediateUpdate",
        ),
        ("a", c"{nope}", FMI3_FALSE, 0, "does not match"),
        ("  ", token.as_c_str(), FMI3_FALSE, 0, "blank"),
    ] {
        let log = Box::new(Log::default());
        let name = CString::new(name).unwrap();
        let c = unsafe {
            (a.fmi3InstantiateCoSimulation)(
                name.as_ptr(),
                tok.as_ptr(),
                c"".as_ptr(),
                FMI3_FALSE,
                FMI3_FALSE,
                event,
                FMI3_FALSE,
                vrs.as_ptr(),
                n_required,
                &*log as *const Log as *mut std::ffi::c_void,
                logger3(),
                None,
            )
        };
        assert!(c.is_null(), "{why}");
        log.expect(why);
    }
}

/// Every function of `fmi3Functions.h` is exported (FMPy resolves them all when it loads a
/// binary), and the FMI 3.0 description is what the library says.
#[test]
fn every_fmi3_function_is_exported() {
    let lib = &fixture().api;
    for name in FUNCTION_NAMES3 {
        let p: Result<*mut std::ffi::c_void, _> = unsafe { lib.symbol(name) };
        assert!(p.is_ok(), "{name} is not exported");
    }
    assert!(api3().xml3.contains(r#"fmiVersion="3.0""#));
    assert!(api3()
        .xml3
        .contains(&format!(r#"instantiationToken="{}""#, guid())));
}

/// FMI 3.0 §4.2.1: a model that ends the simulation (the fixture's `stop_at` = 0.25) inside
/// the step 0.2 -> 0.3 makes fmi3DoStep return fmi3OK with `terminateSimulation` true and
/// `lastSuccessfulTime` 0.25; `earlyReturn` is true only if the importer allowed early
/// return. The instance then refuses a further step and accepts fmi3Terminate; the steps
/// before carry no flag.
#[test]
fn a_model_ends_the_simulation_through_terminate_simulation() {
    use nsa_fmi2_testing::fmi3::{logger3, Inst3};
    use nsa_fmi2_testing::Log;
    use std::ffi::CString;
    let a = api3();
    let token = CString::new(guid()).unwrap();
    for early_allowed in [FMI3_FALSE, FMI3_TRUE] {
        let log = Box::new(Log::default());
        let c = unsafe {
            (a.fmi3InstantiateCoSimulation)(
                c"ends".as_ptr(),
                token.as_ptr(),
                c"".as_ptr(),
                FMI3_FALSE,
                FMI3_FALSE,
                FMI3_FALSE,
                early_allowed,
                std::ptr::null(),
                0,
                &*log as *const Log as *mut std::ffi::c_void,
                logger3(),
                None,
            )
        };
        assert!(!c.is_null());
        let i = Inst3 { api: a, c, log };
        assert_eq!(i.set_f64(&[vr("stop_at")], &[0.25]), fmi3OK);
        unsafe {
            assert_eq!(
                (a.fmi3EnterInitializationMode)(i.c, FMI3_FALSE, 0.0, 0.0, FMI3_FALSE, 0.0),
                fmi3OK
            );
            assert_eq!((a.fmi3ExitInitializationMode)(i.c), fmi3OK);
        }
        for t in [0.0, 0.1] {
            let r = i.step(t, 0.1);
            assert_eq!(
                (r.status, r.terminate, r.early_return),
                (fmi3OK, false, false)
            );
        }
        let r = i.step(0.2, 0.1);
        assert_eq!(r.status, fmi3OK, "{early_allowed}");
        assert!(r.terminate, "{early_allowed}");
        assert_eq!(r.early_return, early_allowed == FMI3_TRUE);
        assert_eq!(r.last_successful_time, 0.25);
        assert!(!r.event_handling_needed);
        i.log
            .expect("ends the simulation at t = 0.25 (terminateSimulation)");
        assert_eq!(i.step(0.25, 0.1).status, fmi3Error);
        assert_eq!(unsafe { (a.fmi3Terminate)(i.c) }, fmi3OK);
    }
}
