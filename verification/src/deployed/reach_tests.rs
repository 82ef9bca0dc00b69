//! The reachability against the real loop: while the enclosure holds, the real loop (the
//! transcription at f64, bitwise the deployed code) lies inside it at the box's corners, for
//! the plant's own noise and held disturbances within D; and it no longer does when the
//! products lose their rest symbols.

use std::path::Path;

use super::*;
use crate::deployed::single_joint::{Inputs, Params};
use crate::mutation::{self, Mutant};

fn setup() -> (SingleJoint, BoxSpec) {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let exp = nsa_experiment::Experiment::load(&models.join("single-joint-sine.toml")).unwrap();
    let lp = SingleJoint::new(&exp, &exp.law("tsm").unwrap()).unwrap();
    let b = BoxSpec {
        inertia: Interval::new(lp.inertia * 0.9, lp.inertia * 1.1).unwrap(),
        damping: Interval::new(lp.link_damping * 0.5, lp.link_damping * 1.5).unwrap(),
        inputs: InputModel::Bounded {
            noise: lp.noise_bound(),
            disturbance: 0.01,
        },
        offset: Interval::point(0.0),
        fault: false,
    };
    (lp, b)
}

/// The samples (and the first sample where it is outside) of the real loop outside `r`.
fn escapes(lp: &SingleJoint, b: &BoxSpec, r: &Reach) -> Vec<String> {
    let mut out = Vec::new();
    let waves = [
        Wave::Constant { value: 0.01 },
        Wave::Constant { value: -0.01 },
        Wave::Square {
            amplitude: 0.01,
            half_period: 1,
        },
    ];
    for j in [b.inertia.lo, b.inertia.hi] {
        for d in [b.damping.lo, b.damping.hi] {
            for w in waves {
                let p = Params {
                    inertia: j,
                    link_damping: d,
                };
                let mut st = lp.initial_state(0.0);
                for (k, enc) in r.e.iter().enumerate() {
                    let (_, rf) = lp.reference_at(k).unwrap();
                    let (wl, wm) = lp.noise(st.t_plant);
                    assert!(wl.abs() <= lp.noise_bound() && wm.abs() <= lp.noise_bound());
                    let inp = Inputs {
                        w_link: wl,
                        w_motor: wm,
                        external: w.at(k),
                    };
                    let (next, s) = lp.step(k, &rf, &st, &inp, &p, false).unwrap();
                    if !enc.contains(s.e) {
                        out.push(format!(
                            "J {j}, b {d}, {w:?}: e({k}) = {:e} outside {enc:?}",
                            s.e
                        ));
                        break;
                    }
                    st = next;
                }
            }
        }
    }
    out
}

#[test]
fn the_real_loop_lies_in_the_enclosures_while_they_hold() {
    mutation::set(Mutant::None);
    let (lp, b) = setup();
    let r = reach(&lp, &b, &Options::default()).unwrap();
    assert!(r.samples >= 20, "only {} samples enclosed", r.samples);
    let out = escapes(&lp, &b, &r);
    assert!(out.is_empty(), "{out:?}");
}

#[test]
fn products_without_their_rest_let_the_real_loop_escape() {
    let (lp, b) = setup();
    mutation::set(Mutant::AffineProductWithoutRest);
    let r = reach(&lp, &b, &Options::default());
    mutation::set(Mutant::None);
    let r = r.unwrap();
    let out = escapes(&lp, &b, &r);
    assert!(
        !out.is_empty(),
        "the dropped rest went unnoticed over {} samples",
        r.samples
    );
}

#[test]
fn the_limits_are_refused_not_exceeded() {
    let (lp, b) = setup();
    let r = reach(
        &lp,
        &b,
        &Options {
            limits: Limits {
                max_symbols: 500,
                max_entries: 1_000_000,
            },
            ..Options::default()
        },
    )
    .unwrap();
    match r.end {
        End::Stopped { reason, .. } => assert!(reason.contains("limit of 500"), "{reason}"),
        End::Completed => panic!("500 symbols cannot cover the run"),
    }
    let short = reach(
        &lp,
        &b,
        &Options {
            max_samples: 5,
            ..Options::default()
        },
    )
    .unwrap();
    assert_eq!((short.samples, short.e.len()), (5, 5));
}
