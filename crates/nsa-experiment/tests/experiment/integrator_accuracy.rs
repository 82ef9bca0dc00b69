//! The plant's integrator on the 3-DOF robot circle (TSM, 12 s at 1 ms) against a reference
//! integrated with a 10× finer step (RK4, 25 µs substeps), over the whole run.
//!
//! The measure is the open-loop replay: the reference run's motor torques, sample by sample,
//! into a plant with the integrator under test, and the largest |q − q_ref| of the link
//! positions over all 12 000 samples. (In the closed loop the differences are dominated by
//! encoder counts that flip one way or the other — about 10⁻⁵ rad for every integrator tried,
//! see `examples/integrator_accuracy.rs` — so the closed loop cannot rank integrators.)
//!
//! Whatever integrator `models/robot-3dof.toml` configures must be at least as accurate, joint
//! by joint, as today's RK4 with 4 substeps per 1 ms: a cheaper integrator is welcome only if
//! it passes this test. That the test can tell: RK4 with 2 substeps fails it.

use std::path::PathBuf;

use nsa_experiment::Experiment;
use nsa_plant::integrate::Integrator;
use nsa_plant::PlantInputs;

fn rk4(n: usize) -> Integrator {
    Integrator::Rk4 {
        max_substep: 1e-3 / n as f64,
    }
}

/// The robot circle's reference run (RK4 n = 40): times, motor torques, link positions.
fn reference(exp: &mut Experiment) -> nsa_experiment::Traces {
    exp.actual.set_integrator(rk4(40));
    let law = exp.law("tsm").expect("law");
    exp.run("tsm", law, true)
        .expect("run")
        .traces
        .expect("traces")
}

/// Largest |q − q_ref| per joint of the open-loop replay with `integrator`.
fn open_loop_error(
    exp: &Experiment,
    r: &nsa_experiment::Traces,
    integrator: Integrator,
) -> [f64; 3] {
    let mut exp = exp.clone();
    exp.actual.set_integrator(integrator);
    let mut plant = exp.plant().expect("plant");
    let mut worst = [0.0f64; 3];
    for (k, tau) in r.tau_m.iter().enumerate() {
        let o = plant.outputs();
        for (j, w) in worst.iter_mut().enumerate() {
            *w = w.max((o.joints[j].link_position - r.q[k][j]).abs());
        }
        let inputs = PlantInputs {
            motor_torque: *tau,
            external: exp.disturbance(r.t[k]),
        };
        plant.advance(exp.file.ts, &inputs).expect("advance");
    }
    worst
}

#[test]
fn configured_integrator_is_at_least_as_accurate_as_rk4_with_4_substeps() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut exp = Experiment::load(&root.join("models/robot-circle.toml")).expect("load");
    let configured = exp.actual.integrator();
    let r = reference(&mut exp);
    assert_eq!(r.q.len(), 12_000);
    let today = open_loop_error(&exp, &r, rk4(4));
    let new = open_loop_error(&exp, &r, configured);
    let half = open_loop_error(&exp, &r, rk4(2));
    for j in 0..3 {
        assert!(
            today[j] > 0.0 && today[j] < 1e-3,
            "joint {j}: RK4 n = 4 error {}",
            today[j]
        );
        assert!(
            new[j] <= today[j],
            "joint {}: the configured integrator {configured:?} has max |q - q_ref| = {:e}, \
             RK4 with 4 substeps {:e}",
            j + 1,
            new[j],
            today[j]
        );
    }
    // The comparison can fail: half the substeps is worse on every joint.
    for j in 0..3 {
        assert!(
            half[j] > today[j],
            "joint {j}: n = 2 {} vs n = 4 {}",
            half[j],
            today[j]
        );
    }
}

/// The event-locating RK4 (`Integrator::RK4_EVENTS`, one RK4 step per 1 ms between the
/// located reversals) against the same reference, on both experiments: in the open-loop replay
/// at least as accurate, joint by joint, as RK4 with 4 substeps, with fewer than 12 (robot)
/// and 6 (single joint) right-hand-side evaluations per step on average (9.8 and 4.2 measured,
/// 16 for RK4 n = 4). That the test can tell: the same integrator without the motor-friction
/// band (`band = 0`, only zero motor velocity located) is 9× less accurate on joint 1 of the
/// robot and fails it.
#[test]
fn event_integrator_is_at_least_as_accurate_as_rk4_with_4_substeps_and_cheaper() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    for (file, max_rhs) in [
        ("models/robot-circle.toml", 12.0),
        ("models/single-joint-sine.toml", 6.0),
    ] {
        let mut exp = Experiment::load(&root.join(file)).expect("load");
        let n = exp.n_joints();
        let r = reference(&mut exp);
        let today = open_loop_error(&exp, &r, rk4(4));
        let new = open_loop_error(&exp, &r, Integrator::RK4_EVENTS);
        for j in 0..n {
            assert!(
                new[j] <= today[j],
                "{file} joint {}: rk4-events {:e}, RK4 n = 4 {:e}",
                j + 1,
                new[j],
                today[j]
            );
        }
        let mut e = exp.clone();
        e.actual.set_integrator(Integrator::RK4_EVENTS);
        let mut plant = e.plant().expect("plant");
        let mut evaluations = 0;
        for (k, tau) in r.tau_m.iter().enumerate() {
            let inputs = PlantInputs {
                motor_torque: *tau,
                external: e.disturbance(r.t[k]),
            };
            evaluations += plant
                .advance_with_stats(e.file.ts, &inputs)
                .expect("advance")
                .evaluations;
        }
        let per_step = evaluations as f64 / r.tau_m.len() as f64;
        assert!(
            per_step < max_rhs,
            "{file}: {per_step} evaluations per step"
        );
    }
}
