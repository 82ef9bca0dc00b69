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

/// The single-joint model's drive with round numbers (f = 1/2, J_eq = 2, b_eq = 3, τ_max = 100)
/// and a linear spring k1 = 2, for hand values of the inner loop.
fn round_drive() -> nsa_control::model::DriveModel {
    use nsa_plant::joint::Coupling;
    let params = PlantParams::load(&model_path("nsa-joint.toml")).expect("joint");
    let mut dr = ControlModel::from_params(&params).expect("model").drives[0];
    dr.drive_factor = 0.5;
    dr.j_eq = 2.0;
    dr.b_eq = 3.0;
    dr.torque_limit = 100.0;
    match &mut dr.coupling {
        Coupling::Spring { spring, .. } => {
            spring.k1 = 2.0;
            spring.k3 = 0.0;
        }
        Coupling::Cable(_) => panic!("the single joint is an NSA"),
    }
    dr
}

/// Step 3 of the inner loop (module docs of `inner`) term by term against hand values, with the
/// anti-windup clamp of the position error on both sides, and the inner gains' validation.
#[test]
fn inner_loop_motor_torque_matches_hand_values() {
    use nsa_control::inner::{desired_deflection, motor_torque, JointSignals};
    let dr = round_drive();
    // Linear spring k1 = 2: φ* = τ_k*/2.
    assert_eq!(desired_deflection(&dr, 4.0), 2.0);
    assert_eq!(desired_deflection(&dr, -1.0), -0.5);
    // ω_m = 10, ζ = 1/2: K_p = J_eq ω_m² = 200, K_d = 2ζω_m J_eq = 20, e_max = τ_max/K_p = 1/2.
    let g = InnerGains {
        bandwidth: 10.0,
        damping_ratio: 0.5,
        deflection_rate_cutoff_hz: 5.0,
    };
    let y = |theta_r: f64| JointSignals {
        q: 0.125,
        qd: 0.25,
        theta_r,
        omega_r: 0.5,
        alpha_r: 7.0,
    };
    // θ_r* = (0.125 + 0.125)/0.5 = 0.5, θ̇_r* = (0.25 + 0.25)/0.5 = 1;
    // τ_m = f τ_k* + J_eq θ̈_ff/f + b_eq θ̇_r* + K_p (θ_r* − θ_r) + K_d (θ̇_r* − θ̇_r)
    //     = 0.5·4 + 2·0.5/0.5 + 3·1 + 200·0.125 + 20·0.5 = 2 + 2 + 3 + 25 + 10 = 42.
    let o = motor_torque(&dr, &g, &y(0.375), 4.0, 0.125, 0.25, 0.5);
    assert_eq!((o.tau_m, o.phi_star, o.theta_r_star), (42.0, 0.125, 0.5));
    // Position error clamped to ±e_max = ±0.5: 200·(±0.5) = ±100.
    let lo = motor_torque(&dr, &g, &y(-10.0), 4.0, 0.125, 0.25, 0.5);
    assert_eq!(lo.tau_m, 2.0 + 2.0 + 3.0 + 100.0 + 10.0);
    let hi = motor_torque(&dr, &g, &y(10.0), 4.0, 0.125, 0.25, 0.5);
    assert_eq!(hi.tau_m, 2.0 + 2.0 + 3.0 - 100.0 + 10.0);
    // Just inside the clamp: error 0.25 → 50.
    let mid = motor_torque(&dr, &g, &y(0.25), 4.0, 0.125, 0.25, 0.5);
    assert_eq!(mid.tau_m, 2.0 + 2.0 + 3.0 + 50.0 + 10.0);

    assert!(g.validate().is_ok());
    type Mutation = (&'static str, fn(&mut InnerGains));
    let cases: [Mutation; 4] = [
        ("inner.bandwidth", |g| g.bandwidth = 0.0),
        ("inner.damping_ratio", |g| g.damping_ratio = 0.0),
        ("inner.deflection_rate_cutoff_hz", |g| {
            g.deflection_rate_cutoff_hz = 0.0
        }),
        ("inner.damping_ratio", |g| g.damping_ratio = f64::NAN),
    ];
    for (name, f) in cases {
        let mut b = g;
        f(&mut b);
        match b.validate() {
            Err(ControlError::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{name}: {other:?}"),
        }
    }
}

/// The estimator's filter (module docs of `estimator`) against hand values: λ, one step of the
/// velocity and acceleration filters, the first sample, the guard's boundary, the validation.
#[test]
fn estimator_filters_match_hand_values() {
    use nsa_control::estimator::smoothing;
    // λ = 1 − exp(−2π f_c T_s); f_c T_s = 1/2: 1 − e^(−π), e^π = 23.140692632779269.
    let lam = smoothing(0.5, 1.0);
    assert!(
        (lam - (1.0 - 1.0 / 23.140_692_632_779_27)).abs() < 1e-15,
        "{lam}"
    );
    assert!((smoothing(25.0, 1e-3) - 0.145_364_000_846_766_6).abs() < 1e-15);
    let first = VelocityEstimator::default().update(1.5, 0.5, 0.5);
    assert_eq!(
        first,
        VelocityEstimator {
            initialised: true,
            prev: 1.5,
            vel: 0.0,
            acc: 0.0
        }
    );
    // prev 1, v 2, a 3; x = 1.5, T_s = 1/2, λ = 1/2: raw 1, v = 2 + (1 − 2)/2 = 1.5,
    // a = 3 + ((1.5 − 2)/0.5 − 3)/2 = 1.
    let e = VelocityEstimator {
        initialised: true,
        prev: 1.0,
        vel: 2.0,
        acc: 3.0,
    };
    let n = e.update(1.5, 0.5, 0.5);
    assert_eq!((n.prev, n.vel, n.acc), (1.5, 1.5, 1.0));
    // A step of exactly max_step is "not more than" max_step: differentiated.
    assert_eq!(e.update_guarded(1.5, 0.5, 0.5, 0.5), n);
    assert_eq!(e.update_guarded(1.5, 0.5, 0.5, 0.25).vel, 2.0);
    // The guard on the first sample initialises like `update`.
    assert_eq!(
        VelocityEstimator::default().update_guarded(9.0, 0.5, 0.5, 0.25),
        VelocityEstimator::default().update(9.0, 0.5, 0.5)
    );

    let p = EstimatorParams {
        link_cutoff_hz: 25.0,
        motor_cutoff_hz: 150.0,
    };
    assert!(p.validate().is_ok());
    for (name, b) in [
        (
            "estimator.link_cutoff_hz",
            EstimatorParams {
                link_cutoff_hz: 0.0,
                ..p
            },
        ),
        (
            "estimator.motor_cutoff_hz",
            EstimatorParams {
                motor_cutoff_hz: 0.0,
                ..p
            },
        ),
    ] {
        match b.validate() {
            Err(ControlError::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{name}: {other:?}"),
        }
    }
}

/// Joint sines (phases, offsets, defaults, several joints) and their validation, against hand
/// values: θ = A sin(ωt + φ) + o, θ̇ = Aω cos(ωt + φ), θ̈ = −Aω² sin(ωt + φ).
#[test]
fn joint_sine_reference_matches_hand_values_and_checks_its_vectors() {
    let spec = |amplitude: Vec<f64>, omega: Vec<f64>, phase: Vec<f64>, offset: Vec<f64>| {
        ReferenceSpec::JointSine {
            amplitude,
            omega,
            phase,
            offset,
        }
    };
    let r = Reference::new(
        &spec(
            vec![2.0, 0.5],
            vec![3.0, 1.0],
            vec![0.5, 0.0],
            vec![1.0, -1.0],
        ),
        2,
        None,
    )
    .expect("reference");
    let a = r.sample(0.5).expect("sample");
    // Joint 0: ωt + φ = 2; joint 1: 0.5.
    assert_eq!(a.q[0], 2.0 * 2f64.sin() + 1.0);
    assert_eq!(a.qd[0], 6.0 * 2f64.cos());
    assert_eq!(a.qdd[0], -18.0 * 2f64.sin());
    assert_eq!(a.q[1], 0.5 * 0.5f64.sin() - 1.0);
    assert_eq!(a.qd[1], 0.5 * 0.5f64.cos());
    assert_eq!(a.qdd[1], -0.5 * 0.5f64.sin());
    assert_eq!((a.q[2], a.qd[2], a.qdd[2], a.p), (0.0, 0.0, 0.0, None));
    // Phases and offsets default to 0.
    let d = Reference::new(&spec(vec![2.0], vec![3.0], vec![], vec![]), 1, None)
        .expect("reference")
        .sample(0.5)
        .expect("sample");
    assert_eq!(d.q[0], 2.0 * 1.5f64.sin());
    // Wrong lengths and non-finite entries are named.
    let err = |s: ReferenceSpec, n: usize| Reference::new(&s, n, None).unwrap_err();
    assert!(matches!(
        err(spec(vec![1.0], vec![1.0], vec![], vec![]), 2),
        ControlError::JointCount {
            what: "reference.amplitude",
            got: 1,
            expected: 2
        }
    ));
    assert!(matches!(
        err(spec(vec![1.0, 1.0], vec![1.0], vec![], vec![]), 2),
        ControlError::JointCount {
            what: "reference vector",
            got: 1,
            expected: 2
        }
    ));
    match err(
        spec(vec![1.0, 1.0], vec![1.0, 1.0], vec![0.0, f64::NAN], vec![]),
        2,
    ) {
        ControlError::InvalidParameter { name, .. } => assert_eq!(name, "reference.phase[1]"),
        other => panic!("{other:?}"),
    }
}

/// The circle's phase with the smoothstep ramp (module docs of `reference`) against hand values
/// at a ramp time T_r = 2 (T_r = 1 hides a `/` for `*`): p from ϕ, ṗ = J q̇ from ϕ̇ and
/// p̈ = J q̈ + J̇ q̇ from ϕ̈; and the circle's validation.
#[test]
fn circle_reference_phase_matches_hand_values() {
    use std::f64::consts::PI;
    let params = PlantParams::load(&model_path("robot-3dof.toml")).expect("robot");
    let model = ControlModel::from_params(&params).expect("model");
    let kin = *model.kinematics().expect("kinematics");
    let (c, rad, u, v) = ([0.42, 0.0, 0.36], 0.05, [1.0, 0.0, 0.0], [0.0, 0.6, 0.8]);
    let circle = |period: f64, ramp_time: f64| ReferenceSpec::CartesianCircle {
        centre: c,
        radius: rad,
        period,
        u,
        v,
        start_angle: 0.3,
        ramp_time,
    };
    let r = Reference::new(&circle(4.0, 2.0), 3, Some(&kin)).expect("reference");
    let omega = PI / 2.0;
    // (t, ϕ, ϕ̇, ϕ̈): x = t/T_r = 1/4 gives ϕ = ϕ0 + ΩT_r(x³ − x⁴/2) = ϕ0 + π·0.013671875,
    // ϕ̇ = Ω(3x² − 2x³) = 0.15625 Ω, ϕ̈ = 6Ωx(1 − x)/T_r = 0.5625 Ω; after the ramp
    // ϕ = ϕ0 + Ω(T_r/2 + t − T_r) = ϕ0 + 2Ω at t = 3; before t = 0 at rest.
    for (t, ph, phd, phdd) in [
        (0.5, 0.3 + PI * 0.013671875, 0.15625 * omega, 0.5625 * omega),
        (3.0, 0.3 + PI, omega, 0.0),
        (0.0, 0.3, 0.0, 0.0),
        (-1.0, 0.3, 0.0, 0.0),
    ] {
        let a = r.sample(t).expect("sample");
        let (s, co) = ph.sin_cos();
        let jac = kin.jacobian(&a.q);
        let qd = nalgebra::Vector3::from(a.qd);
        let pd = jac * qd;
        let pdd = jac * nalgebra::Vector3::from(a.qdd) + kin.jacobian_dot(&a.q, &a.qd) * qd;
        let p = a.p.expect("cartesian");
        for i in 0..3 {
            let want_p = c[i] + rad * (co * u[i] + s * v[i]);
            let want_pd = rad * phd * (-s * u[i] + co * v[i]);
            let want_pdd =
                rad * phdd * (-s * u[i] + co * v[i]) - rad * phd * phd * (co * u[i] + s * v[i]);
            assert!((p[i] - want_p).abs() < 1e-15, "p[{i}] at {t}");
            assert!((pd[i] - want_pd).abs() < 1e-12, "pd[{i}] at {t}");
            assert!((pdd[i] - want_pdd).abs() < 1e-12, "pdd[{i}] at {t}");
        }
    }
    // Without a ramp the circle starts at full speed RΩ.
    let r0 = Reference::new(&circle(4.0, 0.0), 3, Some(&kin)).expect("reference");
    let a = r0.sample(0.0).expect("sample");
    let pd = kin.jacobian(&a.q) * nalgebra::Vector3::from(a.qd);
    assert!((pd.norm() - rad * omega).abs() < 1e-12, "{}", pd.norm());
    // Validation names the field.
    let bad = |s: ReferenceSpec| match Reference::new(&s, 3, Some(&kin)) {
        Err(ControlError::InvalidParameter { name, .. }) => name,
        other => panic!("{other:?}"),
    };
    let with = |f: fn(&mut ReferenceSpec)| {
        let mut s = circle(4.0, 2.0);
        f(&mut s);
        s
    };
    type Edit = (&'static str, fn(&mut ReferenceSpec));
    let edits: [Edit; 6] = [
        ("reference.radius", |s| {
            if let ReferenceSpec::CartesianCircle { radius, .. } = s {
                *radius = 0.0
            }
        }),
        ("reference.period", |s| {
            if let ReferenceSpec::CartesianCircle { period, .. } = s {
                *period = 0.0
            }
        }),
        ("reference.ramp_time", |s| {
            if let ReferenceSpec::CartesianCircle { ramp_time, .. } = s {
                *ramp_time = -1.0
            }
        }),
        ("reference.u", |s| {
            if let ReferenceSpec::CartesianCircle { u, .. } = s {
                *u = [2.0, 0.0, 0.0]
            }
        }),
        ("reference.v", |s| {
            if let ReferenceSpec::CartesianCircle { v, .. } = s {
                *v = [0.0, 0.0, 0.5]
            }
        }),
        ("reference.u.v", |s| {
            if let ReferenceSpec::CartesianCircle { v, .. } = s {
                *v = [0.6, 0.0, 0.8]
            }
        }),
    ];
    for (name, f) in edits {
        assert_eq!(bad(with(f)), name);
    }
    // A ramp time of 0 is allowed.
    assert!(Reference::new(&circle(4.0, 0.0), 3, Some(&kin)).is_ok());
    assert!(matches!(
        Reference::new(&circle(4.0, 2.0), 1, None),
        Err(ControlError::JointCount { expected: 3, .. })
    ));
}

/// The controller's nominal model (module docs of `model`): per joint the plant's drive data,
/// and the link model's inverse dynamics M a + C q̇ + g + B q̇, composed from the plant's own
/// (separately tested) M, C, g.
#[test]
fn control_model_composes_the_plant_terms() {
    let single = PlantParams::load(&model_path("nsa-joint.toml")).expect("joint");
    let m = ControlModel::from_params(&single).expect("model");
    let PlantParams::SingleJoint(s) = &single else {
        panic!("not a single joint")
    };
    assert_eq!(m.n, 1);
    assert!(m.kinematics().is_none());
    let dr = m.drives[0];
    assert_eq!(dr.j_eq, s.joint.motor.j_eq());
    assert_eq!(dr.b_eq, s.joint.motor.b_eq());
    assert_eq!(dr.drive_factor, 1.0 / s.joint.motor.ratio());
    assert_eq!(dr.torque_limit, s.joint.motor.torque_limit);
    assert_eq!(dr.link_damping, s.joint.link_damping);
    assert_eq!(m.drives[2], dr);
    let (q, qd, a) = ([0.3, 0.0, 0.0], [0.7, 0.0, 0.0], [2.0, 0.0, 0.0]);
    let want = s.link_inertia * 2.0 + dr.link_damping * 0.7;
    assert_eq!(m.inverse_dynamics(&q, &qd, &a), [want, 0.0, 0.0]);
    assert_eq!(m.inertia_and_damping(&q, &qd, &a), [want, 0.0, 0.0]);
    assert_eq!(m.gravity(&q), [0.0; 3]);

    let robot = PlantParams::load(&model_path("robot-3dof.toml")).expect("robot");
    let m = ControlModel::from_params(&robot).expect("model");
    let PlantParams::Robot3dof(r) = &robot else {
        panic!("not a robot")
    };
    assert_eq!(m.n, 3);
    assert_eq!(m.kinematics(), Some(&r.kinematics));
    let joints = [r.joint1.motor, r.joint2.motor, r.joint3.motor];
    let damping = [
        r.joint1.link_damping,
        r.joint2.link_damping,
        r.joint3.link_damping,
    ];
    for i in 0..3 {
        assert_eq!(m.drives[i].j_eq, joints[i].j_eq(), "{i}");
        assert_eq!(m.drives[i].b_eq, joints[i].b_eq(), "{i}");
        assert_eq!(m.drives[i].link_damping, damping[i], "{i}");
    }
    assert_eq!(
        m.drives[2].drive_factor,
        r.joint3.cable.pulley_radius / joints[2].ratio()
    );
    let (q, qd, a) = ([0.2, -0.4, 0.05], [0.3, -0.6, 0.1], [1.5, 2.0, -0.5]);
    let mm = r.masses.mass_matrix(&q) * nalgebra::Vector3::from(a);
    let cc = r.masses.coriolis(&q, &qd) * nalgebra::Vector3::from(qd);
    let g = r.masses.gravity_vector(&q);
    let id = m.inverse_dynamics(&q, &qd, &a);
    let ia = m.inertia_and_damping(&q, &qd, &a);
    let gm = m.gravity(&q);
    for i in 0..3 {
        let b = damping[i] * qd[i];
        assert!((id[i] - (mm[i] + cc[i] + g[i] + b)).abs() < 1e-12, "{i}");
        assert!((ia[i] - (mm[i] + b)).abs() < 1e-12, "{i}");
        assert_eq!(gm[i], g[i]);
    }
}

/// The flat controller state's layout (module docs of `controller`: samples, then per joint
/// link estimator, motor estimator, φ*_{k−1}, φ̂̇*, `tsm-aware`'s second velocity stage and τ_I),
/// written out by hand, and its refusals.
#[test]
fn controller_state_layout_matches_hand_layout() {
    use nsa_control::CONTROLLER_STATE_LEN;
    assert_eq!(CONTROLLER_STATE_LEN, 37);
    let est = |b: f64, init: bool| VelocityEstimator {
        initialised: init,
        prev: b + 1.0,
        vel: b + 2.0,
        acc: b + 3.0,
    };
    let mut s = ControllerState {
        samples: 7,
        ..Default::default()
    };
    for i in 0..3 {
        let b = 100.0 * (i + 1) as f64;
        s.link[i] = est(b, i != 1);
        s.motor[i] = est(b + 10.0, i != 2);
        s.phi_star_prev[i] = b + 50.0;
        s.phi_star_rate[i] = b + 60.0;
        s.law_rate[i] = b + 70.0;
        s.integral_torque[i] = b + 80.0;
    }
    let mut want = vec![7.0];
    for i in 0..3 {
        let b = 100.0 * (i + 1) as f64;
        let (li, mi) = (f64::from(u8::from(i != 1)), f64::from(u8::from(i != 2)));
        want.extend_from_slice(&[li, b + 1.0, b + 2.0, b + 3.0]);
        want.extend_from_slice(&[mi, b + 11.0, b + 12.0, b + 13.0]);
        want.extend_from_slice(&[b + 50.0, b + 60.0, b + 70.0, b + 80.0]);
    }
    assert_eq!(s.to_vec(), want);
    assert_eq!(ControllerState::from_slice(&want).expect("state"), s);
    let mut nan = want.clone();
    nan[17] = f64::NAN;
    assert!(matches!(
        ControllerState::from_slice(&nan),
        Err(ControlError::NonFiniteInput { index: 17, .. })
    ));
    assert!(matches!(
        ControllerState::from_slice(&want[..36]),
        Err(ControlError::JointCount {
            got: 36,
            expected: 37,
            ..
        })
    ));
}

/// The controller's guards and accessors, the law table's validation, and the φ* rate filter
/// (zero on the first sample, λ_φ-filtered backward difference after, kept on an estimator
/// restart) checked against its equation with the diagnostics' φ*.
#[test]
fn controller_guards_and_deflection_rate_filter() {
    use nsa_control::estimator::smoothing;
    use nsa_control::RefSample;
    let g = PdGains { kp: 2.0, kd: 0.1 };
    let law = OuterLaw::from_spec(&OuterLawSpec::Pd { joints: vec![g] }, 1).expect("law");
    let c = single_joint_controller(law);
    assert_eq!(c.n_joints(), 1);
    assert_eq!(c.config().ts, 1e-3);
    assert_eq!(c.config().law, law);
    assert_eq!(c.model().n, 1);
    assert!(matches!(c.reference(), Reference::Sine { n: 1, .. }));
    // Bad configurations are named.
    let cfg = *c.config();
    let new = |cfg: ControllerConfig| match Controller::new(cfg, *c.model(), *c.reference()) {
        Err(ControlError::InvalidParameter { name, .. }) => name,
        other => panic!("{other:?}"),
    };
    assert_eq!(new(ControllerConfig { ts: 0.0, ..cfg }), "ts");
    let mut b = cfg;
    b.inner.bandwidth = 0.0;
    assert_eq!(new(b), "inner.bandwidth");
    let mut b = cfg;
    b.estimator.motor_cutoff_hz = 0.0;
    assert_eq!(new(b), "estimator.motor_cutoff_hz");
    // Non-finite time and reference values are refused with their names.
    let y = EncoderReadings {
        n_joints: 1,
        ..Default::default()
    };
    assert!(matches!(
        c.compute(f64::NAN, &y),
        Err(ControlError::NonFiniteInput { name: "t", .. })
    ));
    let r = RefSample {
        qdd: [f64::INFINITY, 0.0, 0.0],
        ..Default::default()
    };
    assert!(matches!(
        c.compute_with_reference(0.0, &y, &r),
        Err(ControlError::NonFiniteInput {
            name: "reference qdd",
            ..
        })
    ));
    assert!(matches!(
        c.compute_with_reference(f64::NAN, &y, &RefSample::default()),
        Err(ControlError::NonFiniteInput { name: "t", .. })
    ));
    let mut ym = y;
    ym.motor[0] = f64::NAN;
    assert!(matches!(
        c.compute(0.0, &ym),
        Err(ControlError::NonFiniteInput {
            name: "motor encoder",
            ..
        })
    ));
    // Law table: wrong joint counts and invalid gains are named.
    let tsm_spec = |joints: Vec<TsmParams>| OuterLawSpec::Tsm {
        joints,
        mode: Default::default(),
        reaching: Default::default(),
    };
    assert!(matches!(
        OuterLaw::from_spec(&tsm_spec(vec![tsm()]), 2),
        Err(ControlError::JointCount {
            what: "tsm.joints",
            ..
        })
    ));
    let mut bad = tsm();
    bad.delta = 0.0;
    match OuterLaw::from_spec(&tsm_spec(vec![tsm(), bad]), 2) {
        Err(ControlError::InvalidParameter { name, .. }) => {
            assert_eq!(name, "tsm.joints[1].delta")
        }
        other => panic!("{other:?}"),
    }
    let names = |s: OuterLawSpec| match OuterLaw::from_spec(&s, 1) {
        Err(ControlError::InvalidParameter { name, .. }) => name,
        other => panic!("{other:?}"),
    };
    let kd0 = PdGains { kp: 1.0, kd: 0.0 };
    assert!(OuterLaw::from_spec(&OuterLawSpec::Pd { joints: vec![kd0] }, 1).is_ok());
    let neg = PdGains { kp: 1.0, kd: -0.5 };
    assert_eq!(
        names(OuterLawSpec::Pd { joints: vec![neg] }),
        "pd-cascade.joints[0].kd"
    );
    let kp0 = PdGains { kp: 0.0, kd: 1.0 };
    assert_eq!(
        names(OuterLawSpec::PdPaper { joints: vec![kp0] }),
        "pd-paper.joints[0].kp"
    );
    assert!(matches!(
        OuterLaw::from_spec(&OuterLawSpec::PdPaper { joints: vec![g] }, 2),
        Err(ControlError::JointCount {
            what: "pd-paper.joints",
            ..
        })
    ));
    let literal = OuterLaw::from_spec(
        &OuterLawSpec::Tsm {
            joints: vec![tsm()],
            mode: nsa_control::TsmMode::PaperLiteral,
            reaching: Default::default(),
        },
        1,
    )
    .expect("law");
    assert_eq!(literal.name(), "tsm-paper-literal");
    assert_eq!(
        OuterLaw::from_spec(&tsm_spec(vec![tsm()]), 1)
            .expect("law")
            .name(),
        "tsm"
    );

    // φ* rate filter, λ_φ = smoothing(5 Hz, 1 ms).
    let lam = smoothing(5.0, 1e-3);
    let mut c = single_joint_controller(law);
    let mut y = y;
    let o0 = c.sample(0.0, &y).expect("sample");
    assert_eq!(c.state().samples, 1);
    assert_eq!(c.state().phi_star_rate[0], 0.0);
    assert_eq!(c.state().phi_star_prev[0], o0.diagnostics.phi_star[0]);
    y.link[0] = 0.004;
    let o1 = c.sample(1e-3, &y).expect("sample");
    let rate1 = lam * ((o1.diagnostics.phi_star[0] - o0.diagnostics.phi_star[0]) / 1e-3);
    assert!(rate1.abs() > 1e-3);
    assert!((c.state().phi_star_rate[0] - rate1).abs() <= 1e-12 * rate1.abs());
    y.link[0] = 0.006;
    let o2 = c.sample(2e-3, &y).expect("sample");
    let rate2 =
        rate1 + lam * ((o2.diagnostics.phi_star[0] - o1.diagnostics.phi_star[0]) / 1e-3 - rate1);
    assert!((c.state().phi_star_rate[0] - rate2).abs() <= 1e-12 * rate2.abs());
    // A jump of 0.5 rad in 1 ms (> MAX_LINK_RATE T_s): the estimator restarts, the rate is kept.
    y.link[0] = 0.506;
    let o3 = c.sample(3e-3, &y).expect("sample");
    assert_eq!(c.state().phi_star_rate[0], rate2);
    assert_eq!(c.state().phi_star_prev[0], o3.diagnostics.phi_star[0]);
    assert_eq!(c.state().link[0].prev, 0.506);
    // A small step away from zero is a motion again (the guard compares the difference of the
    // readings, not their sum): the rate filter takes the new difference.
    let rate3 = c.state().phi_star_rate[0];
    y.link[0] = 0.507;
    let o4 = c.sample(4e-3, &y).expect("sample");
    let rate4 =
        rate3 + lam * ((o4.diagnostics.phi_star[0] - o3.diagnostics.phi_star[0]) / 1e-3 - rate3);
    assert_ne!(rate4, rate3);
    assert!((c.state().phi_star_rate[0] - rate4).abs() <= 1e-12 * rate4.abs());
    // The saturation flag is |τ_m| > τ_max and the output is clipped to ±τ_max.
    let lim = c.model().drives[0].torque_limit;
    assert!(o3.diagnostics.tau_m_unsaturated[0].abs() > lim);
    assert!(o3.diagnostics.saturated[0]);
    assert_eq!(o3.motor_torque[0].abs(), lim);
    assert!(!o0.diagnostics.saturated[0] || o0.diagnostics.tau_m_unsaturated[0].abs() > lim);
    // The robot's controller has three joints.
    let robot = PlantParams::load(&model_path("robot-3dof.toml")).expect("robot");
    let rm = ControlModel::from_params(&robot).expect("model");
    let kin = *rm.kinematics().expect("kinematics");
    let circle = ReferenceSpec::CartesianCircle {
        centre: [0.42, 0.0, 0.36],
        radius: 0.05,
        period: 4.0,
        u: [1.0, 0.0, 0.0],
        v: [0.0, 1.0, 0.0],
        start_angle: 0.0,
        ramp_time: 1.0,
    };
    let rr = Reference::new(&circle, 3, Some(&kin)).expect("reference");
    let law3 = OuterLaw::from_spec(&OuterLawSpec::Pd { joints: vec![g; 3] }, 3).expect("law");
    let cr = Controller::new(ControllerConfig { law: law3, ..cfg }, rm, rr).expect("controller");
    assert_eq!(cr.n_joints(), 3);
    // set_state restores.
    let s = *c.state();
    c.sample(4e-3, &y).expect("sample");
    c.set_state(s);
    assert_eq!(*c.state(), s);
}

/// Nelder–Mead step by step against a trace worked out by hand on a 1-D cost given as a table
/// (it visits every branch: expansion refused, outside contraction, inside contraction, shrink,
/// a NaN cost read as f64::MAX), the ftol stop, and the grid search's order and hand-over.
#[test]
fn nelder_mead_follows_the_hand_trace() {
    let table = |x: f64| match x {
        0.0 => 9.0,
        1.0 => 4.0,
        2.0 => 1.0,
        3.0 => 2.0,
        2.5 => 1.5,
        1.5 => 5.0,
        2.25 => 7.0,
        1.75 => f64::NAN,
        2.125 => 0.5,
        _ => panic!("unexpected point {x}"),
    };
    let mut seen = Vec::new();
    let r = nelder_mead(
        |x: &[f64]| {
            seen.push(x[0]);
            table(x[0])
        },
        &[0.0],
        &[1.0],
        11,
        0.0,
    );
    // Start {0: 9, 1: 4}. Best 1, worst 0, centroid 1:
    //  1. reflect 2 (1 < 4), expand 3 (2, not < 1): keep 2.            {1: 4, 2: 1}
    //  2. centroid 2, reflect 3 (2: between 1 and 4): outside 2.5 (1.5 < 2): keep. {2: 1, 2.5: 1.5}
    //  3. centroid 2, reflect 1.5 (5 ≥ 1.5): inside 2.25 (7 ≥ 1.5): shrink 2.5 → 2.25 (7).
    //  4. centroid 2, reflect 1.75 (NaN → MAX): inside 2.125 (0.5 < 7): keep; 11 evaluations.
    assert_eq!(
        seen,
        [0.0, 1.0, 2.0, 3.0, 3.0, 2.5, 1.5, 2.25, 2.25, 1.75, 2.125]
    );
    assert_eq!((r.best, r.cost, r.evaluations), (vec![2.125], 0.5, 11));
    // Ties: a reflection equal to the best is not expanded and not kept (outside contraction
    // instead); an expansion equal to the reflection is not taken.
    let trace = |t: &[(f64, f64)], max_evals: usize| {
        let mut seen = Vec::new();
        let r = nelder_mead(
            |x: &[f64]| {
                seen.push(x[0]);
                t.iter()
                    .find(|(p, _)| *p == x[0])
                    .unwrap_or_else(|| panic!("unexpected point {}", x[0]))
                    .1
            },
            &[0.0],
            &[1.0],
            max_evals,
            0.0,
        );
        (seen, r.best, r.cost)
    };
    let tie = [(0.0, 9.0), (1.0, 4.0), (2.0, 4.0), (1.5, 3.0)];
    assert_eq!(trace(&tie, 4), (vec![0.0, 1.0, 2.0, 1.5], vec![1.5], 3.0));
    let tie = [(0.0, 9.0), (1.0, 4.0), (2.0, 1.0), (3.0, 1.0)];
    assert_eq!(trace(&tie, 4), (vec![0.0, 1.0, 2.0, 3.0], vec![2.0], 1.0));
    // A reflection equal to the worst contracts inside; a contraction equal to the better of
    // worst and reflection is refused (shrink: 0 → 1 + (0 − 1)/2).
    let tie = [(0.0, 9.0), (1.0, 4.0), (2.0, 9.0), (0.5, 1.0)];
    assert_eq!(trace(&tie, 4), (vec![0.0, 1.0, 2.0, 0.5], vec![0.5], 1.0));
    let tie = [(0.0, 9.0), (1.0, 4.0), (2.0, 4.0), (1.5, 4.0), (0.5, 5.0)];
    assert_eq!(
        trace(&tie, 5),
        (vec![0.0, 1.0, 2.0, 1.5, 0.5], vec![1.0], 4.0)
    );
    // Near a zero best the tolerance is absolute, 1e-30·ftol: a spread of 1e-31 stops.
    let tiny = nelder_mead(
        |x: &[f64]| if x == [0.0, 0.0] { 0.0 } else { 1e-31 },
        &[0.0, 0.0],
        &[1.0, 1.0],
        100,
        1.0,
    );
    assert_eq!(tiny.evaluations, 3);
    // Equal values stop at once (|f_worst − f_best| ≤ ftol (|f_best| + 1e-30) with ftol = 0).
    let flat = nelder_mead(|_: &[f64]| 5.0, &[0.0, 0.0], &[1.0, 1.0], 100, 0.0);
    assert_eq!((flat.evaluations, flat.cost), (3, 5.0));
    // 2-D start simplex: x0, then x0 + step along each axis.
    let mut pts = Vec::new();
    nelder_mead(
        |x: &[f64]| {
            pts.push(x.to_vec());
            x[0] + 2.0 * x[1]
        },
        &[1.0, 2.0],
        &[0.5, 0.25],
        3,
        0.0,
    );
    assert_eq!(pts, [vec![1.0, 2.0], vec![1.5, 2.0], vec![1.0, 2.25]]);

    // Grid: the first coordinate varies fastest; the best finite cost (the first of equal ones)
    // starts Nelder–Mead in log space with steps 0.3.
    let grid = [vec![1.0, 2.0], vec![10.0, 20.0, 40.0]];
    let costs = [7.0, f64::NAN, 3.0, 3.0, 5.0, 9.0];
    let mut calls: Vec<Vec<f64>> = Vec::new();
    let t = tune_positive(
        |x: &[f64]| {
            calls.push(x.to_vec());
            costs.get(calls.len() - 1).copied().unwrap_or(4.0)
        },
        &grid,
        3,
    );
    let g: Vec<Vec<f64>> = calls[..6].to_vec();
    assert_eq!(
        g,
        [
            vec![1.0, 10.0],
            vec![2.0, 10.0],
            vec![1.0, 20.0],
            vec![2.0, 20.0],
            vec![1.0, 40.0],
            vec![2.0, 40.0]
        ]
    );
    // Nelder–Mead's start simplex around (1, 20): (1, 20), (e^0.3, 20), (1, 20 e^0.3).
    let near = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * y);
    assert_eq!(calls.len(), 9);
    assert!(near(&calls[6], &[1.0, 20.0]), "{:?}", calls[6]);
    assert!(near(&calls[7], &[0.3f64.exp(), 20.0]), "{:?}", calls[7]);
    assert!(
        near(&calls[8], &[1.0, 20.0 * 0.3f64.exp()]),
        "{:?}",
        calls[8]
    );
    assert_eq!(t.evaluations, 9);
    assert_eq!(t.cost, 4.0);
    assert!(near(&t.best, &[1.0, 20.0]), "{:?}", t.best);
    // No finite grid cost: start from the first grid values; an empty axis reads 1.
    let mut first = Vec::new();
    tune_positive(
        |x: &[f64]| {
            first.push(x.to_vec());
            f64::NAN
        },
        &[vec![3.0, 4.0], vec![]],
        3,
    );
    assert_eq!(first[..2], [vec![3.0, 1.0], vec![4.0, 1.0]]);
    assert!(near(&first[2], &[3.0, 1.0]), "{:?}", first[2]);
    // PD's spring torque K_p e + K_d ė + g.
    assert_eq!(
        PdGains { kp: 2.0, kd: 0.5 }.spring_torque(0.25, 2.0, 3.0),
        4.5
    );
}

/// What `compute` reports and commands, composed from its (separately tested) parts: e = r − θ̃_l
/// and ė = ṙ − θ̂̇_l with the estimator's velocity, s of Eq. (13), the corrected law's
/// a = θ̈_exp − ë* and τ_k* = Ĵ a + b̂ θ̂̇_l, and the printed Eq. (15)'s motor torque
/// (1/R1R2)(Ĵ a + b̂ θ̂̇_l) + J_eq θ̂̈_r + b_eq θ̂̇_r.
#[test]
fn controller_outputs_compose_the_law_terms() {
    let near = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-300);
    for mode in [
        nsa_control::TsmMode::Corrected,
        nsa_control::TsmMode::PaperLiteral,
        nsa_control::TsmMode::ActuatorAware,
    ] {
        let law = OuterLaw::from_spec(
            &OuterLawSpec::Tsm {
                joints: vec![tsm()],
                mode,
                reaching: ReachingLaw::Saturated,
            },
            1,
        )
        .expect("law");
        let mut c = single_joint_controller(law);
        let mut y = EncoderReadings {
            n_joints: 1,
            ..Default::default()
        };
        for k in 0..4 {
            y.link[0] = 1e-3 * (k * k) as f64;
            y.motor[0] = 0.05 * (k * k * k) as f64;
            c.sample(k as f64 * 1e-3, &y).expect("sample");
        }
        // A τ_I to carry (the warm-up readings above hold tsm-aware's integral: its inner
        // loop's position term is beyond its clamp in the direction of s).
        if mode == nsa_control::TsmMode::ActuatorAware {
            let mut st = *c.state();
            st.integral_torque[0] = 0.02;
            c.set_state(st);
        }
        let t = 4e-3;
        y.link[0] = 0.017;
        y.motor[0] = 3.3;
        let (o, next) = c.compute(t, &y).expect("compute");
        let r = c.reference().sample(t).expect("reference");
        let d = o.diagnostics;
        assert_eq!(o.n_joints, 1);
        assert_eq!(d.reference, r);
        let (mut qd, wr, ar) = (next.link[0].vel, next.motor[0].vel, next.motor[0].acc);
        assert!(qd != 0.0 && wr != 0.0 && ar != 0.0);
        // tsm-aware: its velocity lies between the link filter's and its second stage's, the
        // stage at twice the cut-off; the law carries the integral torque τ_I.
        let mut tau_i = 0.0;
        if mode == nsa_control::TsmMode::ActuatorAware {
            let lam2 = nsa_control::estimator::smoothing(50.0, 1e-3);
            let v2 = nsa_control::aware::second_stage(c.state().law_rate[0], qd, lam2);
            assert_eq!(next.law_rate[0], v2);
            let used = r.qd[0] - d.e_dot[0];
            assert!(used.min(v2) >= qd.min(v2) && used.max(v2) <= qd.max(v2) + 1e-15);
            assert!(c.state().integral_torque[0] != 0.0);
            qd = used;
            tau_i = c.state().integral_torque[0];
        } else {
            assert_eq!(next.law_rate[0], 0.0);
            assert_eq!(next.integral_torque[0], 0.0);
        }
        assert_eq!(d.e[0], r.q[0] - 0.017);
        assert_eq!(d.e_dot[0], r.qd[0] - qd);
        let p = tsm();
        assert_eq!(d.s[0], p.surface(d.e[0], d.e_dot[0]));
        let m = c.model();
        let dr = m.drives[0];
        let tl = m.inverse_dynamics(&[0.017, 0.0, 0.0], &[qd, 0.0, 0.0], &d.a)[0] + tau_i;
        match mode {
            nsa_control::TsmMode::Corrected => {
                let want_a = r.qdd[0]
                    - p.required_error_acceleration(d.e[0], d.e_dot[0], ReachingLaw::Saturated);
                assert_eq!(d.a[0], want_a);
                assert!(near(d.tau_k_star[0], tl), "{} vs {tl}", d.tau_k_star[0]);
            }
            nsa_control::TsmMode::ActuatorAware => {
                let want_a = r.qdd[0]
                    - p.required_error_acceleration(d.e[0], d.e_dot[0], ReachingLaw::Saturated);
                assert_eq!(d.a[0], want_a);
                let tau_ff =
                    m.inverse_dynamics(&[0.017, 0.0, 0.0], &[qd, 0.0, 0.0], &[r.qdd[0], 0.0, 0.0])
                        [0]
                        + tau_i;
                let (phi, tau) = nsa_control::inner::scheduled_deflection(&dr, tl, tau_ff);
                assert!(near(d.phi_star[0], phi), "{} vs {phi}", d.phi_star[0]);
                assert!(near(d.tau_k_star[0], tau), "{} vs {tau}", d.tau_k_star[0]);
                let inner = c.config().inner;
                let kp = dr.j_eq * inner.bandwidth * inner.bandwidth;
                let pos = kp * ((0.017 + d.phi_star[0]) / dr.drive_factor - 3.3);
                let want = nsa_control::aware::integrate(
                    &p,
                    &dr,
                    tau_i,
                    (d.s[0], m.inertia_diagonal(&[0.017, 0.0, 0.0])[0], 1e-3),
                    (d.tau_m_unsaturated[0], pos),
                );
                assert_eq!(next.integral_torque[0], want);
            }
            nsa_control::TsmMode::PaperLiteral => {
                assert_eq!(
                    d.a[0],
                    p.paper_literal_acceleration(d.e[0], d.e_dot[0], r.qdd[0])
                );
                let want = dr.drive_factor * tl + dr.j_eq * ar + dr.b_eq * wr;
                assert!(
                    near(d.tau_m_unsaturated[0], want),
                    "{} vs {want}",
                    d.tau_m_unsaturated[0]
                );
                assert_eq!(d.tau_k_star[0], 0.0);
            }
        }
    }
}

/// The robot's controller with the gains of models/robot-circle.toml's `tsm` entry and its
/// inner loop and estimator, in `mode`.
fn robot_controller(mode: nsa_control::TsmMode) -> (Controller, PlantParams) {
    let params = PlantParams::load(&model_path("robot-3dof.toml")).expect("robot");
    let model = ControlModel::from_params(&params).expect("model");
    let j = |alpha: f64, alpha_t: f64, beta_t: f64, delta: f64| TsmParams {
        alpha,
        alpha_t,
        beta_t,
        delta,
        ..tsm()
    };
    let law = OuterLaw::from_spec(
        &OuterLawSpec::Tsm {
            joints: vec![
                j(40.0, 20.0, 1.0, 0.05),
                j(60.0, 30.0, 1.0, 0.05),
                j(80.0, 60.0, 0.2, 0.01),
            ],
            mode,
            reaching: ReachingLaw::Saturated,
        },
        3,
    )
    .expect("law");
    let reference = Reference::new(
        &ReferenceSpec::JointSine {
            amplitude: vec![0.0; 3],
            omega: vec![1.0; 3],
            phase: vec![],
            offset: vec![],
        },
        3,
        None,
    )
    .expect("reference");
    let c = Controller::new(
        ControllerConfig {
            ts: 1e-3,
            law,
            inner: InnerGains {
                bandwidth: 250.0,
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
    .expect("controller");
    (c, params)
}

/// The a priori count gain (`nsa_control::aware::link_count_gain`) is the controller's own
/// torque change for one link count more, at rest on the reference with the springs at the
/// model's gravity torque (to 2 %: the gravity and Coriolis terms' change over one count and
/// the tangent step are left out), on every joint of the robot, for `tsm` and `tsm-aware`;
/// and `tsm-aware`'s second velocity stage brings joint 1's from beyond τ_max to below τ_max/2.
#[test]
fn count_gain_is_the_controllers_torque_change_per_link_count() {
    use nsa_control::TsmMode;
    let mut gains = Vec::new();
    for mode in [TsmMode::Corrected, TsmMode::ActuatorAware] {
        let (c, params) = robot_controller(mode);
        let PlantParams::Robot3dof(rp) = &params else {
            panic!("robot");
        };
        let count = [
            rp.joint1.encoder.link_resolution(false),
            rp.joint2.encoder.link_resolution(false),
            rp.joint3.encoder.link_resolution(true),
        ];
        let q = [0.1, 0.2, 0.1];
        let m = c.model();
        let g = m.gravity(&q);
        let mut y = EncoderReadings {
            n_joints: 3,
            ..Default::default()
        };
        for i in 0..3 {
            let dr = &m.drives[i];
            y.link[i] = q[i];
            y.motor[i] =
                (q[i] + nsa_control::inner::desired_deflection(dr, g[i])) / dr.drive_factor;
        }
        let r = nsa_control::RefSample {
            q,
            ..Default::default()
        };
        let mut c = c;
        let (_, first) = c.compute_with_reference(0.0, &y, &r).expect("first");
        c.commit(first);
        let (base, _) = c.compute_with_reference(1e-3, &y, &r).expect("base");
        let mut row = Vec::new();
        for i in 0..3 {
            let mut up = y;
            up.link[i] += count[i];
            let (o, _) = c.compute_with_reference(1e-3, &up, &r).expect("up");
            let measured =
                o.diagnostics.tau_m_unsaturated[i] - base.diagnostics.tau_m_unsaturated[i];
            let predicted = c.link_count_gain(i, &q, g[i]).expect("tsm");
            assert!(
                (measured - predicted).abs() <= 0.02 * predicted.abs(),
                "{mode:?} joint {}: measured {measured}, predicted {predicted}",
                i + 1
            );
            row.push(predicted);
        }
        eprintln!("{mode:?}: count gains {row:?} N m");
        gains.push(row);
    }
    // tsm: one count drives joint 1's position term into its clamp (|Δτ_m| > τ_max = 0.3);
    // tsm-aware: below τ_max/2 on joint 1, and joints 2 and 3 (second-stage weight 0) as tsm.
    assert!(
        gains[0][0].abs() > 0.3 && gains[1][0].abs() < 0.15,
        "joint 1: tsm {} against tsm-aware {}",
        gains[0][0],
        gains[1][0]
    );
    assert_eq!(gains[0][1..], gains[1][1..]);
}
