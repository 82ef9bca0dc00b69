//! The instrumented twin of the loop (`nsa_experiment::probe`) is the shipped loop when no
//! knob is turned: every applied motor torque, bit for bit, on the run the twin exists to
//! explain (the robot circle from a 20 mrad offset, whose joint 2 ends in a limit cycle).

use std::path::PathBuf;

use nsa_experiment::probe::{self, Knobs};
use nsa_experiment::Experiment;

fn model(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models")
        .join(name)
}

/// Fails with any term of the inner loop or the TSM written differently in the twin (a
/// reordered sum changes the last bits), a missing estimator guard (the fault case), or the
/// anti-windup range computed from the real instead of the nominal drive.
#[test]
fn the_twin_with_no_knob_turned_is_the_shipped_loop_bit_for_bit() {
    let mut exp = Experiment::load(&model("robot-circle.toml")).expect("load");
    exp.file.duration = 3.0;
    exp.file.steady_state_window = [1.0, 3.0];
    exp.initial_offset = [0.02, 0.02, 0.0];
    for fault in [false, true] {
        exp.first_sample_fault = fault;
        for name in ["tsm", "pd-cascade", "pd-paper"] {
            let law = exp.law(name).expect("law");
            let shipped = exp.run(name, law, true).expect("run");
            let tr = shipped.traces.expect("traces");
            let twin = probe::run(&exp, &law, &Knobs::default()).expect("probe");
            assert!(twin.failure.is_none(), "{name}: {:?}", twin.failure);
            assert_eq!(twin.t.len(), tr.t.len(), "{name}");
            for (k, s) in twin.samples.iter().enumerate() {
                assert_eq!(s.tau_m, tr.tau_m[k], "{name}, fault {fault}, sample {k}");
                assert_eq!(s.tau_k_star, tr.tau_k_star[k], "{name} sample {k}");
                assert_eq!(s.s, tr.s[k], "{name} sample {k}");
                assert_eq!(s.tau_k, tr.tau_k[k], "{name} sample {k}");
            }
        }
    }
}

/// The mechanism, each knob switched on at 6 s inside the established joint-2 cycle of the
/// 20 mrad case: the cycle needs the motor torque limit (20 % more torque ends it), the lag of
/// the link velocity estimate (the true velocity ends it), the φ* rate filter's lag (10 Hz
/// instead of 5 Hz ends it) and the NSA's nonlinear curve (linear springs end it); it does not
/// need the gravity-model error, the |ė|^(γ−1) term, or friction, hysteresis, quantisation and
/// the model errors all together (with all of those off it goes on: the four are sufficient).
/// Fails when a knob does not reach the loop (e.g. the plant not swapped at the switch time:
/// the torque limit stays 0.3 N·m) or acts from the start (the gravity row then settles).
#[test]
fn the_joint2_cycle_needs_the_torque_limit_the_estimator_lag_the_phi_filter_and_the_nsa_curve() {
    use nsa_experiment::mechanism::outcome;
    let mut exp = Experiment::load(&model("robot-circle.toml")).expect("load");
    exp.initial_offset = [0.02, 0.02, 0.0];
    let law = exp.law("tsm").expect("law");
    let k0 = Knobs {
        from_t: 6.0,
        ..Knobs::default()
    };
    let oscillates = |k: Knobs| {
        let tr = probe::run(&exp, &law, &k).expect("probe");
        let o = outcome(&tr, exp.file.steady_state_window, true);
        (o.oscillates(1), o.half_swing[1])
    };
    let cases = [
        ("shipped", k0, true),
        (
            "torque limit x1.2",
            Knobs {
                torque_limit: 1.2,
                ..k0
            },
            false,
        ),
        (
            "exact link velocity",
            Knobs {
                exact_link_velocity: true,
                ..k0
            },
            false,
        ),
        (
            "phi filter 10 Hz",
            Knobs {
                deflection_rate_cutoff_hz: Some(10.0),
                ..k0
            },
            false,
        ),
        (
            "linear springs",
            Knobs {
                linear_spring_plant: true,
                linear_spring_model: true,
                ..k0
            },
            false,
        ),
        (
            "exact gravity",
            Knobs {
                exact_gravity: true,
                ..k0
            },
            true,
        ),
        (
            "no gamma term",
            Knobs {
                no_gamma_gain: true,
                ..k0
            },
            true,
        ),
        (
            "only the core",
            Knobs {
                exact_positions: true,
                exact_gravity: true,
                exact_rigid_body: true,
                exact_spring: true,
                plant_no_hysteresis: true,
                plant_no_friction: true,
                ..k0
            },
            true,
        ),
    ];
    for (name, k, expected) in cases {
        let (got, swing) = oscillates(k);
        assert_eq!(got, expected, "{name}: half swing {swing}");
    }
}
