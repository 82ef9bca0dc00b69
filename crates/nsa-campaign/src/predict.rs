//! The a-priori ultimate bound on |s| of a case (`predicted_s_bound`), from the verification
//! crate's closed forms and the case's **declared** factors only: computed before the run,
//! never from it.
//!
//! Per joint i of a corrected-mode TSM law, `nsa_verification::perturbation::bound` (the
//! perturbation mapping of Eq. (24)–(34), re-derived for the law we implement) is fed with
//! * the inertia error μ = |J/Ĵ − 1| of the case (link_inertia times the experiment's factor;
//!   on the robot the payload factor too, μ = max(|L − 1|, |L·P − 1|)), Ĵ the nominal link
//!   inertia at the start configuration (M_ii(q0) on the robot);
//! * the damping error |b − b̂| and b_max of the case;
//! * τ̄_d = the declared disturbance (bias + amplitude) plus the real link friction's static
//!   level (friction is not in the controller's model);
//! * the reference bounds max|θ̈_exp|, max|θ⃛_exp| (sampled on the run's grid; the jerk by
//!   differences), and, for the state magnitudes the mapping needs, the values on the
//!   reference: Θ̇ = max|θ̇_exp|, Θ̈ = max|θ̈_exp|, Ė = Ë = |ë*| = ē_τ = 0.
//!
//! The last line is the assumption that makes the bound a priori: the loop tracks well
//! enough that the error's own terms (intersample change of αė, the surface-gain change, the
//! inner loop's spring-torque error) are negligible. The bound then is
//! `SaturatedLaw::sampled_band` (Eq. (16), the reaching law we implement) with the gain
//! interval [k_min, k_max] of the mapping, or `PowerLaw::quasi_sliding_band` for the power
//! law of Eq. (14). Neither the robot's coupling nor the gravity-model error of a mass
//! mismatch, nor velocity-estimation and quantisation noise, is in it: a case whose max |s|
//! exceeds it shows what those omitted terms are worth (the report counts them). A law or a
//! case outside the closed forms' conditions (paper-literal mode, μ ≥ 1, a sampled map that is
//! not monotone) has no bound: null.

use nsa_control::{OuterLaw, ReachingLaw, TsmMode};
use nsa_experiment::Experiment;
use nsa_plant::PlantParams;
use nsa_verification::perturbation::{self, AprioriBounds, StateBounds, SurfaceGains};
use nsa_verification::predictions::{PowerLaw, SaturatedLaw};

/// Bounds of the reference over the run, per joint: (max|q̇|, max|q̈|, max|q⃛|).
pub fn reference_bounds(exp: &Experiment) -> Vec<(f64, f64, f64)> {
    let n = exp.n_joints();
    let ts = exp.file.ts;
    let mut out = vec![(0.0f64, 0.0f64, 0.0f64); n];
    let mut prev: Option<[f64; 3]> = None;
    for k in 0..=exp.n_samples() {
        let t = exp.file.t0 + k as f64 * ts;
        let Ok(r) = exp.reference.sample(t) else {
            continue;
        };
        for i in 0..n {
            out[i].0 = out[i].0.max(r.qd[i].abs());
            out[i].1 = out[i].1.max(r.qdd[i].abs());
            if let Some(p) = prev {
                out[i].2 = out[i].2.max(((r.qdd[i] - p[i]) / ts).abs());
            }
        }
        prev = Some(r.qdd);
    }
    out
}

/// Nominal link inertia per joint at the start configuration, link damping and link friction
/// static level per joint of the nominal plant.
fn joint_data(exp: &Experiment) -> Vec<(f64, f64, f64)> {
    match &exp.nominal {
        PlantParams::SingleJoint(s) => vec![(
            s.link_inertia,
            s.joint.link_damping,
            s.joint.link_friction.static_level,
        )],
        PlantParams::Robot3dof(r) => {
            let q0 = exp
                .reference
                .sample(exp.file.t0)
                .map(|x| x.q)
                .unwrap_or([0.0; 3]);
            let m = r.masses.mass_matrix(&q0);
            vec![
                (
                    m[(0, 0)],
                    r.joint1.link_damping,
                    r.joint1.link_friction.static_level,
                ),
                (
                    m[(1, 1)],
                    r.joint2.link_damping,
                    r.joint2.link_friction.static_level,
                ),
                (
                    m[(2, 2)],
                    r.joint3.link_damping,
                    r.joint3.link_friction.static_level,
                ),
            ]
        }
    }
}

/// The a-priori bound per joint for `law` on the case experiment `exp` (see the module doc);
/// `refb` from [`reference_bounds`] (the same for every case of a campaign).
pub fn predicted_s_bound(
    exp: &Experiment,
    law: &OuterLaw,
    refb: &[(f64, f64, f64)],
) -> Option<Vec<f64>> {
    let OuterLaw::Tsm {
        params,
        mode,
        reaching,
    } = law
    else {
        return None;
    };
    if *mode != TsmMode::Corrected {
        return None;
    }
    let m = exp.file.mismatch;
    let robot = matches!(exp.nominal, PlantParams::Robot3dof(_));
    let mu = if robot {
        (m.link_inertia - 1.0)
            .abs()
            .max((m.link_inertia * m.payload - 1.0).abs())
    } else {
        (m.link_inertia - 1.0).abs()
    };
    let dist = exp.file.disturbance.as_ref();
    let mut out = Vec::new();
    for (i, (j_nom, b_nom, fric)) in joint_data(exp).into_iter().enumerate() {
        let p = params[i];
        let d_i = dist.map_or(0.0, |d| {
            d.bias.get(i).copied().unwrap_or(0.0).abs()
                + d.amplitude.get(i).copied().unwrap_or(0.0).abs()
        });
        let (qd_max, qdd_max, jerk_max) = refb[i];
        let ap = AprioriBounds {
            ts: exp.file.ts,
            inertia_nominal: j_nom,
            inertia_rel_error: mu,
            damping_abs_error: b_nom * (m.link_damping - 1.0).abs(),
            damping_max: b_nom * m.link_damping.max(1.0),
            disturbance_max: d_i + fric.abs() * m.friction,
            ref_vel_max: qd_max,
            ref_acc_max: qdd_max,
            ref_jerk_max: jerk_max,
            // The on-reference assumption (see the module docs): the terms that grow with the
            // tracking error, the lag and the measurement are left out.
            torque_lag: 0.0,
            torque_error_floor: 0.0,
            torque_rel_error: 0.0,
            encoder_quantum: 0.0,
            estimator_gain: 0.0,
        };
        let on_reference = StateBounds {
            link_velocity: qd_max,
            link_acceleration: qdd_max,
            ..StateBounds::default()
        };
        let gains = SurfaceGains {
            alpha: p.alpha,
            beta: p.beta,
            chi: p.chi,
            gamma: p.gamma,
        };
        let b = perturbation::bound(&gains, &ap, &on_reference).ok()?;
        let band = match reaching {
            ReachingLaw::Saturated => SaturatedLaw::new(p.alpha_t, p.beta_t, p.delta)
                .and_then(|l| l.sampled_band(exp.file.ts, b.k_min, b.k_max, b.d_max))
                .ok()?,
            ReachingLaw::Power => PowerLaw::new(p.alpha_t, p.beta_t, p.rho)
                .and_then(|l| l.scaled(b.k_min))
                .and_then(|l| l.quasi_sliding_band(exp.file.ts, b.d_max))
                .ok()?,
        };
        out.push(band);
    }
    Some(out)
}
