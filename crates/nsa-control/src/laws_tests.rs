//! Unit tests of each outer law through [`Controller::compute_with_reference`] on the
//! single-joint rig (`models/nsa-joint.toml`) with the gains of
//! `models/single-joint-sine.toml`: zero error gives zero correction, a positive error
//! e = θ_exp − θ_l gives a correction that raises θ_l (the printed Eq. (15), kept as
//! `tsm-paper-literal`, pushes the other way: the sign error the corrected law fixes), the
//! command is odd in the error, and a large error saturates at ±τ_max, keeping its sign.

use crate::controller::{Controller, ControllerConfig, OuterLaw, OuterLawSpec};
use crate::{ControlModel, EstimatorParams, InnerGains, RefSample, Reference, ReferenceSpec};
use nsa_plant::{EncoderReadings, PlantParams};

const EXPERIMENT: &str = include_str!("../../../models/single-joint-sine.toml");
const PLANT: &str = include_str!("../../../models/nsa-joint.toml");

/// The experiment file's controller `name` as a validated law (its `name` key dropped).
fn law(name: &str) -> OuterLaw {
    let exp: toml::Table = toml::from_str(EXPERIMENT).expect("experiment file");
    let mut c = exp["controllers"]
        .as_array()
        .expect("controllers")
        .iter()
        .find(|c| c["name"].as_str() == Some(name))
        .unwrap_or_else(|| panic!("no controller {name}"))
        .as_table()
        .expect("table")
        .clone();
    c.remove("name");
    let spec: OuterLawSpec = toml::Value::Table(c).try_into().expect("law spec");
    OuterLaw::from_spec(&spec, 1).expect("valid law")
}

fn controller(name: &str) -> Controller {
    let exp: toml::Table = toml::from_str(EXPERIMENT).expect("experiment file");
    let inner: InnerGains = exp["inner"].clone().try_into().expect("inner");
    let estimator: EstimatorParams = exp["estimator"].clone().try_into().expect("estimator");
    let params = PlantParams::from_toml_str(PLANT, "models/nsa-joint.toml").expect("plant");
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
    let config = ControllerConfig {
        ts: 1e-3,
        law: law(name),
        inner,
        estimator,
    };
    Controller::new(config, model, reference).expect("controller")
}

const LAWS: [&str; 5] = [
    "tsm",
    "tsm-paper-literal",
    "tsm-aware",
    "pd-cascade",
    "pd-paper",
];

/// The first sample with the joint at rest at θ_l = 0 (motor at 0, spring relaxed) and the
/// reference at `e` with no velocity or acceleration: error e, ė = 0.
fn first_sample(c: &Controller, e: f64) -> crate::ControlOutput {
    let y = EncoderReadings {
        n_joints: 1,
        motor: [0.0; 3],
        link: [0.0; 3],
    };
    let r = RefSample {
        q: [e, 0.0, 0.0],
        qd: [0.0; 3],
        qdd: [0.0; 3],
        p: None,
    };
    c.compute_with_reference(0.0, &y, &r).expect("compute").0
}

#[test]
fn the_laws_are_the_ones_named() {
    for name in LAWS {
        assert_eq!(controller(name).config().law.name(), name);
    }
}

#[test]
fn zero_error_gives_zero_correction() {
    for name in LAWS {
        let out = first_sample(&controller(name), 0.0);
        let d = out.diagnostics;
        assert_eq!(d.e[0], 0.0, "{name}");
        assert_eq!(d.s[0], 0.0, "{name}: s");
        assert_eq!(d.tau_k_star[0], 0.0, "{name}: tau_k*");
        assert_eq!(out.motor_torque[0], 0.0, "{name}: tau_m");
        assert!(!d.saturated[0], "{name}");
    }
}

#[test]
fn a_positive_error_raises_the_link_except_in_the_printed_law() {
    let e = 1e-6;
    for name in LAWS {
        let out = first_sample(&controller(name), e);
        let d = out.diagnostics;
        assert!(!d.saturated[0], "{name}: a small error saturates");
        match name {
            // The corrected TSM and the cascade PD command a spring torque that pulls the
            // link toward the reference, and the motor turns that way to deliver it.
            "tsm" | "tsm-aware" | "pd-cascade" => {
                assert!(
                    d.tau_k_star[0] > 0.0,
                    "{name}: tau_k* = {}",
                    d.tau_k_star[0]
                );
                assert!(
                    out.motor_torque[0] > 0.0,
                    "{name}: tau_m = {}",
                    out.motor_torque[0]
                );
            }
            "pd-paper" => {
                assert!(
                    out.motor_torque[0] > 0.0,
                    "{name}: tau_m = {}",
                    out.motor_torque[0]
                );
            }
            // Eq. (15) as printed: −α̃s − β̃ sig(s)^ρ with s > 0 drives the link away.
            "tsm-paper-literal" => {
                assert!(d.s[0] > 0.0);
                assert!(
                    out.motor_torque[0] < 0.0,
                    "{name}: tau_m = {}",
                    out.motor_torque[0]
                );
            }
            _ => unreachable!(),
        }
        if name.starts_with("tsm") {
            assert!(d.s[0] > 0.0, "{name}: s = {}", d.s[0]);
        }
    }
}

#[test]
fn the_command_is_odd_in_the_error() {
    for name in LAWS {
        for e in [1e-4, 1e-2, 0.3] {
            let c = controller(name);
            let (p, m) = (first_sample(&c, e), first_sample(&c, -e));
            assert_eq!(p.motor_torque[0], -m.motor_torque[0], "{name}, e = {e}");
            assert_eq!(p.diagnostics.s[0], -m.diagnostics.s[0], "{name}, e = {e}");
        }
    }
}

#[test]
fn a_large_error_saturates_at_the_torque_limit_with_its_sign() {
    for name in LAWS {
        let c = controller(name);
        let limit = c.model().drives[0].torque_limit;
        assert!(limit > 0.0);
        for e in [100.0, -100.0] {
            let out = first_sample(&c, e);
            let d = out.diagnostics;
            assert!(d.saturated[0], "{name}, e = {e}");
            assert!(d.tau_m_unsaturated[0].abs() > limit, "{name}, e = {e}");
            assert_eq!(
                out.motor_torque[0],
                limit.copysign(d.tau_m_unsaturated[0]),
                "{name}, e = {e}"
            );
            let raising = name != "tsm-paper-literal";
            assert_eq!(
                out.motor_torque[0] > 0.0,
                (e > 0.0) == raising,
                "{name}, e = {e}"
            );
        }
    }
}

/// On the rig at rest (operating point: zero torque, the soft end of the hardening curve)
/// the actuator-aware law demands the exact inverse of the corrected TSM's τ_k*, the linear
/// step k1⁻¹ τ_k* being the larger one; it reports as τ_k* the spring torque of the
/// deflection it demands.
#[test]
fn the_aware_law_takes_the_smaller_deflection_step() {
    let (aware, tsm) = (controller("tsm-aware"), controller("tsm"));
    let dr = aware.model().drives[0];
    let k1 = dr.coupling.stiffness(0.0);
    for e in [0.02, -0.02, 0.3] {
        let a = first_sample(&aware, e).diagnostics;
        let t = first_sample(&tsm, e).diagnostics;
        assert_eq!(a.s[0], t.s[0], "the same surface");
        assert_eq!(a.phi_star[0], t.phi_star[0], "e = {e}");
        assert!(
            (t.tau_k_star[0] / k1).abs() >= t.phi_star[0].abs(),
            "e = {e}"
        );
        assert_eq!(a.tau_k_star[0], dr.coupling.static_torque(a.phi_star[0]));
    }
}

/// From a loaded operating point toward zero torque the linear step is the smaller one.
#[test]
fn toward_the_soft_end_the_aware_law_steps_linearly() {
    let dr = controller("tsm-aware").model().drives[0];
    let (tau_ff, tau) = (0.5, -0.1);
    let phi_ff = dr.coupling.deflection_for_torque(tau_ff);
    let k = dr.coupling.stiffness(phi_ff);
    let (phi, _) = crate::inner::scheduled_deflection(&dr, tau, tau_ff);
    assert_eq!(phi, phi_ff + (tau - tau_ff) / k);
    assert!((phi - phi_ff).abs() < (dr.coupling.deflection_for_torque(tau) - phi_ff).abs());
}

/// τ_I integrates s unless a saturation downstream pushes the same way: the motor command
/// or the inner loop's position term beyond τ_max in the direction of s holds it; either
/// beyond τ_max against s, or within it, lets it integrate.
#[test]
fn the_integral_holds_while_the_motor_or_the_inner_clamp_saturates_with_s() {
    let c = controller("tsm-aware");
    let dr = c.model().drives[0];
    let OuterLaw::Tsm { params, .. } = c.config().law else {
        panic!("tsm-aware is a TSM");
    };
    let p = params[0];
    let (tau_i, s) = (0.01, 0.02);
    let step = |u: (f64, f64)| crate::aware::integrate(&p, &dr, tau_i, (s, 1e-3, 1e-3), u);
    let lim = dr.torque_limit;
    let free = step((0.0, 0.0));
    assert!(free > tau_i, "{free}");
    assert_eq!(step((1.5 * lim, 0.0)), tau_i);
    assert_eq!(step((0.0, 1.5 * lim)), tau_i);
    assert_eq!(step((-1.5 * lim, -1.5 * lim)), free);
    assert_eq!(step((0.5 * lim, 0.99 * lim)), free);
}
