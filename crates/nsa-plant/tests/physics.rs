//! Property tests of the plant physics.

use std::path::PathBuf;

use nalgebra::Matrix3;
use nsa_plant::cable::Cable;
use nsa_plant::dynamics::MassProperties;
use nsa_plant::friction::Friction;
use nsa_plant::hysteresis::BoucWen;
use nsa_plant::integrate::{dopri5, rk4, Integrator};
use nsa_plant::spring::NonlinearSpring;
use nsa_plant::{Plant, PlantInputs, PlantParams};
use quickcheck::{quickcheck, TestResult};

fn model(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models")
        .join(name)
}

fn robot_params() -> PlantParams {
    PlantParams::load(&model("robot-3dof.toml")).expect("robot model parses")
}

fn masses() -> MassProperties {
    match robot_params() {
        PlantParams::Robot3dof(r) => r.masses,
        _ => panic!("robot file is not a robot"),
    }
}

/// Deterministic pseudo-random configurations.
fn configs(n: usize) -> Vec<([f64; 3], [f64; 3])> {
    let mut s = 12345u64;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    (0..n)
        .map(|_| {
            (
                [3.0 * next(), 1.4 * next(), 0.12 + 0.12 * next()],
                [2.0 * next(), 2.0 * next(), 0.5 * next()],
            )
        })
        .collect()
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let m = masses();
    for (q, _) in configs(200) {
        let mm = m.mass_matrix(&q);
        assert!((mm - mm.transpose()).abs().max() < 1e-15);
        let eig = mm.symmetric_eigen().eigenvalues;
        assert!(eig.min() > 0.0, "M not PD at {q:?}: {eig:?}");
    }
}

#[test]
fn mdot_minus_two_c_is_skew_symmetric() {
    let m = masses();
    for (q, qd) in configs(100) {
        let h = 1e-6;
        let qp: Vec<f64> = (0..3).map(|i| q[i] + h * qd[i]).collect();
        let qm: Vec<f64> = (0..3).map(|i| q[i] - h * qd[i]).collect();
        let mdot = (m.mass_matrix(&[qp[0], qp[1], qp[2]]) - m.mass_matrix(&[qm[0], qm[1], qm[2]]))
            / (2.0 * h);
        let n: Matrix3<f64> = mdot - 2.0 * m.coriolis(&q, &qd);
        let sym = n + n.transpose();
        assert!(sym.abs().max() < 1e-7, "N + N^T = {sym} at q = {q:?}");
        // C q̇ is not trivially zero for a moving configuration (the test has teeth).
    }
    let c = m.coriolis(&[0.1, 0.4, 0.1], &[1.0, 1.0, 0.2]);
    assert!(c.abs().max() > 1e-3);
}

#[test]
fn gravity_is_gradient_of_potential() {
    let m = masses();
    for (q, _) in configs(50) {
        let g = m.gravity_vector(&q);
        for i in 0..3 {
            let h = 1e-6;
            let mut qp = q;
            let mut qm = q;
            qp[i] += h;
            qm[i] -= h;
            let fd = (m.potential_energy(&qp) - m.potential_energy(&qm)) / (2.0 * h);
            assert!((fd - g[i]).abs() < 1e-6, "dV/dq{i} = {fd} vs g = {}", g[i]);
        }
    }
}

#[test]
fn fk_of_ik_is_identity_and_jacobian_matches_fd() {
    let kin = match robot_params() {
        PlantParams::Robot3dof(r) => r.kinematics,
        _ => unreachable!(),
    };
    for (q, qd) in configs(200) {
        let p = kin.forward(&q);
        let q2 = kin.inverse(&p).expect("reachable");
        let p2 = kin.forward(&q2);
        for i in 0..3 {
            assert!((p[i] - p2[i]).abs() < 1e-12, "FK(IK(p)) != p: {p:?} {p2:?}");
        }
        let j = kin.jacobian(&q);
        let jd = kin.jacobian_dot(&q, &qd);
        let h = 1e-6;
        for c in 0..3 {
            let mut qp = q;
            let mut qm = q;
            qp[c] += h;
            qm[c] -= h;
            let (a, b) = (kin.forward(&qp), kin.forward(&qm));
            for r in 0..3 {
                assert!(((a[r] - b[r]) / (2.0 * h) - j[(r, c)]).abs() < 1e-7);
            }
        }
        let qp: [f64; 3] = std::array::from_fn(|i| q[i] + h * qd[i]);
        let qm: [f64; 3] = std::array::from_fn(|i| q[i] - h * qd[i]);
        let fd = (kin.jacobian(&qp) - kin.jacobian(&qm)) / (2.0 * h);
        assert!((fd - jd).abs().max() < 1e-6);
    }
    assert!(kin.inverse(&[0.0, 0.0, 0.7]).is_err());
    assert!(kin.inverse(&[2.0, 0.0, 0.3]).is_err());
}

#[test]
fn rk4_is_fourth_order() {
    // ẋ = −t x, x(0) = 1: x(t) = exp(−t²/2).
    let f = |t: f64, x: &[f64; 1], d: &mut [f64; 1]| d[0] = -t * x[0];
    let exact = (-0.5f64 * 4.0).exp();
    let err = |n: usize| {
        let mut x = [1.0];
        rk4(f, 0.0, &mut x, 2.0, n);
        (x[0] - exact).abs()
    };
    for n in [20, 40, 80] {
        let ratio = err(n) / err(2 * n);
        assert!((ratio - 16.0).abs() < 1.5, "error ratio {ratio} at n = {n}");
    }
}

#[test]
fn dopri5_meets_its_tolerance() {
    // Harmonic oscillator over several periods.
    let f = |_t: f64, x: &[f64; 2], d: &mut [f64; 2]| {
        d[0] = x[1];
        d[1] = -25.0 * x[0];
    };
    for tol in [1e-6, 1e-9] {
        let mut x = [1.0, 0.0];
        let stats = dopri5(f, 0.0, &mut x, 3.0, tol, tol, 1.0, None).expect("integrates");
        let e = (x[0] - (15.0f64).cos()).abs() + (x[1] + 5.0 * (15.0f64).sin()).abs();
        assert!(e < 200.0 * tol, "tol {tol}: error {e}");
        assert!(stats.accepted > 3);
    }
}

#[test]
fn spring_stiffness_rises_and_inverse_is_inverse() {
    let s = NonlinearSpring {
        k1: 30.0,
        k3: 5481.0,
        damping: 0.0,
    };
    assert!((s.stiffness(0.0) - 30.0).abs() < 1e-12);
    assert!((s.stiffness(0.15) - 400.0).abs() < 0.1);
    let mut prev = 0.0;
    for i in 0..100 {
        let phi = i as f64 * 0.002;
        let k = s.stiffness(phi);
        assert!(k > prev || i == 0);
        prev = k;
    }
    quickcheck(prop_spring_inverse as fn(f64) -> TestResult);
    quickcheck(prop_cable_inverse as fn(f64) -> TestResult);
}

fn prop_spring_inverse(tau: f64) -> TestResult {
    if !tau.is_finite() || tau.abs() > 1e4 {
        return TestResult::discard();
    }
    let s = NonlinearSpring {
        k1: 30.0,
        k3: 5481.0,
        damping: 0.0,
    };
    let phi = s.deflection_for_torque(tau);
    TestResult::from_bool((s.torque(phi) - tau).abs() <= 1e-9 * (1.0 + tau.abs()))
}

fn prop_cable_inverse(f: f64) -> TestResult {
    if !f.is_finite() || f.abs() > 1e4 {
        return TestResult::discard();
    }
    let c = cable();
    let d = c.stretch_for_force(f);
    TestResult::from_bool((c.force(d) - f).abs() <= 1e-9 * (1.0 + f.abs()))
}

fn cable() -> Cable {
    Cable {
        pulley_radius: 0.015,
        stiffness: 8000.0,
        pretension: 4.0,
        damping: 0.0,
        slack_smoothing: 0.05,
    }
}

#[test]
fn cable_goes_slack_and_energy_is_force_potential() {
    let c = cable();
    let (t1, t2) = c.tensions(0.01); // kδ = 80 N >> T0: strand 2 slack
    assert!((0.0..1e-3).contains(&t2), "slack strand tension {t2}");
    assert!(t1 > 80.0);
    // Stiffness halves once one strand is slack.
    assert!((c.stiffness_at(0.0) - 16000.0).abs() < 1.0);
    assert!((c.stiffness_at(0.01) - 8000.0).abs() < 1.0);
    for d in [-0.01, -0.0004, 0.0, 0.0003, 0.002] {
        let h = 1e-8;
        let fd = (c.energy(d + h) - c.energy(d - h)) / (2.0 * h);
        assert!((fd - c.force(d)).abs() < 1e-4 * (1.0 + c.force(d).abs()));
    }
}

fn conservative(mut p: PlantParams) -> PlantParams {
    let strip = |j: &mut nsa_plant::joint::NsaJointParams| {
        j.motor.friction = Friction::NONE;
        j.motor.rotor_damping = 0.0;
        j.motor.reducer_damping = 0.0;
        j.motor.drum_damping = 0.0;
        j.spring.damping = 0.0;
        j.hysteresis = BoucWen::NONE;
        j.link_damping = 0.0;
        j.link_friction = Friction::NONE;
    };
    match &mut p {
        PlantParams::SingleJoint(s) => strip(&mut s.joint),
        PlantParams::Robot3dof(r) => {
            strip(&mut r.joint1);
            strip(&mut r.joint2);
            r.joint3.motor.friction = Friction::NONE;
            r.joint3.motor.rotor_damping = 0.0;
            r.joint3.motor.reducer_damping = 0.0;
            r.joint3.motor.drum_damping = 0.0;
            r.joint3.cable.damping = 0.0;
            r.joint3.link_damping = 0.0;
            r.joint3.link_friction = Friction::NONE;
            // A wider slack transition: the default 0.05 N corner is resolved only to first
            // order by any fixed step, which would hide a modelling error in the noise.
            r.joint3.cable.slack_smoothing = 2.0;
        }
    }
    p.set_integrator(Integrator::Rk4 { max_substep: 1e-4 });
    p
}

#[test]
fn energy_is_conserved_without_dissipation_or_input() {
    for (file, q0) in [
        ("nsa-joint.toml", vec![0.0]),
        ("robot-3dof.toml", vec![0.2, 0.3, 0.1]),
    ] {
        let params = conservative(PlantParams::load(&model(file)).expect("model"));
        let mut plant = Plant::new(&params).expect("plant");
        plant.set_rest_configuration(0.0, &q0).expect("rest");
        // Kick it: perturb the motor angles and velocities.
        let mut s = plant.state().to_vec();
        for j in 0..plant.n_joints() {
            s[1 + 5 * j] += 20.0;
            s[1 + 5 * j + 1] += 50.0;
            s[1 + 5 * j + 3] += 0.3;
        }
        plant.set_state(&s).expect("state");
        let e0 = plant.energy();
        let mut lo = e0;
        let mut hi = e0;
        for _ in 0..2000 {
            plant.advance(1e-3, &PlantInputs::default()).expect("step");
            let e = plant.energy();
            lo = lo.min(e);
            hi = hi.max(e);
        }
        let drift = (hi - lo) / e0.abs().max(1e-9);
        assert!(drift < 1e-5, "{file}: relative energy excursion {drift}");
        // And with dissipation the energy must decrease (the test can fail).
        let mut damped = Plant::new(&PlantParams::load(&model(file)).expect("model")).expect("p");
        damped.set_state(&s).expect("state");
        let e0 = damped.energy();
        for _ in 0..2000 {
            damped.advance(1e-3, &PlantInputs::default()).expect("step");
        }
        assert!(damped.energy() < e0);
    }
}

#[test]
fn state_round_trip_is_bitwise_exact_and_bad_inputs_are_errors() {
    let mut a = Plant::new(&robot_params()).expect("plant");
    a.set_rest_configuration(0.0, &[0.1, 0.2, 0.1])
        .expect("rest");
    let u = PlantInputs {
        motor_torque: [0.01, -0.02, 0.005],
        external: [0.0; 3],
    };
    for _ in 0..50 {
        a.advance(1e-3, &u).expect("step");
    }
    let saved = a.state().to_vec();
    let mut b = Plant::new(&robot_params()).expect("plant");
    b.set_state(&saved).expect("restore");
    for _ in 0..100 {
        a.advance(1e-3, &u).expect("step");
        b.advance(1e-3, &u).expect("step");
    }
    assert_eq!(
        a.state().iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        b.state().iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(a.encoders(), b.encoders());
    let bad = PlantInputs {
        motor_torque: [f64::NAN, 0.0, 0.0],
        external: [0.0; 3],
    };
    assert!(a.advance(1e-3, &bad).is_err());
    assert!(a.advance(0.0, &u).is_err());
    assert!(a.advance(f64::INFINITY, &u).is_err());
    assert!(a.set_state(&[0.0; 3]).is_err());
}

#[test]
fn any_step_size_and_dopri_agree_with_rk4() {
    let mut p = robot_params();
    let mut a = Plant::new(&p).expect("plant");
    a.set_rest_configuration(0.0, &[0.1, 0.2, 0.1])
        .expect("rest");
    let mut b = a.clone();
    p.set_integrator(Integrator::Dopri5 {
        rtol: 1e-10,
        atol: 1e-12,
        max_step: 1e-3,
    });
    let mut c = Plant::new(&p).expect("plant");
    c.set_state(a.state()).expect("state");
    let u = PlantInputs {
        motor_torque: [0.01, 0.02, 0.005],
        external: [0.0; 3],
    };
    for _ in 0..200 {
        a.advance(1e-3, &u).expect("step");
        c.advance(1e-3, &u).expect("step");
    }
    // Irregular steps adding up to the same 0.2 s.
    for _ in 0..100 {
        b.advance(0.7e-3, &u).expect("step");
        b.advance(1.3e-3, &u).expect("step");
    }
    for i in 1..a.state().len() {
        let scale = 1.0 + a.state()[i].abs();
        assert!(
            (a.state()[i] - c.state()[i]).abs() < 1e-6 * scale,
            "rk4 vs dopri at {i}"
        );
        assert!(
            (a.state()[i] - b.state()[i]).abs() < 1e-6 * scale,
            "h-independence at {i}"
        );
    }
}

#[test]
fn encoders_quantise_to_their_resolution() {
    let mut p = PlantParams::load(&model("nsa-joint.toml")).expect("model");
    if let PlantParams::SingleJoint(s) = &mut p {
        s.joint.encoder.noise_counts = 0.0;
    }
    let mut plant = Plant::new(&p).expect("plant");
    plant
        .set_rest_configuration(0.0, &[0.123456])
        .expect("rest");
    let r = plant.encoders();
    let res = std::f64::consts::TAU / 131072.0;
    assert!((r.link[0] - 0.123456).abs() <= res);
    assert!((r.link[0] / res - (r.link[0] / res).round()).abs() < 1e-6);
}

#[test]
fn friction_opposes_motion() {
    let f = Friction {
        coulomb: 1.0,
        static_level: 1.5,
        stribeck_velocity: 0.1,
        viscous: 0.2,
        smoothing_velocity: 0.01,
    };
    for v in [-3.0, -0.1, -0.01, 0.01, 0.05, 2.0] {
        assert!(f.force(v) * v > 0.0);
    }
    assert!(f.force(0.03) > f.force(0.5) - 0.2 * 0.5);
}

#[test]
fn bouc_wen_loop_is_bounded_and_dissipative() {
    let bw = BoucWen {
        k_h: 10.0,
        a: 1.0,
        beta: 60.0,
        gamma: 40.0,
    };
    // Drive φ = 0.05 sin(t) for a few cycles; integrate z with small Euler steps.
    let (mut z, h) = (0.0f64, 1e-4);
    let mut work = 0.0;
    let mut zmax: f64 = 0.0;
    let n = (4.0 * std::f64::consts::TAU / h) as usize;
    for k in 0..n {
        let t = k as f64 * h;
        let phid = 0.05 * t.cos();
        z += h * bw.rate(z, phid);
        zmax = zmax.max(z.abs());
        if t > std::f64::consts::TAU {
            work += bw.torque(z) * phid * h;
        }
    }
    assert!(zmax <= bw.a / (bw.beta + bw.gamma) + 1e-6, "|z| = {zmax}");
    assert!(zmax > 0.5 * bw.a / (bw.beta + bw.gamma));
    assert!(
        work > 0.0,
        "hysteresis must absorb energy over a cycle: {work}"
    );
}

#[test]
fn encoder_noise_is_deterministic_and_present() {
    let mut p = PlantParams::load(&model("nsa-joint.toml")).expect("model");
    if let PlantParams::SingleJoint(s) = &mut p {
        s.joint.encoder.noise_counts = 3.0;
    }
    let mut a = Plant::new(&p).expect("plant");
    a.set_rest_configuration(0.0, &[0.3]).expect("rest");
    let mut readings = Vec::new();
    for _ in 0..50 {
        readings.push(a.encoders());
        a.advance(1e-3, &PlantInputs::default()).expect("step");
    }
    let distinct: std::collections::BTreeSet<u64> =
        readings.iter().map(|r| r.link[0].to_bits()).collect();
    assert!(
        distinct.len() > 3,
        "noise should move the reading between counts"
    );
    let mut b = Plant::new(&p).expect("plant");
    b.set_rest_configuration(0.0, &[0.3]).expect("rest");
    for r in &readings {
        assert_eq!(*r, b.encoders());
        b.advance(1e-3, &PlantInputs::default()).expect("step");
    }
}

/// Times and steps that differ from a whole number of nanoseconds only in the last bits (an
/// accumulated clock, a step computed as a difference of grid times) snap to it; others are
/// kept; the noise period of such a time is the intended one.
#[test]
fn last_bit_time_differences_snap_and_index_the_same_noise_period() {
    use nsa_plant::encoder::noise_index;
    use nsa_plant::integrate::snap_time;
    let mut acc = 0.0f64;
    for _ in 0..12_000 {
        acc += 1e-3;
    }
    assert_ne!(acc, 12.0, "the accumulated clock is off in the last bits");
    assert_eq!(snap_time(acc), 12.0);
    let diff = 8.801 - 8.8;
    assert_ne!(diff, 1e-3);
    assert_eq!(snap_time(diff), 1e-3);
    for x in [1e-3, 0.5, 12.0, 1e-9] {
        assert_eq!(
            snap_time(x).to_bits(),
            x.to_bits(),
            "{x} is kept bit for bit"
        );
    }
    let third = 1.0 / 3000.0;
    assert_eq!(
        snap_time(third),
        third,
        "not a whole number of ns: used as given"
    );
    assert_eq!(noise_index(acc, 1e-3), 12_000);
    assert_eq!(noise_index(12.0, 1e-3), 12_000);
    assert_eq!(noise_index(12.0005, 1e-3), 12_000, "held within the period");
    assert_eq!(noise_index(12.001 - 1e-15, 1e-3), 12_001);
}

#[test]
fn closed_form_robot_terms_are_bitwise_the_generic_formulas() {
    let m = masses();
    for (q, qd) in configs(2000) {
        let (diag, bias) = m.diagonal_and_bias(&q, &qd);
        let mm = m.mass_matrix(&q);
        let generic = -m.coriolis(&q, &qd) * nalgebra::Vector3::from(qd) - m.gravity_vector(&q);
        for i in 0..3 {
            assert_eq!(diag[i].to_bits(), mm[(i, i)].to_bits(), "M_{i}{i} at {q:?}");
            assert_eq!(
                bias[i].to_bits(),
                generic[i].to_bits(),
                "bias[{i}] at q = {q:?}, qd = {qd:?}: {} vs {}",
                bias[i],
                generic[i]
            );
        }
    }
}

/// The plant's right-hand side of the robot against the same equations written with the
/// generic formulas (C(q, q̇) from all Christoffel symbols, a Cholesky solve of M(q)): the
/// closed forms and the diagonal solve must not change a single bit of any experiment.
#[test]
fn robot_derivative_is_bitwise_the_generic_formula() {
    let params = robot_params();
    let plant = Plant::new(&params).unwrap();
    let m = masses();
    let mut s = 99u64;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for _ in 0..2000 {
        let mut x = [0.0; 15];
        for i in 0..3 {
            x[5 * i] = 30.0 * next();
            x[5 * i + 1] = 40.0 * next();
            x[5 * i + 2] = if i == 2 { 0.12 + 0.1 * next() } else { next() };
            x[5 * i + 3] = 0.5 * next();
            x[5 * i + 4] = 0.01 * next();
        }
        let u = PlantInputs {
            motor_torque: [0.3 * next(), 0.3 * next(), 0.3 * next()],
            external: [0.1 * next(), 0.1 * next(), next()],
        };
        let mut dx = [0.0; 15];
        plant.derivative(&x, &u, &mut dx);
        // The generic formula.
        let q = [x[2], x[7], x[12]];
        let qd = [x[3], x[8], x[13]];
        let mut rhs = -m.coriolis(&q, &qd) * nalgebra::Vector3::from(qd) - m.gravity_vector(&q);
        let mut want = [0.0; 15];
        for i in 0..3 {
            let j = plant.joint(i);
            let b = 5 * i;
            let f = j.drive_factor();
            let phi = f * x[b] - x[b + 2];
            let phi_dot = f * x[b + 1] - x[b + 3];
            let tau_k = j.coupling.torque(phi, phi_dot, x[b + 4]);
            want[b] = x[b + 1];
            want[b + 1] = j.motor_acceleration(u.motor_torque[i], x[b + 1], tau_k);
            want[b + 2] = x[b + 3];
            want[b + 4] = j.coupling.hysteresis_rate(x[b + 4], phi_dot);
            rhs[i] += tau_k - j.link_dissipation(qd[i]) - u.external[i];
        }
        let qdd = m.mass_matrix(&q).cholesky().unwrap().solve(&rhs);
        want[3] = qdd[0];
        want[8] = qdd[1];
        want[13] = qdd[2];
        for k in 0..15 {
            assert_eq!(dx[k].to_bits(), want[k].to_bits(), "dx[{k}] at {x:?}");
        }
    }
}

/// `Friction::force` skips exp and tanh where their value is exact (+0 and ±1); it must be
/// bitwise the plain formula everywhere, at the thresholds and around them too, for the
/// models' friction laws and for awkward ones (F_c a power of two, F_s < F_c, F_c = 0,
/// F_s = F_c, F_s ≫ F_c).
#[test]
fn friction_shortcuts_are_bitwise_the_plain_formula() {
    let law = |coulomb: f64, static_level: f64, stribeck_velocity: f64, smoothing_velocity: f64| {
        Friction {
            coulomb,
            static_level,
            stribeck_velocity,
            viscous: 1e-6,
            smoothing_velocity,
        }
    };
    let laws = [
        law(2e-3, 3e-3, 1.0, 0.5),
        law(0.02, 0.03, 0.05, 0.005),
        law(0.5, 0.8, 0.01, 0.002),
        law(0.0078125, 0.0118, 0.3, 0.01),
        law(0.25, 0.125, 0.2, 0.01),
        law(0.0, 0.01, 0.1, 0.01),
        law(0.04, 0.04, 0.1, 0.01),
        law(1e-6, 50.0, 0.1, 0.01),
        Friction::NONE,
    ];
    for f in laws {
        let plain = |v: f64| {
            let r = v / f.stribeck_velocity;
            let level = f.coulomb + (f.static_level - f.coulomb) * (-r * r).exp();
            level * (v / f.smoothing_velocity).tanh() + f.viscous * v
        };
        let mut vs = vec![
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MAX,
            f64::MIN_POSITIVE,
        ];
        // Where tanh's shortcut starts (|v/eps| = 22), where exp underflows (-r^2 = -746),
        // and where the Stribeck term stops changing F_c by rounding (r^2 = m ln 2 for
        // m = 20..120; a shortcut there was tried and was slower), each approached bit by bit.
        let mut centres = vec![
            22.0 * f.smoothing_velocity,
            746f64.sqrt() * f.stribeck_velocity,
        ];
        for m in 20..120 {
            centres.push((m as f64 * std::f64::consts::LN_2).sqrt() * f.stribeck_velocity);
        }
        for centre in centres {
            let mut lo = centre;
            let mut hi = centre;
            for _ in 0..300 {
                vs.extend([lo, hi, -lo, -hi]);
                lo = f64::from_bits(lo.to_bits() - 1);
                hi = f64::from_bits(hi.to_bits() + 1);
            }
        }
        // A geometric sweep from 1e-6 v_s to 100 v_s.
        for k in 0..=20_000 {
            let v = f.stribeck_velocity * 1e-6 * 10f64.powf(8.0 * k as f64 / 20_000.0);
            vs.extend([v, -v]);
        }
        for v in vs {
            assert_eq!(
                f.force(v).to_bits(),
                plain(v).to_bits(),
                "{f:?}, v = {v:e}: {} vs {}",
                f.force(v),
                plain(v)
            );
        }
        assert!(f.force(f64::NAN).is_nan());
    }
}

/// The robot's joints 1 (NSA) and 3 (cable) from the shipped model.
fn robot_joints() -> (
    nsa_plant::joint::NsaJointParams,
    nsa_plant::joint::CableJointParams,
) {
    match robot_params() {
        PlantParams::Robot3dof(r) => (r.joint1, r.joint3),
        _ => panic!("robot file is not a robot"),
    }
}

/// Eq. (6)-(7) and the drive/link formulas of `joint.rs` against values computed by hand here
/// (caught mutants of the mutation benchmark: `ratio` with + for *, `j_eq` constant,
/// `validate` returning Ok).
#[test]
fn motor_drive_and_joint_formulas_match_eq_6_7_by_hand() {
    use nsa_plant::joint::{Joint, MotorDrive};
    let m = MotorDrive {
        rotor_inertia: 2.0,
        reducer_inertia: 9.0,
        drum_inertia: 450.0,
        rotor_damping: 0.5,
        reducer_damping: 18.0,
        drum_damping: 675.0,
        r1: 3.0,
        r2: 5.0,
        torque_limit: 1.5,
        friction: Friction::NONE,
    };
    assert_eq!(m.ratio(), 15.0);
    // J_eq = 2 + 9/9 + 450/225 = 5, b_eq = 0.5 + 18/9 + 675/225 = 5.5.
    assert_eq!(m.j_eq(), 5.0);
    assert_eq!(m.b_eq(), 5.5);
    assert_eq!(
        [m.saturate(2.0), m.saturate(-2.0), m.saturate(0.25)],
        [1.5, -1.5, 0.25]
    );
    m.validate("m").unwrap();
    for (field, bad) in [
        (
            "rotor_inertia",
            MotorDrive {
                rotor_inertia: 0.0,
                ..m
            },
        ),
        (
            "reducer_inertia",
            MotorDrive {
                reducer_inertia: -1.0,
                ..m
            },
        ),
        (
            "drum_inertia",
            MotorDrive {
                drum_inertia: f64::NAN,
                ..m
            },
        ),
        (
            "rotor_damping",
            MotorDrive {
                rotor_damping: -1.0,
                ..m
            },
        ),
        (
            "reducer_damping",
            MotorDrive {
                reducer_damping: -1.0,
                ..m
            },
        ),
        (
            "drum_damping",
            MotorDrive {
                drum_damping: -1.0,
                ..m
            },
        ),
        ("r1", MotorDrive { r1: 0.0, ..m }),
        ("r2", MotorDrive { r2: -2.0, ..m }),
        (
            "torque_limit",
            MotorDrive {
                torque_limit: 0.0,
                ..m
            },
        ),
    ] {
        let e = bad.validate("m").unwrap_err().to_string();
        assert!(e.contains(&format!("`m.{field}`")), "{field}: {e}");
    }

    let (nsa, cab) = robot_joints();
    let mut p = nsa;
    p.motor = m;
    let j = Joint::from_nsa(&p, "j1").unwrap();
    assert!(!j.prismatic);
    assert_eq!(j.coupling.lever(), 1.0);
    assert_eq!(j.drive_factor(), 1.0 / 15.0);
    assert_eq!(j.deflection(30.0, 0.5), 1.5);
    // (sat(2) - b_eq 2 - 0 - tau_k/15)/J_eq with tau_k = 15: (1.5 - 11 - 1)/5.
    assert_eq!(j.motor_acceleration(2.0, 2.0, 15.0), -2.1);
    let v = 0.3;
    assert_eq!(
        j.link_dissipation(v),
        p.link_damping * v + p.link_friction.force(v)
    );
    let (phi, phi_dot, z) = (0.05, 0.4, 0.2);
    let s = p.spring;
    assert_eq!(
        j.coupling.torque(phi, phi_dot, z),
        s.k1 * phi + s.k3 * phi * phi * phi + s.damping * phi_dot + p.hysteresis.k_h * z
    );
    assert_eq!(j.coupling.static_torque(phi), s.torque(phi));
    assert_eq!(j.coupling.stiffness(phi), s.k1 + 3.0 * s.k3 * phi * phi);
    assert_eq!(j.coupling.energy(phi), s.energy(phi));
    assert_eq!(
        j.coupling.hysteresis_rate(z, phi_dot),
        p.hysteresis.rate(z, phi_dot)
    );
    assert!(
        (j.coupling
            .static_torque(j.coupling.deflection_for_torque(3.0))
            - 3.0)
            .abs()
            < 1e-12
    );
    for (what, bad) in [
        ("j1.spring.k1", {
            let mut b = p;
            b.spring.k1 = 0.0;
            b
        }),
        ("j1.motor.r2", {
            let mut b = p;
            b.motor.r2 = 0.0;
            b
        }),
        ("j1.link_damping", {
            let mut b = p;
            b.link_damping = -1.0;
            b
        }),
    ] {
        let e = Joint::from_nsa(&bad, "j1").unwrap_err().to_string();
        assert!(e.contains(what), "{what}: {e}");
    }

    let jc = Joint::from_cable(&cab, "j3").unwrap();
    assert!(jc.prismatic);
    let r = cab.cable.pulley_radius;
    assert_eq!(jc.coupling.lever(), r);
    assert_eq!(jc.drive_factor(), r / cab.motor.ratio());
    assert_eq!(jc.coupling.hysteresis_rate(0.3, 1.0), 0.0);
    assert_eq!(
        jc.coupling.torque(0.001, 0.1, 0.7),
        cab.cable.force_with_damping(0.001, 0.1)
    );
    assert_eq!(jc.coupling.static_torque(0.001), cab.cable.force(0.001));
    assert_eq!(jc.coupling.stiffness(0.001), cab.cable.stiffness_at(0.001));
    assert_eq!(jc.coupling.energy(0.001), cab.cable.energy(0.001));
    let f = jc.coupling.deflection_for_torque(10.0);
    assert!((cab.cable.force(f) - 10.0).abs() < 1e-9);
    let mut bc = cab;
    bc.cable.stiffness = 0.0;
    let e = Joint::from_cable(&bc, "j3").unwrap_err().to_string();
    assert!(e.contains("j3.cable"), "{e}");
}

/// The spring of `spring.rs` against hand values (k1 = 2, k3 = 8).
#[test]
fn spring_formulas_match_by_hand() {
    let s = NonlinearSpring {
        k1: 2.0,
        k3: 8.0,
        damping: 0.25,
    };
    // φ = 0.5: τ = 1 + 1 = 2, k = 2 + 6 = 8, U = 0.25 + 0.125 = 0.375.
    assert_eq!(s.torque(0.5), 2.0);
    assert_eq!(s.torque(-0.5), -2.0);
    assert_eq!(s.stiffness(0.5), 8.0);
    assert_eq!(s.stiffness(-0.5), 8.0);
    assert_eq!(s.energy(0.5), 0.375);
    assert_eq!(s.torque_with_damping(0.5, 4.0), 3.0);
    for tau in [2.0, -2.0, 1e-9, 0.0, 123.0] {
        let phi = s.deflection_for_torque(tau);
        assert!(
            (s.torque(phi) - tau).abs() <= 1e-14 * (1.0 + tau.abs()),
            "{tau}: {phi}"
        );
    }
    assert_eq!(s.deflection_for_torque(2.0), 0.5);
    let lin = NonlinearSpring { k3: 0.0, ..s };
    assert_eq!(lin.deflection_for_torque(3.0), 1.5);
    // A torque near the top of the f64 range still has the finite deflection τ/k1 (a start
    // τ·k1 for the Newton steps would overflow to ∞ and end in NaN).
    assert_eq!(lin.deflection_for_torque(1e308), 5e307);
    assert_eq!(lin.deflection_for_torque(-1e308), -5e307);
    assert_eq!(s.deflection_for_torque(f64::INFINITY), f64::INFINITY);
    assert!(s.deflection_for_torque(f64::NAN).is_nan());
    s.validate("sp").unwrap();
    for (field, bad) in [
        ("k1", NonlinearSpring { k1: 0.0, ..s }),
        ("k3", NonlinearSpring { k3: -1.0, ..s }),
        (
            "damping",
            NonlinearSpring {
                damping: f64::NAN,
                ..s
            },
        ),
    ] {
        let e = bad.validate("sp").unwrap_err().to_string();
        assert!(e.contains(&format!("`sp.{field}`")), "{field}: {e}");
    }
}
