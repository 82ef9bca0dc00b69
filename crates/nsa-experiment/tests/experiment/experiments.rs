//! Closed-loop tests of the monolithic experiments (release mode: each run is ~40 ms).

use std::path::PathBuf;

use nsa_control::OuterLaw;
use nsa_experiment::{Experiment, ExperimentError};
use nsa_plant::PlantInputs;

fn model(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models")
        .join(name)
}

#[test]
fn single_joint_tsm_tracks_the_sine() {
    let exp = Experiment::load(&model("single-joint-sine.toml")).expect("load");
    let m = exp
        .run("tsm", exp.law("tsm").expect("law"), false)
        .expect("run")
        .metrics;
    assert!(m.failure.is_none(), "{:?}", m.failure);
    // A broken controller (wrong sign, no feedback, open loop) leaves errors of ~0.1-0.5 rad.
    assert!(
        m.max_abs_error[0] < 3e-3,
        "max |e| = {}",
        m.max_abs_error[0]
    );
    assert!(m.rms_error[0] < 1.5e-3, "rms e = {}", m.rms_error[0]);
    // Samples t_k = k Ts, k = 0..12000: the window [2, 12] holds k = 2000..11999.
    assert_eq!(m.window_samples, 10_000);
    let pd = exp
        .run("pd-cascade", exp.law("pd-cascade").expect("law"), false)
        .expect("run")
        .metrics;
    assert!(pd.failure.is_none());
    assert!(pd.max_abs_error[0] < 5e-3);
}

#[test]
fn paper_literal_law_fails_cleanly() {
    for file in ["single-joint-sine.toml", "robot-circle.toml"] {
        let exp = Experiment::load(&model(file)).expect("load");
        let law = exp.law("tsm-paper-literal").expect("law");
        assert_eq!(law.name(), "tsm-paper-literal");
        let m = exp
            .run("tsm-paper-literal", law, false)
            .expect("run returns metrics")
            .metrics;
        assert!(
            m.failure.is_some(),
            "{file}: the printed Eq. (15) unexpectedly worked"
        );
        assert!(m.max_abs_error.iter().any(|e| *e > 0.1));
    }
}

#[test]
fn robot_circle_tsm_tracks_and_metrics_are_consistent() {
    let exp = Experiment::load(&model("robot-circle.toml")).expect("load");
    let r = exp
        .run("tsm", exp.law("tsm").expect("law"), true)
        .expect("run");
    let m = &r.metrics;
    assert!(m.failure.is_none(), "{:?}", m.failure);
    let rmse = m.cartesian_rmse_mm.expect("robot has Cartesian RMSE");
    assert!(rmse < 3.0, "Cartesian RMSE {rmse} mm");
    assert_eq!(m.error_units, vec!["rad", "rad", "m"]);
    // Recompute the RMSE from the traces: Eq. (35) with the square.
    let tr = r.traces.expect("traces");
    let (a, b) = (m.steady_state_window_s[0], m.steady_state_window_s[1]);
    let mut sum = 0.0;
    let mut n = 0usize;
    for k in 0..tr.t.len() {
        if tr.t[k] >= a - 1e-12 && tr.t[k] <= b + 1e-12 {
            sum += (0..3)
                .map(|j| (tr.p[k][j] - tr.p_ref[k][j]).powi(2))
                .sum::<f64>();
            n += 1;
        }
    }
    assert!(((sum / n as f64).sqrt() * 1e3 - rmse).abs() < 1e-9);
    // Sample times are t0 + k Ts exactly.
    assert!(tr.t.iter().enumerate().all(|(k, t)| *t == k as f64 * 1e-3));
}

#[test]
fn runs_are_deterministic_and_mid_run_restore_is_bitwise_exact() {
    let exp = Experiment::load(&model("robot-circle.toml")).expect("load");
    let law: OuterLaw = exp.law("tsm").expect("law");
    let a = exp
        .run("tsm", law, true)
        .expect("run")
        .traces
        .expect("traces");
    let b = exp
        .run("tsm", law, true)
        .expect("run")
        .traces
        .expect("traces");
    assert_eq!(a, b);
    // Manual loop with a snapshot at k = 3000, restored into fresh objects.
    let ts = exp.file.ts;
    let mut plant = exp.plant().expect("plant");
    let mut ctrl = exp.controller(law).expect("controller");
    let step = |plant: &mut nsa_plant::Plant, ctrl: &mut nsa_control::Controller, k: usize| {
        let t = k as f64 * ts;
        let u = ctrl.sample(t, &plant.encoders()).expect("sample");
        plant
            .advance(
                ts,
                &PlantInputs {
                    motor_torque: u.motor_torque,
                    external: exp.disturbance(t),
                },
            )
            .expect("advance");
    };
    for k in 0..3000 {
        step(&mut plant, &mut ctrl, k);
    }
    let ps = plant.state().to_vec();
    let cs = ctrl.state().to_vec();
    for k in 3000..4000 {
        step(&mut plant, &mut ctrl, k);
    }
    let mut plant2 = exp.plant().expect("plant");
    let mut ctrl2 = exp.controller(law).expect("controller");
    plant2.set_state(&ps).expect("restore plant");
    ctrl2.set_state(nsa_control::ControllerState::from_slice(&cs).expect("restore controller"));
    for k in 3000..4000 {
        step(&mut plant2, &mut ctrl2, k);
    }
    assert_eq!(
        plant
            .state()
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>(),
        plant2
            .state()
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
    );
    assert_eq!(ctrl.state(), ctrl2.state());
    // The manual loop is the library loop: same link positions at k = 4000.
    for j in 0..3 {
        assert_eq!(plant.outputs().joints[j].link_position, a.q[4000][j]);
    }
}

#[test]
fn invalid_experiments_are_typed_errors() {
    let text = std::fs::read_to_string(model("single-joint-sine.toml")).expect("read");
    let bad = text.replace(
        "steady_state_window = [2.0, 12.0]",
        "steady_state_window = [2.0, 20.0]",
    );
    let file: nsa_experiment::ExperimentFile = toml::from_str(&bad).expect("parses");
    let nominal = nsa_plant::PlantParams::load(&model("nsa-joint.toml")).expect("plant");
    match Experiment::from_parts(file, model("x.toml"), nominal) {
        Err(ExperimentError::Invalid { name, .. }) => assert_eq!(name, "steady_state_window"),
        other => panic!("expected Invalid, got {other:?}"),
    }
    let bad_gamma = text.replacen("gamma = 1.5", "gamma = 2.5", 1);
    let file: nsa_experiment::ExperimentFile = toml::from_str(&bad_gamma).expect("parses");
    let nominal = nsa_plant::PlantParams::load(&model("nsa-joint.toml")).expect("plant");
    assert!(matches!(
        Experiment::from_parts(file, model("x.toml"), nominal),
        Err(ExperimentError::Control(_))
    ));
    assert!(Experiment::load(&model("does-not-exist.toml")).is_err());
}

/// A bad plant parameter is reported with the value written in the plant file, not with the
/// value after the mismatch factor (-0.01 written, -0.011 = -0.01 × 1.10 once reported).
#[test]
fn plant_errors_name_the_value_as_written() {
    let text = std::fs::read_to_string(model("single-joint-sine.toml")).expect("read");
    let file: nsa_experiment::ExperimentFile = toml::from_str(&text).expect("parses");
    let plant = std::fs::read_to_string(model("nsa-joint.toml")).expect("read");
    let bad = plant.replacen("link_inertia = 0.05", "link_inertia = -0.01", 1);
    assert_ne!(bad, plant);
    let nominal = nsa_plant::PlantParams::from_toml_str(&bad, "nsa-joint.toml").expect("parses");
    let err = Experiment::from_parts(file.clone(), model("x.toml"), nominal)
        .expect_err("a negative inertia is refused")
        .to_string();
    assert!(
        err.contains("link_inertia") && err.contains("-0.01"),
        "{err}"
    );
    assert!(!err.contains("-0.011"), "{err}");
    // A bad factor is named as the factor.
    let bad_factor = text.replacen("link_inertia = 1.10", "link_inertia = -1.0", 1);
    let file: nsa_experiment::ExperimentFile = toml::from_str(&bad_factor).expect("parses");
    let nominal = nsa_plant::PlantParams::load(&model("nsa-joint.toml")).expect("plant");
    let err = Experiment::from_parts(file, model("x.toml"), nominal)
        .expect_err("a negative factor is refused")
        .to_string();
    assert!(err.contains("mismatch.link_inertia"), "{err}");
}

#[test]
fn json_report_has_the_documented_shape() {
    let exp = Experiment::load(&model("single-joint-sine.toml")).expect("load");
    let runs = exp.run_all().expect("runs");
    let v = nsa_experiment::report_json(&exp, &runs);
    assert_eq!(v["experiment"], "single-joint-sine");
    let r0 = &v["runs"][0];
    for key in [
        "controller",
        "steady_state_window_s",
        "max_abs_error",
        "rms_error",
        "error_units",
        "cartesian_rmse_mm",
        "max_abs_actuation",
        "saturation_fraction",
        "torque_hf_rms",
    ] {
        assert!(r0.get(key).is_some(), "missing {key}");
    }
    // The chattering index is there and sees the quantisation chatter of the inner loop.
    assert!(r0["torque_hf_rms"][0].as_f64().is_some_and(|x| x > 0.0));
    assert!(r0["cartesian_rmse_mm"].is_null());
}

#[test]
fn damping_from_overshoot_is_the_second_order_relation() {
    use nsa_experiment::tune::damping_from_overshoot;
    // ζ = 0.5 overshoots by exp(-π ζ / sqrt(1 - ζ²)) = 16.30 %.
    let m = (-std::f64::consts::PI * 0.5 / (1.0f64 - 0.25).sqrt()).exp();
    assert!((damping_from_overshoot(m) - 0.5).abs() < 1e-12);
    assert_eq!(damping_from_overshoot(0.0), 1.0);
    assert_eq!(damping_from_overshoot(1.5), 0.0);
}

/// The common tuning cost: tracking RMS × saturation penalty × overshoot penalty, the same
/// formula for every law; a lightly damped PD pays the overshoot penalty, a well damped one not.
#[test]
fn one_tuning_cost_for_every_law_with_a_damping_penalty() {
    use nsa_control::{OuterLawSpec, PdGains};
    use nsa_experiment::tune::{step_probe, tuning_cost, tuning_spec, OVERSHOOT_WEIGHT};
    let exp = Experiment::load(&model("single-joint-sine.toml")).expect("experiment");
    let tuning = tuning_spec(&exp);
    let mut seen_penalty = false;
    for name in ["tsm", "pd-cascade", "pd-paper", "tsm-optimised"] {
        let spec = &exp
            .file
            .controllers
            .iter()
            .find(|c| c.name == name)
            .expect("controller")
            .law;
        let with = tuning_cost(&exp, name, spec, &tuning, true).expect("cost");
        let without = tuning_cost(&exp, name, spec, &tuning, false).expect("cost");
        let m = &with.metrics;
        let sat = m.saturation_fraction[0];
        let want = m.rms_error[0] * (1.0 + 20.0 * (sat - tuning.allowed_saturation).max(0.0));
        assert_eq!(without.cost, want, "{name}");
        let probe = with.probe.expect("probe");
        assert_eq!(
            probe,
            step_probe(&exp, exp.law(name).expect("law")).expect("probe")
        );
        let over = probe.overshoot[0];
        let factor = 1.0 + OVERSHOOT_WEIGHT * (over - tuning.allowed_overshoot).max(0.0);
        assert_eq!(with.cost, without.cost * factor, "{name}");
        seen_penalty |= factor > 1.0;
    }
    assert!(
        !seen_penalty,
        "the stored laws are tuned within the allowed overshoot"
    );
    // The cascade PD with a tenth of its damping gain rings: the probe sees it and the cost
    // pays for it.
    let light = OuterLawSpec::Pd {
        joints: vec![PdGains {
            kp: 80.63317046849218,
            kd: 0.3,
        }],
    };
    let with = tuning_cost(&exp, "light", &light, &tuning, true).expect("cost");
    let without = tuning_cost(&exp, "light", &light, &tuning, false).expect("cost");
    let p = with.probe.expect("probe");
    assert!(p.overshoot[0] > 0.4, "{p:?}");
    assert!(p.damping_ratio[0] < 0.3, "{p:?}");
    assert!(with.cost > 1.5 * without.cost);
}

/// A wrong first encoder sample (0 instead of q0, as a third-party master may hand the
/// controller) must not throw the 3-DOF TSM loop into a saturated limit cycle on joint 2 (an
/// estimator that differentiates it gives max |e2| = 6.0e-2 rad and 25 % of the window
/// saturated, for the whole run). The faulted runs end within a few percent of the normal ones.
#[test]
fn a_wrong_first_encoder_sample_does_not_start_a_limit_cycle() {
    let mut exp = Experiment::load(&model("robot-circle.toml")).expect("experiment");
    for name in ["tsm", "tsm-optimised", "pd-cascade", "pd-paper"] {
        let law = exp.law(name).expect("law");
        exp.file.first_sample_fault = false;
        let normal = exp.run(name, law, false).expect("run").metrics;
        exp.file.first_sample_fault = true;
        let faulted = exp.run(name, law, false).expect("run").metrics;
        assert!(faulted.failure.is_none(), "{name}: {:?}", faulted.failure);
        for i in 0..3 {
            assert!(
                faulted.max_abs_error[i] <= 1.2 * normal.max_abs_error[i],
                "{name} joint {}: max|e| {} with the fault, {} without",
                i + 1,
                faulted.max_abs_error[i],
                normal.max_abs_error[i]
            );
            assert!(
                faulted.saturation_fraction[i] <= normal.saturation_fraction[i] + 0.01,
                "{name} joint {}: saturated {} with the fault, {} without",
                i + 1,
                faulted.saturation_fraction[i],
                normal.saturation_fraction[i]
            );
        }
    }
    // The fault is injected: the first sample's command differs.
    let law = exp.law("tsm").expect("law");
    exp.file.first_sample_fault = true;
    let a = exp
        .run("tsm", law, true)
        .expect("run")
        .traces
        .expect("traces");
    exp.file.first_sample_fault = false;
    let b = exp
        .run("tsm", law, true)
        .expect("run")
        .traces
        .expect("traces");
    assert_ne!(a.tau_m[0], b.tau_m[0]);
    assert_eq!(a.tau_m[1..10].len(), 9);
}
