//! The deployed robot loop of `nsa_verification::deployed::robot_step`: its f64 instantiation
//! is the real robot loop bit for bit; the joint-2 counterexample is proved, and so is joint 2's
//! exit from its boundary layer from rest.

use std::path::{Path, PathBuf};

use nsa_experiment::Experiment;
use nsa_plant::PlantInputs;
use nsa_verification::deployed::plant::noise_counts;
use nsa_verification::deployed::robot_step::RobotLoop;

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn experiment() -> Experiment {
    Experiment::load(&models().join("robot-circle.toml")).expect("experiment file")
}

/// The robot's TSM from rest and from the 20 mrad offset on joint 2 (the limit cycle), with
/// and without the first-sample fault, 12 s: the f64 transcription against `Plant` +
/// `Controller` (every plant state entry and motor torque) and `Experiment::run`'s traces,
/// bit for bit.
#[test]
fn the_f64_robot_transcription_is_the_deployed_loop_bit_for_bit() {
    for (offset, fault) in [
        ([0.0; 3], false),
        ([0.0, 0.02, 0.0], false),
        ([0.0; 3], true),
    ] {
        let mut exp = experiment();
        exp.initial_offset = offset;
        exp.first_sample_fault = fault;
        let law = exp.law("tsm").unwrap();
        let lp = RobotLoop::new(&exp, &law).unwrap();
        let mut plant = exp.plant().unwrap();
        let mut ctrl = exp.controller(law).unwrap();
        let run = exp.run("tsm", law, true).unwrap();
        let tr = run.traces.unwrap();
        let mut st = lp.initial_state::<f64>(plant.state()).unwrap();
        for k in 0..lp.n_samples {
            let (t, r) = lp.reference_at(k).unwrap();
            let mut y = plant.encoders();
            if fault && k == 0 {
                y = nsa_experiment::first_sample_fault(&y);
            }
            let out = ctrl.sample(t, &y).unwrap();
            let w: [[f64; 2]; 3] = std::array::from_fn(|i| {
                let e = &lp.joints[i].encoder;
                [
                    noise_counts(e, 2 * i as u64 + 1, st.t_plant),
                    noise_counts(e, 2 * i as u64, st.t_plant),
                ]
            });
            let (next, s) = lp.step(k, &r, &st, &w, fault).unwrap();
            let at = format!("offset {offset:?}, fault {fault}, sample {k}");
            for i in 0..3 {
                assert_eq!(s.tau_m[i].to_bits(), out.motor_torque[i].to_bits(), "{at}");
                assert_eq!(s.tau_m[i].to_bits(), tr.tau_m[k][i].to_bits(), "{at}");
                assert_eq!(
                    s.e[i].to_bits(),
                    (tr.q_ref[k][i] - tr.q[k][i]).to_bits(),
                    "{at}"
                );
            }
            plant
                .advance(
                    exp.file.ts,
                    &PlantInputs {
                        motor_torque: out.motor_torque,
                        external: [0.0; 3],
                    },
                )
                .unwrap();
            let mut mine = vec![next.t_plant];
            mine.extend_from_slice(&next.x);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&mine), bits(plant.state()), "{at}: plant state");
            st = next;
        }
    }
}

/// Joint 2 from 20 mrad: the point enclosure (a noise sequence within the encoders' bound)
/// proves |e2| above the 5 mrad recovery band after the 0.5 s settling time, and the real
/// plant with the same sequence agrees.
#[test]
fn joint_2_from_20_mrad_is_a_proved_counterexample() {
    use nsa_verification::deployed::robot_proof::prove_offset;
    let exp = experiment();
    let law = exp.law("tsm").unwrap();
    let p = prove_offset(&exp, &law, 1, 0.02, 0.005, 0.5).unwrap();
    eprintln!("{p:?}");
    assert!(p.proved, "{p:?}");
    assert!(
        p.t.unwrap() >= 0.5 && p.e.unwrap().lo.abs() > 0.005,
        "{p:?}"
    );
    assert!(p.real_window_max > 0.03, "{p:?}");
}

/// Joint 2 from rest leaves its boundary layer |s2| <= delta2 after being in it: at the box's
/// corner (link masses x1.1, damping x0.5 on the experiment's mismatch) with mid-count readings
/// and joint 2's link reading one count low, the point enclosures prove s2 in the layer at one
/// sample and outside it at the next, and the real plant with the same sequence agrees.
#[test]
fn joint_2_leaves_its_boundary_layer_from_rest() {
    use nsa_verification::deployed::robot_layer::{prove_exit, LayerCandidate, KEEP};
    use nsa_verification::deployed::wave::Wave;
    let exp = experiment();
    let law = exp.law("tsm").unwrap();
    let c = LayerCandidate {
        mass_factor: 1.1,
        damping_factor: 0.5,
        link_bias: Wave::Constant { value: -1.0 },
    };
    let x = prove_exit(&exp, &law, 1, c, KEEP).unwrap();
    assert!(x.proved && x.consistent, "{x:?}");
    let (si, so) = (x.s_in.unwrap(), x.s.unwrap());
    assert!(si.mag() <= 0.05 && (so.lo > 0.05 || so.hi < -0.05), "{x:?}");
    assert!(x.max_noise <= x.noise_bound && x.t.unwrap() < 0.1, "{x:?}");
}
