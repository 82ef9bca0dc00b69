//! The describing-function prediction and the reduced loop (`nsa_experiment::describing`),
//! from the model files alone.

use std::path::PathBuf;

use nsa_experiment::describing::{self, saturation_df, DfOptions};
use nsa_experiment::Experiment;

fn robot() -> Experiment {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/robot-circle.toml");
    Experiment::load(&p).expect("load")
}

/// Hand values: N(X) = 1 up to the limit; at X = 2·limit, (2/π)(asin ½ + ½·√¾) = 0.60900;
/// for X ≫ limit, 4·limit/(πX). Fails with asin and the root swapped, or the factor 2/π off.
#[test]
fn saturation_describing_function_matches_hand_values() {
    assert_eq!(saturation_df(0.2, 0.3), 1.0);
    assert_eq!(saturation_df(0.3, 0.3), 1.0);
    let v = std::f64::consts::FRAC_2_PI * (0.5f64.asin() + 0.5 * 0.75f64.sqrt());
    assert!((saturation_df(0.6, 0.3) - v).abs() < 1e-15);
    assert!((v - 0.60900).abs() < 1e-5);
    let big = saturation_df(3000.0, 0.3);
    assert!((big / (4.0 * 0.3 / (std::f64::consts::PI * 3000.0)) - 1.0).abs() < 1e-6);
}

/// The reduced loop of joint 2 at the circle's heavy configuration is bistable as the robot
/// is: small signals are stable (spectral radius < 1) and it recovers from 10 mrad; from
/// 40 mrad it ends in a saturated cycle of 5–8 Hz. With the controller's spring inverse
/// linear (its tangent) the same 40 mrad recovers: the NSA curve is needed in the reduced
/// loop too. Fails with the clamp or the torque limit left out of the reduced loop, or a
/// feedback sign flipped in the linear model (the small-signal loop is then unstable).
#[test]
fn the_reduced_loop_is_bistable_and_needs_the_nsa_inverse() {
    let exp = robot();
    let law = exp.law("tsm").expect("law");
    let q0 = exp.reference.sample(4.0).expect("ref").q;
    let opts = DfOptions {
        chi_terms: false,
        ..DfOptions::default()
    };
    let p = describing::predict(&exp, &law, 1, q0, &opts).expect("predict");
    assert!(
        p.small_signal_spectral_radius < 1.0,
        "{}",
        p.small_signal_spectral_radius
    );
    let tail = |off: f64, o: &DfOptions| {
        let r = describing::reduced_run(&exp, &law, 1, q0, off, 12.0, o).expect("run");
        let t = &r[9000..];
        let (lo, hi) = t
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x[0]), b.max(x[0]))
            });
        let mean = t.iter().map(|x| x[0]).sum::<f64>() / t.len() as f64;
        let crossings = t
            .windows(2)
            .filter(|p| (p[0][0] - mean).signum() != (p[1][0] - mean).signum())
            .count();
        (0.5 * (hi - lo), crossings as f64 / 6.0)
    };
    let (small, _) = tail(0.01, &opts);
    assert!(small < 1e-3, "from 10 mrad: ±{small}");
    let (big, f) = tail(0.04, &opts);
    assert!(
        big > 0.03 && (5.0..8.0).contains(&f),
        "from 40 mrad: ±{big} at {f} Hz"
    );
    let linear = DfOptions {
        spring_inverse: false,
        ..opts
    };
    let (lin, _) = tail(0.04, &linear);
    assert!(lin < 1e-3, "linear inverse from 40 mrad: ±{lin}");
}

/// The harmonic balance with the χ terms at the circle's light configuration has a stable
/// cycle between 7 and 10 Hz whose link error is 10–40 mrad (first harmonic), and an unstable
/// smaller one: the threshold between the two attractors. Fails with the χ gains left at β
/// (the stable cycle is then not found) or the stability test inverted.
#[test]
fn the_harmonic_balance_has_a_stable_and_an_unstable_cycle() {
    let exp = robot();
    let law = exp.law("tsm").expect("law");
    let q0 = exp.reference.sample(6.0).expect("ref").q;
    let p = describing::predict(&exp, &law, 1, q0, &DfOptions::default()).expect("predict");
    let stable: Vec<_> = p.solutions.iter().filter(|s| s.stable).collect();
    assert_eq!(stable.len(), 1, "{:?}", p.solutions);
    let s = stable[0];
    assert!((7.0..10.0).contains(&s.frequency_hz), "{s:?}");
    assert!((0.01..0.04).contains(&s.error_amplitude), "{s:?}");
    assert!(
        p.solutions
            .iter()
            .any(|u| !u.stable && u.error_amplitude < s.error_amplitude),
        "{:?}",
        p.solutions
    );
}

/// The Bouc–Wen describing function at its two ends, by hand: for a small deflection the loop
/// is its initial slope (n_r = k_h A, no area); for a deflection far above the loop's scale
/// 1/(β + γ) the torque is a relay of height k_h A/(β + γ) switching with φ̇, whose first
/// harmonic is in quadrature: n_q = 4 k_h A/((β + γ) π Φ), n_r → 0.
#[test]
fn bouc_wen_describing_function_matches_its_hand_limits() {
    let h = nsa_plant::hysteresis::BoucWen {
        k_h: 10.0,
        a: 1.0,
        beta: 60.0,
        gamma: 40.0,
    };
    let (nr, nq) = describing::bouc_wen_df(&h, 1e-6);
    assert!((nr / 10.0 - 1.0).abs() < 1e-3, "n_r {nr}");
    assert!(nq.abs() < 1e-3 * nr, "n_q {nq}");
    let big = 2.0;
    let (nr, nq) = describing::bouc_wen_df(&h, big);
    let relay = 4.0 * 10.0 * 1.0 / (100.0 * std::f64::consts::PI * big);
    assert!((nq / relay - 1.0).abs() < 0.02, "n_q {nq} against {relay}");
    assert!(nr.abs() < 0.1 * nq, "n_r {nr}");
    // Dissipative at every amplitude: the torque leads the deflection (n_q > 0).
    for amp in [1e-4, 1e-3, 1e-2, 1e-1] {
        assert!(describing::bouc_wen_df(&h, amp).1 > 0.0, "{amp}");
    }
}
