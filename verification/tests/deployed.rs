//! The deployed-loop analysis of `nsa_verification::deployed`: the transcription is the real
//! loop bit for bit, and the verdicts.

use std::path::{Path, PathBuf};

use nsa_experiment::Experiment;
use nsa_plant::PlantInputs;
use nsa_verification::deployed::single_joint::{Inputs, Params, SingleJoint};

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn experiment() -> Experiment {
    Experiment::load(&models().join("single-joint-sine.toml")).expect("experiment file")
}

/// Both shipped single-joint TSM laws for the experiment's 12 s: the f64 transcription against
/// `Plant` + `Controller` (every plant and controller state entry, the motor torque) and
/// against `Experiment::run`'s traces (θ_l, e, s, τ_m), bit for bit; with and without the
/// first-sample fault.
#[test]
fn the_f64_transcription_is_the_deployed_loop_bit_for_bit() {
    for fault in [false, true] {
        let mut exp = experiment();
        exp.first_sample_fault = fault;
        for name in ["tsm", "tsm-optimised"] {
            let law = exp.law(name).unwrap();
            let lp = SingleJoint::new(&exp, &law).unwrap();
            let mut plant = exp.plant().unwrap();
            let mut ctrl = exp.controller(law).unwrap();
            let run = exp.run(name, law, true).unwrap();
            assert!(
                run.metrics.failure.is_none(),
                "{name}: {:?}",
                run.metrics.failure
            );
            let tr = run.traces.unwrap();
            assert_eq!(tr.t.len(), lp.n_samples);
            let q0 = exp.initial_position().unwrap()[0];
            let mut st = lp.initial_state(q0);
            let p = Params {
                inertia: lp.inertia,
                link_damping: lp.link_damping,
            };
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            for k in 0..lp.n_samples {
                let (t, r) = lp.reference_at(k).unwrap();
                let mut y = plant.encoders();
                if fault && k == 0 {
                    y = nsa_experiment::first_sample_fault(&y);
                }
                let out = ctrl.sample(t, &y).unwrap();
                let (w_link, w_motor) = lp.noise(st.t_plant);
                let inp = Inputs {
                    w_link,
                    w_motor,
                    external: exp.disturbance(t)[0],
                };
                let (next, s) = lp.step(k, &r, &st, &inp, &p, fault).unwrap();
                let at = format!("{name}, fault {fault}, sample {k}");
                assert_eq!(s.tau_m.to_bits(), out.motor_torque[0].to_bits(), "{at}");
                assert_eq!(s.tau_m.to_bits(), tr.tau_m[k][0].to_bits(), "{at}");
                assert_eq!(st.x[2].to_bits(), tr.q[k][0].to_bits(), "{at}");
                assert_eq!(s.e_measured.to_bits(), tr.e[k][0].to_bits(), "{at}");
                assert_eq!(s.s.to_bits(), tr.s[k][0].to_bits(), "{at}");
                assert_eq!(
                    s.e.to_bits(),
                    (tr.q_ref[k][0] - tr.q[k][0]).to_bits(),
                    "{at}"
                );
                let inputs = PlantInputs {
                    motor_torque: out.motor_torque,
                    external: exp.disturbance(t),
                };
                plant.advance(exp.file.ts, &inputs).unwrap();
                let mut mine = vec![next.t_plant];
                mine.extend_from_slice(&next.x);
                assert_eq!(bits(&mine), bits(plant.state()), "{at}: plant state");
                assert_eq!(
                    bits(&SingleJoint::controller_state(&next).to_vec()),
                    bits(&ctrl.state().to_vec()),
                    "{at}: controller state"
                );
                st = next;
            }
        }
    }
}
