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

use nsa_verification::deployed::reach::Options;
use nsa_verification::deployed::refute::{prove, Case, Wave};
use nsa_verification::deployed::rows::{analyse, single_joint_rows, Settings, Verdict};

/// Both rows are decided the same on one and on two threads (the JSON without the wall
/// times is equal). Neither is certified: every reachability attempt stops (the torque per
/// link count is proved at least half of τ_max) while the real plant over the box stays
/// within 2 mrad and never diverges. Both are refuted against the theory's band: the
/// deployed loop leaves the reduced-loop certificate's |s| ≤ S_t after entering it, proved
/// by point enclosures and confirmed by the real plant.
#[test]
fn the_single_joint_rows_leave_the_theorys_band() {
    let exp = experiment();
    for row in single_joint_rows() {
        let one = analyse(&exp, &row, &Settings::default()).unwrap();
        let two = analyse(
            &exp,
            &row,
            &Settings {
                threads: 2,
                ..Settings::default()
            },
        )
        .unwrap();
        assert_eq!(
            serde_json::to_string(&one).unwrap(),
            serde_json::to_string(&two).unwrap(),
            "{}: thread count changed the result",
            row.name
        );
        let Verdict::TheoryRefuted { promise, exit } = &one.verdict else {
            panic!("{}: {:?}", row.name, one.verdict);
        };
        let (si, so) = (exit.s_in.unwrap(), exit.s_out.unwrap());
        assert!(exit.proved && exit.consistent, "{exit:?}");
        assert!(si.mag() <= promise.band, "{exit:?}");
        assert!(so.lo > promise.band || so.hi < -promise.band, "{exit:?}");
        assert!(exit.k_out > exit.k_in && exit.max_noise <= exit.noise_bound);
        let c = exit.candidate;
        assert!(exit.shared_inertia.contains(c.inertia) && exit.shared_damping.contains(c.damping));
        assert!(c.disturbance.bound() <= row.disturbance);
        assert_eq!(promise.certified, row.law == "tsm", "{promise:?}");
        assert!(
            one.count_gain.link.mag() >= 0.5 * one.count_gain.torque_limit
                && one.count_gain.link.width() < 1e-9,
            "{:?}",
            one.count_gain
        );
        assert!(one.simulated.failed.is_empty());
        assert!(one.simulated.worst.band < 2e-3, "{:?}", one.simulated.worst);
        assert!(one.simulated.saturated_cases > 0);
        assert_eq!(one.attempts.len(), Settings::default().attempts.len());
        assert!(one
            .attempts
            .iter()
            .all(|a| a.end != nsa_verification::deployed::reach::End::Completed));
        assert!(one
            .probes
            .iter()
            .all(|p| p.end != nsa_verification::deployed::reach::End::Completed));
    }
}

/// The point run proves a violation where the loop really is outside the claimed band (the
/// start transient, |e(0.1 s)| ≈ 62 mrad) and proves nothing where it is inside.
#[test]
fn the_point_run_proves_a_violation_only_where_there_is_one() {
    let exp = experiment();
    let law = exp.law("tsm").unwrap();
    let lp = SingleJoint::new(&exp, &law).unwrap();
    let case = Case {
        inertia: lp.inertia,
        damping: lp.link_damping,
        seed: 1,
        disturbance: Wave::Constant { value: 0.0 },
        offset: 0.0,
        fault: false,
    };
    let opt = Options::default();
    let hit = prove(&exp, &law, &case, 100, 0.05, &opt).unwrap();
    let e = hit.e.expect("the point run reaches 0.1 s");
    // Tight to a few 1e-8 rad (rounding grown through the law's √|ė| near ė = 0), far below the margin.
    assert!(hit.proved && e.lo > 0.05 && e.width() < 1e-6, "{hit:?}");
    let miss = prove(&exp, &law, &case, 100, 0.07, &opt).unwrap();
    assert!(!miss.proved && miss.e.unwrap().hi < 0.07, "{miss:?}");
}
