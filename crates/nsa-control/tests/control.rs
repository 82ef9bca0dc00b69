//! Property tests of the control laws.

use nsa_control::estimator::VelocityEstimator;
use nsa_control::reference::{Reference, ReferenceSpec};
use nsa_control::tsm::{sig, ReachingLaw, TsmParams};
use nsa_control::tuner::{nelder_mead, tune_positive};
use nsa_control::{
    ControlError, ControlModel, Controller, ControllerConfig, ControllerState, EstimatorParams,
    InnerGains, OuterLaw, OuterLawSpec, PdGains,
};
use nsa_plant::{EncoderReadings, PlantParams};
use quickcheck::{quickcheck, TestResult};

fn tsm() -> TsmParams {
    TsmParams {
        alpha: 40.0,
        beta: 1.0,
        chi: 0.2,
        gamma: 1.5,
        alpha_t: 20.0,
        beta_t: 1.0,
        rho: 0.5,
        delta: 0.05,
    }
}

fn model_path(name: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models")
        .join(name)
}

#[test]
fn tsm_parameter_validation_names_the_parameter() {
    assert!(tsm().validate("tsm").is_ok());
    type Mutation = (&'static str, fn(&mut TsmParams));
    // The boundary 0 of every "> 0" (the mutation benchmark's missed `> with >=`).
    let cases: [Mutation; 13] = [
        ("alpha", |p| p.alpha = 0.0),
        ("beta", |p| p.beta = -1.0),
        ("beta", |p| p.beta = 0.0),
        ("beta_t", |p| p.beta_t = 0.0),
        ("chi", |p| p.chi = -0.0),
        ("chi", |p| p.chi = 0.0),
        ("gamma", |p| p.gamma = 1.0),
        ("gamma", |p| p.gamma = 2.0),
        ("alpha_t", |p| p.alpha_t = 0.0),
        ("beta_t", |p| p.beta_t = f64::NAN),
        ("rho", |p| p.rho = 1.0),
        ("rho", |p| p.rho = 0.0),
        ("delta", |p| p.delta = 0.0),
    ];
    for (name, f) in cases {
        let mut p = tsm();
        f(&mut p);
        match p.validate("tsm[0]") {
            Err(ControlError::InvalidParameter { name: n, .. }) => {
                assert_eq!(n, format!("tsm[0].{name}"))
            }
            other => panic!("{name}: expected InvalidParameter, got {other:?}"),
        }
    }
}

/// On an ideal double integrator θ̈_l = a (known exactly), apply the law with the exact state
/// and measure ṡ by finite differences: the corrected law must give ṡ = −α̃s − β̃ψ(s); the printed
/// Eq. (15) (its bracket used as the acceleration) must not.
#[test]
fn corrected_law_realises_reaching_law_printed_does_not() {
    let p = tsm();
    let h = 1e-5;
    let reference = |t: f64| {
        (
            0.5 * (2.0 * t).sin(),
            (2.0 * t).cos(),
            -2.0 * (2.0 * t).sin(),
        )
    };
    for (law, literal) in [
        (ReachingLaw::Saturated, false),
        (ReachingLaw::Power, false),
        (ReachingLaw::Saturated, true),
    ] {
        // State: link at rest away from the reference.
        let (mut th, mut w) = (0.2, 0.0);
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for k in 0..2000 {
            let t = k as f64 * h;
            let (r, rd, rdd) = reference(t);
            let (e, ed) = (r - th, rd - w);
            let s0 = p.surface(e, ed);
            let a = if literal {
                p.paper_literal_acceleration(e, ed, rdd)
            } else {
                rdd - p.required_error_acceleration(e, ed, law)
            };
            // Exact integration of θ̈ = a over h (a held).
            th += w * h + 0.5 * a * h * h;
            w += a * h;
            let (r1, rd1, _) = reference(t + h);
            let s1 = p.surface(r1 - th, rd1 - w);
            let sdot = (s1 - s0) / h;
            let want = if literal {
                p.reaching_rate(s0, ReachingLaw::Power)
            } else {
                p.reaching_rate(s0, law)
            };
            worst = worst.max((sdot - want).abs());
            scale = scale.max(want.abs());
        }
        if literal {
            assert!(
                worst > 0.5 * scale,
                "printed law unexpectedly follows the reaching law ({worst} vs {scale})"
            );
        } else {
            assert!(
                worst < 1e-2 * scale,
                "{law:?}: |s_dot - reaching| = {worst}, scale {scale}"
            );
        }
    }
}

fn prop_surface_gain_finite(ed: f64) -> TestResult {
    if !ed.is_finite() || ed.abs() > 1e6 {
        return TestResult::discard();
    }
    let p = tsm();
    let g = p.surface_gain(ed);
    let a = p.required_error_acceleration(0.1, ed, ReachingLaw::Saturated);
    TestResult::from_bool(g >= p.beta && g.is_finite() && a.is_finite())
}

fn prop_sig_odd(x: f64, p: u8) -> TestResult {
    if !x.is_finite() || x.abs() > 1e100 {
        return TestResult::discard();
    }
    let p = 0.1 + f64::from(p) / 64.0;
    TestResult::from_bool(sig(-x, p) == -sig(x, p) && sig(x, p) * x >= 0.0)
}

#[test]
fn tsm_terms_are_finite_and_sig_is_odd() {
    assert_eq!(tsm().surface_gain(0.0), 1.0);
    assert_eq!(sig(0.0, 0.5), 0.0);
    quickcheck(prop_surface_gain_finite as fn(f64) -> TestResult);
    quickcheck(prop_sig_odd as fn(f64, u8) -> TestResult);
}

#[test]
fn circle_reference_has_consistent_analytic_derivatives() {
    let params = PlantParams::load(&model_path("robot-3dof.toml")).expect("robot");
    let model = ControlModel::from_params(&params).expect("model");
    let kin = *model.kinematics().expect("kinematics");
    let spec = ReferenceSpec::CartesianCircle {
        centre: [0.42, 0.0, 0.36],
        radius: 0.05,
        period: 4.0,
        u: [1.0, 0.0, 0.0],
        v: [0.0, 1.0, 0.0],
        start_angle: 0.3,
        ramp_time: 1.0,
    };
    let r = Reference::new(&spec, 3, Some(&kin)).expect("reference");
    let h = 1e-5;
    for t in [0.0, 0.3, 0.7, 1.0, 1.5, 3.2, 7.9] {
        let a = r.sample(t).expect("sample");
        let p = a.p.expect("cartesian");
        let fk = kin.forward(&a.q);
        for i in 0..3 {
            assert!((fk[i] - p[i]).abs() < 1e-12);
        }
        let tm = if t == 0.0 { t } else { t - h };
        let (lo, hi) = (r.sample(tm).expect("s"), r.sample(t + h).expect("s"));
        let dt = t + h - tm;
        for i in 0..3 {
            assert!(
                ((hi.q[i] - lo.q[i]) / dt - a.qd[i]).abs() < 1e-4,
                "qd[{i}] at {t}"
            );
            assert!(
                ((hi.qd[i] - lo.qd[i]) / dt - a.qdd[i]).abs() < 2e-3,
                "qdd[{i}] at {t}"
            );
        }
    }
    // Smooth start: at rest at t = 0.
    let a0 = r.sample(0.0).expect("s");
    assert!(a0.qd.iter().all(|v| v.abs() < 1e-15));
    // Unreachable circle is rejected.
    let far = ReferenceSpec::CartesianCircle {
        centre: [1.5, 0.0, 0.3],
        radius: 0.05,
        period: 4.0,
        u: [1.0, 0.0, 0.0],
        v: [0.0, 1.0, 0.0],
        start_angle: 0.0,
        ramp_time: 0.0,
    };
    assert!(Reference::new(&far, 3, Some(&kin)).is_err());
}

#[test]
fn estimator_converges_to_ramp_velocity() {
    let mut e = VelocityEstimator::default();
    let lam = nsa_control::estimator::smoothing(25.0, 1e-3);
    for k in 0..500 {
        e = e.update(0.7 * k as f64 * 1e-3, 1e-3, lam);
    }
    assert!((e.vel - 0.7).abs() < 1e-9);
    assert!(e.acc.abs() < 1e-6);
}

fn single_joint_controller(law: OuterLaw) -> Controller {
    let params = PlantParams::load(&model_path("nsa-joint.toml")).expect("joint");
    let model = ControlModel::from_params(&params).expect("model");
    let reference = Reference::new(
        &ReferenceSpec::JointSine {
            amplitude: vec![0.5],
            omega: vec![2.0],
            phase: vec![],
            offset: vec![],
        },
        1,
        None,
    )
    .expect("reference");
    Controller::new(
        ControllerConfig {
            ts: 1e-3,
            law,
            inner: InnerGains {
                bandwidth: 150.0,
                damping_ratio: 0.9,
                deflection_rate_cutoff_hz: 5.0,
            },
            estimator: EstimatorParams {
                link_cutoff_hz: 25.0,
                motor_cutoff_hz: 150.0,
            },
        },
        model,
        reference,
    )
    .expect("controller")
}

#[test]
fn compute_is_pure_commit_advances_and_state_round_trips() {
    let law = OuterLaw::from_spec(
        &OuterLawSpec::Tsm {
            joints: vec![tsm()],
            mode: Default::default(),
            reaching: Default::default(),
        },
        1,
    )
    .expect("law");
    let mut c = single_joint_controller(law);
    let mut y = EncoderReadings {
        n_joints: 1,
        ..Default::default()
    };
    for k in 0..20 {
        y.link[0] = 1e-4 * k as f64;
        y.motor[0] = 0.03 * k as f64;
        let t = k as f64 * 1e-3;
        let (o1, s1) = c.compute(t, &y).expect("compute");
        let (o2, s2) = c.compute(t, &y).expect("compute");
        assert_eq!(o1, o2);
        assert_eq!(s1, s2);
        assert_ne!(*c.state(), s1, "compute must not commit");
        c.commit(s1);
        assert_eq!(*c.state(), s1);
        assert!(o1.motor_torque[0].abs() <= 0.3 + 1e-15);
    }
    let flat = c.state().to_vec();
    let back = ControllerState::from_slice(&flat).expect("from_slice");
    assert_eq!(back, *c.state());
    assert!(ControllerState::from_slice(&flat[1..]).is_err());
    y.link[0] = f64::NAN;
    assert!(c.compute(0.02, &y).is_err());
    let bad = EncoderReadings {
        n_joints: 3,
        ..Default::default()
    };
    assert!(c.compute(0.02, &bad).is_err());
    // PD validation.
    assert!(OuterLaw::from_spec(
        &OuterLawSpec::Pd {
            joints: vec![PdGains { kp: -1.0, kd: 0.0 }]
        },
        1
    )
    .is_err());
    assert!(OuterLaw::from_spec(&OuterLawSpec::Pd { joints: vec![] }, 1).is_err());
}

#[test]
fn nelder_mead_and_grid_tuner_find_minima() {
    let rosen = |x: &[f64]| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2);
    let r = nelder_mead(rosen, &[-1.2, 1.0], &[0.5, 0.5], 2000, 1e-14);
    assert!(
        (r.best[0] - 1.0).abs() < 1e-3 && (r.best[1] - 1.0).abs() < 1e-3,
        "{:?}",
        r.best
    );
    // Positive parameters, minimum at (3, 0.2).
    let f = |x: &[f64]| (x[0].ln() - 3f64.ln()).powi(2) + (x[1].ln() - 0.2f64.ln()).powi(2);
    let t = tune_positive(f, &[vec![1.0, 10.0, 100.0], vec![0.01, 0.1, 1.0]], 500);
    assert!(
        (t.best[0] - 3.0).abs() < 1e-2 && (t.best[1] - 0.2).abs() < 1e-3,
        "{:?}",
        t.best
    );
}

/// `pd-paper` is τ_m = K_p e + K_d ė on the link encoder, saturated, with no inner loop (the
/// motor encoder is ignored) and no gravity term; `pd` still reads as `pd-cascade`.
#[test]
fn pd_paper_commands_the_motor_torque_directly_and_pd_is_an_alias_of_pd_cascade() {
    let g = PdGains { kp: 2.0, kd: 0.1 };
    let paper = OuterLaw::from_spec(&OuterLawSpec::PdPaper { joints: vec![g] }, 1).expect("law");
    assert_eq!(paper.name(), "pd-paper");
    let cascade = OuterLaw::from_spec(&OuterLawSpec::Pd { joints: vec![g] }, 1).expect("law");
    assert_eq!(cascade.name(), "pd-cascade");
    let mut c = single_joint_controller(paper);
    let mut y = EncoderReadings {
        n_joints: 1,
        ..Default::default()
    };
    // First sample: velocity estimate 0, e = r(0) - y = 0 - 0.01, ė = ṙ(0) - 0 = 1 rad/s.
    y.link[0] = 0.01;
    y.motor[0] = 123.0; // ignored by pd-paper
    let o = c.sample(0.0, &y).expect("sample");
    assert_eq!(o.motor_torque[0], 2.0 * -0.01 + 0.1 * 1.0);
    assert_eq!(o.diagnostics.tau_k_star[0], 0.0);
    // The motor reading changes nothing.
    let (o1, _) = c.compute(1e-3, &y).expect("compute");
    y.motor[0] = -7.0;
    let (o2, _) = c.compute(1e-3, &y).expect("compute");
    assert_eq!(o1.motor_torque, o2.motor_torque);
    // Saturation at the model's torque limit.
    y.link[0] = -10.0;
    let (o3, _) = c.compute(1e-3, &y).expect("compute");
    assert!(o3.diagnostics.saturated[0]);
    assert!(o3.motor_torque[0].abs() < o3.diagnostics.tau_m_unsaturated[0].abs());
    // The cascade with the same gains goes through the inner loop: it reads the motor encoder.
    let mut cc = single_joint_controller(cascade);
    y.link[0] = 0.01;
    let (a0, _) = cc.compute(0.0, &y).expect("compute");
    // The motor at the angle the inner loop asks for: unsaturated.
    y.motor[0] = (y.link[0] + a0.diagnostics.phi_star[0]) / cc.model().drives[0].drive_factor;
    let (a, _) = cc.compute(0.0, &y).expect("compute");
    assert!(!a.diagnostics.saturated[0]);
    y.motor[0] += 1e-4;
    let (b, _) = cc.compute(0.0, &y).expect("compute");
    assert_ne!(a.motor_torque, b.motor_torque);
    cc.sample(0.0, &y).expect("sample");
    // Experiment-file spelling: "pd" and "pd-cascade" are the same law, "pd-paper" its own.
    #[derive(serde::Deserialize)]
    struct Entry {
        #[serde(flatten)]
        law: OuterLawSpec,
    }
    let parse = |law: &str| -> OuterLawSpec {
        toml::from_str::<Entry>(&format!(
            "law = \"{law}\"\njoints = [{{ kp = 2.0, kd = 0.1 }}]"
        ))
        .expect("law")
        .law
    };
    assert_eq!(parse("pd"), OuterLawSpec::Pd { joints: vec![g] });
    assert_eq!(parse("pd-cascade"), OuterLawSpec::Pd { joints: vec![g] });
    assert_eq!(parse("pd-paper"), OuterLawSpec::PdPaper { joints: vec![g] });
    assert!(OuterLaw::from_spec(&OuterLawSpec::PdPaper { joints: vec![] }, 1).is_err());
}

/// The link estimator does not differentiate an implausible jump: it restarts from the new
/// reading with its velocity kept; a plausible step is differentiated as before.
#[test]
fn guarded_estimator_restarts_on_an_implausible_jump() {
    use nsa_control::estimator::MAX_LINK_RATE;
    let (ts, lam) = (1e-3, 0.145);
    let max = MAX_LINK_RATE * ts;
    let e0 = VelocityEstimator::default().update_guarded(0.0, ts, lam, max);
    assert!(e0.initialised);
    // The wrong first sample 0, then the true q0 = 0.126: no velocity spike.
    let e1 = e0.update_guarded(0.126, ts, lam, max);
    assert_eq!(e1.vel, 0.0);
    assert_eq!(e1.prev, 0.126);
    // A plausible motion is differentiated exactly as by `update`.
    let e2 = e1.update_guarded(0.126 + 0.5 * max, ts, lam, max);
    assert_eq!(e2, e1.update(0.126 + 0.5 * max, ts, lam));
    assert!(e2.vel > 0.0);
    // A later glitch keeps the velocity estimate.
    let e3 = e2.update_guarded(5.0, ts, lam, max);
    assert_eq!((e3.vel, e3.acc, e3.prev), (e2.vel, e2.acc, 5.0));
}

/// Eq. (13), (14), (16) against hand values (the mutation benchmark's missed `sat -> -1.0`).
#[test]
fn saturated_and_power_reaching_laws_match_hand_values() {
    use nsa_control::tsm::sat;
    assert_eq!(
        [sat(0.5), sat(2.0), sat(-3.0), sat(0.0)],
        [0.5, 1.0, -1.0, 0.0]
    );
    let p = TsmParams {
        alpha: 2.0,
        beta: 1.0,
        chi: 0.5,
        gamma: 1.5,
        alpha_t: 4.0,
        beta_t: 2.0,
        rho: 0.5,
        delta: 0.5,
    };
    // e = 0.25, ė = 1: s = 0.5 + 1 + 0.5 = 2, G = 1 + 0.75 = 1.75.
    assert_eq!(p.surface(0.25, 1.0), 2.0);
    assert_eq!(p.surface(-0.25, -1.0), -2.0);
    assert_eq!(p.surface_gain(1.0), 1.75);
    assert_eq!(p.surface_gain(-4.0), 2.5);
    // Saturated: ψ(2) = sat(4) = 1, ψ(0.125) = 0.25; power: ψ(4) = 2.
    assert_eq!(p.psi(2.0, ReachingLaw::Saturated), 1.0);
    assert_eq!(p.psi(-2.0, ReachingLaw::Saturated), -1.0);
    assert_eq!(p.psi(0.125, ReachingLaw::Saturated), 0.25);
    assert_eq!(p.psi(4.0, ReachingLaw::Power), 2.0);
    assert_eq!(p.psi(-4.0, ReachingLaw::Power), -2.0);
    assert_eq!(p.reaching_rate(2.0, ReachingLaw::Saturated), -10.0);
    assert_eq!(p.reaching_rate(4.0, ReachingLaw::Power), -20.0);
    // ë* = (−10 − 2·1)/1.75.
    assert_eq!(
        p.required_error_acceleration(0.25, 1.0, ReachingLaw::Saturated),
        -12.0 / 1.75
    );
    // Printed bracket: −4·2 − 2·√2 + 3 − 2·1/1.75.
    let want = -8.0 - 2.0 * 2f64.sqrt() + 3.0 - 2.0 / 1.75;
    assert!((p.paper_literal_acceleration(0.25, 1.0, 3.0) - want).abs() < 1e-14);
}
