//! Each joint of the 3-DOF robot (models/robot-3dof.toml, the circle of
//! models/robot-circle.toml) as the reduced loop the theory speaks of, with a-priori
//! predictions and generated cases per joint.
//!
//! # The reduced loop of joint i (derivation)
//! The robot's link side is M(q)q̈ + C(q, q̇)q̇ + g(q) + B q̇ = τ_k + τ_ext (the generalised
//! Eq. (8), `nsa_plant::dynamics`), and M(q) = diag(M11(θ2, d3), M22(d3), m3) is diagonal
//! (spherical coordinates are orthogonal). The controller (`nsa_control::ControlModel`)
//! commands τ*_k = M̂(q)a + Ĉ(q, q̇)q̇ + ĝ(q) + B̂q̇ with a_i = q̈_exp,i − ë*_i and ë*_i of the
//! corrected Eq. (15) for each joint's own TSM gains (Eq. (13), (14)/(16)). Row i of the
//! closed loop is therefore exactly
//!
//! J_i(t) q̈_i = Ĵ_i a_i + b̂_i q̇_i − b_i q̇_i + τ_d,i,  J_i = M_ii(q), Ĵ_i = M̂_ii(q),
//! τ_d,i = [(Ĉq̇ + ĝ) − (Cq̇ + g)]_i + τ_ext,i,
//!
//! the single-joint Eq. (26) with a configuration-dependent inertia and a coupling
//! disturbance: no off-diagonal M_ij q̈_j term exists, and the nominal Coriolis and gravity
//! terms cancel up to their mismatch. Because M, C and g are linear in the mass properties,
//! (Cq̇ + g) − (Ĉq̇ + ĝ) = C_Δq̇ + g_Δ with Δ = true − nominal masses. With a = 2s₂c₂(Ia − P),
//! b = 2m₃r₃c₂², d = 2m₃r₃ (the Christoffel coefficients of `nsa_plant::dynamics`, evaluated
//! on Δ) and G the gravity constant:
//!
//! |τ_c,1| ≤ |a_Δ|V₁V₂ + |b_Δ|V₁V₃,
//! |τ_c,2| ≤ ½|a_Δ|V₁² + |d_Δ|V₂V₃ + G|Δm₂c₂ + Δm₃r₃||c₂|,
//! |τ_c,3| ≤ ½|b_Δ|V₁² + ½|d_Δ|V₂² + G|Δm₃||s₂|,
//!
//! with V_j bounds on |q̇_j|. Units: joints 1–2 in rad, rad/s, N·m; joint 3 in m, m/s, N
//! (its "inertia" is the slider mass in kg, s is in m/s).
//!
//! # The reduced loop's assumptions (what is idealised)
//! * The other joints j ≠ i follow their reference exactly (their own reduced loops are
//!   checked separately); the reference of every joint is the sinusoid
//!   q_exp,j(t) = c_j + λA_j sin(ωt + φ_j), c_j, A_j, φ_j fitted (least squares over one
//!   steady-state period) to the joint motion of the circle of models/robot-circle.toml, λ the
//!   case's amplitude scale (1: the circle's own motion), ω the case's frequency (2π/4 s: the
//!   circle's own). The fit's residual is reported.
//! * The spring torque is applied exactly (no inner-loop lag), the state is exact (no encoder,
//!   no estimator): as in [`crate::reduced`].
//! * Ĵ_i a_i + b̂_i q̇_i is held over the sample (ZOH at T = 1 ms, as the controller does);
//!   the nominal compensation Ĉq̇ + ĝ is applied on the continuous state, so only its
//!   mismatch part enters τ_d. Its sample-and-hold error (at most T·|d/dt(Ĉq̇ + ĝ)_i|,
//!   ≈ 1e-4 N·m on the circle) is **not** in the bound.
//!
//! # The inertia factor box and the coupling bound, a priori
//! The workspace box: for j ≠ i the reference's range c_j ± λA_j exactly, for the joint's own
//! coordinate c_i ± (λA_i + E) with E a bound on |e_i| that the prediction must confirm
//! (below). The box in (θ2, d3) (M and C do not depend on θ1) is split into 16 × 16 cells and
//! each quantity evaluated in interval arithmetic on each cell (sin, cos of intervals from the
//! endpoints and the interior extrema; s₂², c₂², s₂c₂ as (1 ∓ cos 2θ₂)/2 and sin 2θ₂/2 to
//! avoid dependency; the crate's outward-rounded intervals of `crate::certify::interval`,
//! sin and cos moved outward by two ulps): an *interval evaluation*, not samples. Write M_ii = A(q) + B(q)
//! with B the slider's part; the mismatch (link_inertia f, payload p) gives the true
//! M_ii = f(A + pB), so M_ii/M̂_ii = f(1 + (p − 1)w), w = B/(A + B) ∈
//! [B_lo/(A_hi + B_lo), B_hi/(A_lo + B_hi)] per cell: the box [r_lo, r_hi] of J_i/Ĵ_i.
//! The controller's Ĵ_i(t_k) is held over a sample while M̂_ii changes by at most
//! T·sup|dM̂_ii/dt| (dM̂₁₁/dt = a θ̇₂ + b ḋ₃, dM̂₂₂/dt = d ḋ₃), η = that / inf M̂_ii,
//! so J_i(t)/Ĵ_i(t_k) ∈ [r_lo(1 − η), r_hi(1 + η)] ⊂ [1 − μ, 1 + μ]: the μ of
//! [`crate::perturbation`] (k = Ĵ/J ∈ [1/(1+μ), 1/(1−μ)]), with Ĵ := inf M̂_ii as its nominal
//! inertia (then J ≥ Ĵ(1 − μ) as the bound's J_min needs, and Ĵ_k|a|/J ≤ |a|/(1 − μ) as its
//! Θ̈ needs). With k varying inside a sample the sampled map of Eq. (26) reads
//! s_{k+1} = s_k + T k̄_k R(s_k) + T d̄_k with k̄_k the mean of k over the sample, still in
//! [k_min, k_max], so the comparison maps of [`crate::reduced`] apply unchanged; the measured
//! d̄_k uses the exact k̄_k (integrated with the state).
//!
//! The coupling bound needs V_i ≥ |q̇_i| and E ≥ |e_i|, which the prediction itself derives
//! (Θ̇ = Ė + max|q̇_exp,i| and E of [`crate::perturbation::state_bounds`]): an outer fixed
//! point starts from |e(0)|, |ė(0)| + max|q̇_exp,i|, computes the box, τ̄_d = τ̄_ext + τ̄_c and
//! [`crate::reduced::predict`], and accepts when the predicted E and Θ̇ are within the
//! assumed ones (then, by the continuity argument of `predict`, |e| ≤ E and |q̇_i| ≤ V_i hold
//! for all t, hence |τ_c| ≤ τ̄_c, hence the bound). Otherwise it enlarges them by 10 % (at most
//! 40 times) and a case that does not close is *not covered*, with the reason; so is a case
//! outside a closed form's conditions (μ ≥ 1, or T k_max λ > 1 for the saturated law's sampled
//! band), which [`uncovered_cause`] diagnoses by dropping the coupling, μ, then the initial
//! error and the disturbance.
//!
//! # Checks and coverage
//! The five checks of [`crate::reduced`] (Eq. (24)–(34) mapping, two-sided reaching time,
//! band invariance, error envelope, sliding rate α/β) by [`crate::reduced::evaluate_trace`].
//! Per joint the cases are counted covered / not covered (with the reason); a case that starts
//! inside its target band is no reaching test.

use nsa_control::tsm::{ReachingLaw, TsmParams};
use nsa_control::ControlModel;
use nsa_experiment::Experiment;
use nsa_plant::dynamics::MassProperties;
use nsa_plant::{Mismatch, PlantParams};
use quickcheck::{Arbitrary, Gen};
use serde::Serialize;

use crate::certify::interval::Interval;
use crate::error::VerifyError;
use crate::perturbation::{AprioriBounds, MeasuredMaxima};
use crate::property::{uni, unit, Histogram};
use crate::reduced::{
    evaluate_trace, predict, CheckKind, Checks, ReducedTrace, EXACT_STATE_FLOOR, SUBSTEPS, TS,
};

/// Generated cases per joint of `verify` (well under a minute for all three in release).
pub const CASES_PER_JOINT: usize = 300;

/// Cells per axis of the interval evaluation over (θ2, d3).
const CELLS: usize = 16;

/// Units of joint `i` (0-based) as the rows spell them.
pub fn units(i: usize) -> &'static str {
    if i == 2 {
        "m, m/s (s), N (force), kg (inertia)"
    } else {
        "rad, rad/s (s), N·m (torque), kg·m² (inertia)"
    }
}

/// The robot as the reduced loops see it: the controller's model, the nominal masses, the
/// deployed gains and the fitted reference.
#[derive(Debug, Clone)]
pub struct RobotSetup {
    model: ControlModel,
    masses: MassProperties,
    nominal: PlantParams,
    /// The experiment's own mismatch (link_inertia, link_damping, payload).
    pub mismatch: Mismatch,
    /// Deployed gains per joint: the "tsm" controller and, if present, "tsm-optimised".
    pub deployed: Vec<[TsmParams; 3]>,
    /// Reference centre c_j, amplitude A_j, phase φ_j per joint, and ω \[rad/s\].
    pub centre: [f64; 3],
    pub amplitude: [f64; 3],
    pub phase: [f64; 3],
    pub omega: f64,
    /// max |q_circle,j − fit_j| over the fitted period (rad, rad, m).
    pub fit_residual: [f64; 3],
}

impl RobotSetup {
    /// From the experiment file (models/robot-circle.toml).
    pub fn from_experiment(exp: &Experiment) -> Result<Self, VerifyError> {
        let PlantParams::Robot3dof(r) = exp.nominal else {
            return Err(VerifyError::Setup(format!(
                "{}: the robot rows need a robot-3dof plant",
                exp.path.display()
            )));
        };
        let model = ControlModel::from_params(&exp.nominal)
            .map_err(|e| VerifyError::Setup(format!("controller model: {e}")))?;
        let mut deployed = Vec::new();
        for name in ["tsm", "tsm-optimised"] {
            if !exp.file.controllers.iter().any(|c| c.name == name) {
                continue;
            }
            match exp.law(name) {
                Ok(nsa_control::OuterLaw::Tsm { params, .. }) => {
                    deployed.push([params[0], params[1], params[2]])
                }
                Ok(_) => {}
                Err(e) => return Err(VerifyError::Setup(format!("controller {name}: {e}"))),
            }
        }
        if deployed.is_empty() {
            return Err(VerifyError::Setup(format!(
                "{}: no TSM controller named tsm",
                exp.path.display()
            )));
        }
        let (omega, ramp) = match exp.reference {
            nsa_control::Reference::Circle {
                omega, ramp_time, ..
            } => (omega, ramp_time),
            _ => {
                return Err(VerifyError::Setup(format!(
                    "{}: the robot rows need the Cartesian circle reference",
                    exp.path.display()
                )))
            }
        };
        // Least squares of c + a sin(ωt) + b cos(ωt) over one period after the ramp (uniform
        // samples over a full period: the normal equations are diagonal).
        let n = 720usize;
        let period = 2.0 * std::f64::consts::PI / omega;
        let mut q = Vec::with_capacity(n);
        for k in 0..n {
            let t = ramp + 1.0 + period * k as f64 / n as f64;
            let s = exp
                .reference
                .sample(t)
                .map_err(|e| VerifyError::Setup(format!("reference: {e}")))?;
            q.push((t, s.q));
        }
        let (mut centre, mut amplitude, mut phase, mut fit_residual) =
            ([0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3]);
        for j in 0..3 {
            let c = q.iter().map(|(_, x)| x[j]).sum::<f64>() / n as f64;
            let (mut a, mut b) = (0.0, 0.0);
            for (t, x) in &q {
                let (s, co) = (omega * t).sin_cos();
                a += 2.0 * (x[j] - c) * s / n as f64;
                b += 2.0 * (x[j] - c) * co / n as f64;
            }
            // a sin + b cos = A sin(ωt + φ), A = hypot(a, b), φ = atan2(b, a).
            centre[j] = c;
            amplitude[j] = a.hypot(b);
            phase[j] = b.atan2(a);
            fit_residual[j] = q.iter().fold(0.0f64, |m, (t, x)| {
                m.max((x[j] - c - amplitude[j] * (omega * t + phase[j]).sin()).abs())
            });
        }
        Ok(RobotSetup {
            model,
            masses: r.masses,
            nominal: exp.nominal,
            mismatch: exp.file.mismatch,
            deployed,
            centre,
            amplitude,
            phase,
            omega,
            fit_residual,
        })
    }

    /// Nominal link damping b̂_i.
    pub fn damping_nominal(&self, i: usize) -> f64 {
        self.model.drives[i].link_damping
    }

    /// `c` has the experiment file's own mismatch factors.
    pub fn has_file_mismatch(&self, c: &RobotCase) -> bool {
        c.link_inertia == self.mismatch.link_inertia
            && c.payload == self.mismatch.payload
            && c.damping_factor == self.mismatch.link_damping
    }

    /// `c` has the deployed gains of joint `joint` exactly.
    pub fn has_deployed_gains(&self, joint: usize, c: &RobotCase) -> bool {
        self.deployed.iter().any(|d| d[joint] == c.tsm)
    }

    fn true_masses(&self, f: f64, p: f64) -> MassProperties {
        let m = Mismatch {
            link_inertia: f,
            payload: p,
            ..Mismatch::default()
        };
        match m.apply(&self.nominal) {
            PlantParams::Robot3dof(r) => r.masses,
            PlantParams::SingleJoint(_) => self.masses,
        }
    }
}

/// One generated case of joint `joint` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RobotCase {
    pub joint: usize,
    pub tsm: TsmParams,
    pub reaching: ReachingLaw,
    /// e_i(0) (rad or m).
    pub e0: f64,
    /// ė_i(0) (rad/s or m/s).
    pub e_dot0: f64,
    /// λ: reference amplitude scale (1: the circle's joint motion; 0: regulation at c).
    pub ref_scale: f64,
    /// ω \[rad/s\].
    pub omega: f64,
    /// External disturbance A_d sin(2π f_d t + φ_d) on joint i: A_d (N·m or N).
    pub dist_amplitude: f64,
    pub dist_freq_hz: f64,
    pub dist_phase: f64,
    /// Mismatch: every link mass and inertia × f.
    pub link_inertia: f64,
    /// Mismatch: the slider (payload) × p on top.
    pub payload: f64,
    /// b_i/b̂_i.
    pub damping_factor: f64,
}

/// Case `index` of joint `joint` for `seed` (deterministic from the three).
///
/// Ranges: the deployed gains of the joint ("tsm" or "tsm-optimised", one of them exactly in a
/// quarter of the cases), otherwise α ∈ [α_dep/4, α_dep] (log-uniform: up to the deployed
/// value), α̃, β̃, δ × [0.5, 1.5], β × [0.5, 2], χ × [0.5, 1.5], γ ∈ [1.2, 1.8],
/// ρ ∈ [0.3, 0.7]; ψ = sat (the robot's) in 3 of 4 cases, sig^ρ otherwise. e(0) up to
/// ±0.1 rad (±0.02 m for joint 3), ė(0) up to ±0.2 rad/s (±0.04 m/s), both 0 in 1 of 8;
/// λ = 1 in a quarter, 0 in a quarter, else [0.5, 2]; ω = 2π/4 s in half, else × [0.5, 2];
/// disturbance A_d ∈ [0, 0.3] N·m (joint 3: [0, 1] N, the guide's friction level 0.5–0.8 N),
/// 0 in a quarter, f_d ∈ [0.1, 20] Hz; mismatch the file's own (1.10, payload 1, damping 1.5)
/// in a quarter, else f ∈ [0.8, 1.3], p ∈ [0.7, 3] (1 in half), b/b̂ ∈ [0.5, 2]: the ranges of
/// models/campaigns/robot-circle.toml (link inertia 0.8–1.3, payload 1–3, 0.3 N·m or N).
pub fn case_at(setup: &RobotSetup, joint: usize, seed: u64, index: u64) -> RobotCase {
    let salt = (joint as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03);
    let mut g =
        Gen::from_size_and_seed(100, seed ^ salt ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let which = (u64::arbitrary(&mut g) % setup.deployed.len() as u64) as usize;
    let dep = setup.deployed[which][joint];
    let exact = unit(&mut g) < 0.25;
    let tsm = if exact {
        dep
    } else {
        let t = TsmParams {
            alpha: dep.alpha * uni(&mut g, 0.25f64.ln(), 0.0).exp(),
            beta: dep.beta * uni(&mut g, 0.5, 2.0),
            chi: dep.chi * uni(&mut g, 0.5, 1.5),
            gamma: uni(&mut g, 1.2, 1.8),
            alpha_t: dep.alpha_t * uni(&mut g, 0.5, 1.5),
            beta_t: dep.beta_t * uni(&mut g, 0.5, 1.5),
            rho: uni(&mut g, 0.3, 0.7),
            delta: dep.delta * uni(&mut g, 0.5, 1.5),
        };
        if t.validate("case").is_ok() {
            t
        } else {
            dep
        }
    };
    let reaching = if unit(&mut g) < 0.25 {
        ReachingLaw::Power
    } else {
        ReachingLaw::Saturated
    };
    let (e_max, ed_max, d_max) = if joint == 2 {
        (0.02, 0.04, 1.0)
    } else {
        (0.1, 0.2, 0.3)
    };
    // Magnitudes log-uniform over three decades (the a-priori state bounds hold |e| ≤ |e(0)|
    // for the whole run, so coverage depends on the scale of the initial error).
    let logu = |g: &mut Gen, hi: f64| {
        let sign = if unit(g) < 0.5 { -1.0 } else { 1.0 };
        sign * hi * uni(g, (1e-3f64).ln(), 0.0).exp()
    };
    let (e0, e_dot0) = if unit(&mut g) < 0.125 {
        (0.0, 0.0)
    } else {
        (logu(&mut g, e_max), logu(&mut g, ed_max))
    };
    let u = unit(&mut g);
    let ref_scale = if u < 0.25 {
        1.0
    } else if u < 0.5 {
        0.0
    } else {
        uni(&mut g, 0.5, 2.0)
    };
    let omega = if unit(&mut g) < 0.5 {
        setup.omega
    } else {
        setup.omega * uni(&mut g, 0.5, 2.0)
    };
    let dist_amplitude = if unit(&mut g) < 0.25 {
        0.0
    } else {
        uni(&mut g, 0.0, d_max)
    };
    let dist_freq_hz = uni(&mut g, 0.1, 20.0);
    let dist_phase = uni(&mut g, 0.0, 2.0 * std::f64::consts::PI);
    let (link_inertia, payload, damping_factor) = if unit(&mut g) < 0.25 {
        (
            setup.mismatch.link_inertia,
            setup.mismatch.payload,
            setup.mismatch.link_damping,
        )
    } else {
        let f = uni(&mut g, 0.8, 1.3);
        let p = if unit(&mut g) < 0.5 {
            1.0
        } else {
            uni(&mut g, 0.7, 3.0)
        };
        (f, p, uni(&mut g, 0.5, 2.0))
    };
    RobotCase {
        joint,
        tsm,
        reaching,
        e0,
        e_dot0,
        ref_scale,
        omega,
        dist_amplitude,
        dist_freq_hz,
        dist_phase,
        link_inertia,
        payload,
        damping_factor,
    }
}

// ------------------------------------------------------------------ interval evaluation

/// The crate's outward-rounded intervals (`crate::certify::interval`): every operation
/// encloses its exact result. The scalar steps after the interval evaluation (the weights of
/// the inertia ratio, the sums of the coupling bound) are plain f64, a relative error of order
/// 1e-15 against bounds with far more slack.
type Iv = Interval;

fn pt(x: f64) -> Iv {
    Interval::point(x)
}

/// \[lo, hi\] of ends computed exactly or already ordered; an inverted pair (a bug) gives
/// the whole line rather than a too-small box.
fn span(lo: f64, hi: f64) -> Iv {
    Interval::new(lo, hi).unwrap_or_else(Interval::entire)
}

/// The mass-property fields the formulas need, as intervals over a cell.
struct Cell {
    s: Iv,
    c: Iv,
    /// s², c², s·c.
    s2: Iv,
    c2: Iv,
    sc: Iv,
    r3: Iv,
    r3sq: Iv,
}

impl Cell {
    fn new(m: &MassProperties, th: Iv, d3: Iv) -> Self {
        let c2t = (pt(2.0) * th).cos();
        let s2t = (pt(2.0) * th).sin();
        let r3 = pt(m.slider_com) + d3;
        let r3sq = if r3.lo >= 0.0 {
            let sq = r3 * r3;
            span(sq.lo.max(0.0), sq.hi)
        } else {
            r3 * r3
        };
        Cell {
            s: th.sin(),
            c: th.cos(),
            s2: (pt(1.0) - c2t) * pt(0.5),
            c2: (pt(1.0) + c2t) * pt(0.5),
            sc: s2t * pt(0.5),
            r3,
            r3sq,
        }
    }

    /// M_ii = A + B (B: the slider's part) of masses `m` on this cell.
    fn split(&self, m: &MassProperties, i: usize) -> (Iv, Iv) {
        let p_arm = m.arm_inertia_perp + m.arm_mass * m.arm_com * m.arm_com;
        let p_sl = pt(m.slider_inertia_perp) + self.r3sq * pt(m.slider_mass);
        match i {
            0 => (
                pt(m.turret_inertia) + self.s2 * pt(m.arm_inertia_axial) + self.c2 * pt(p_arm),
                self.s2 * pt(m.slider_inertia_axial) + self.c2 * p_sl,
            ),
            1 => (pt(p_arm), p_sl),
            _ => (pt(0.0), pt(m.slider_mass)),
        }
    }

    /// The Christoffel coefficients a = 2sc(Ia − P), b = 2m₃r₃c², d = 2m₃r₃ of masses `m`.
    fn abd(&self, m: &MassProperties) -> (Iv, Iv, Iv) {
        let ia = m.arm_inertia_axial + m.slider_inertia_axial;
        let p = pt(m.arm_inertia_perp + m.slider_inertia_perp + m.arm_mass * m.arm_com * m.arm_com)
            + self.r3sq * pt(m.slider_mass);
        let a = self.sc * pt(2.0) * (pt(ia) - p);
        let b = self.r3 * pt(2.0 * m.slider_mass) * self.c2;
        let d = self.r3 * pt(2.0 * m.slider_mass);
        (a, b, d)
    }
}

/// The a-priori quantities of one case's joint: inertia factor box, η, inf/sup M̂_ii and the
/// coupling bound, for an own-error bound `e_own` and velocity bounds `v`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JointBox {
    /// [r_lo, r_hi] of M_ii/M̂_ii over the workspace box.
    pub ratio: [f64; 2],
    /// Relative change of M̂_ii over one sample.
    pub eta: f64,
    /// [inf, sup] M̂_ii (kg·m² or kg).
    pub inertia_nominal: [f64; 2],
    /// μ with J/Ĵ_k ∈ [1 − μ, 1 + μ].
    pub mu: f64,
    /// τ̄_c: sup |(C_Δq̇ + g_Δ)_i| (N·m or N).
    pub coupling: f64,
}

fn joint_box(
    setup: &RobotSetup,
    case: &RobotCase,
    truth: &MassProperties,
    e_own: f64,
    v: [f64; 3],
) -> JointBox {
    let i = case.joint;
    let nom = &setup.masses;
    let range = |j: usize| {
        let w = setup.amplitude[j] * case.ref_scale + if j == i { e_own } else { 0.0 };
        pt(setup.centre[j]) + Interval::symmetric(w)
    };
    let (th, d3) = (range(1), range(2));
    let delta = MassProperties {
        turret_inertia: truth.turret_inertia - nom.turret_inertia,
        arm_mass: truth.arm_mass - nom.arm_mass,
        arm_inertia_axial: truth.arm_inertia_axial - nom.arm_inertia_axial,
        arm_inertia_perp: truth.arm_inertia_perp - nom.arm_inertia_perp,
        slider_mass: truth.slider_mass - nom.slider_mass,
        slider_inertia_axial: truth.slider_inertia_axial - nom.slider_inertia_axial,
        slider_inertia_perp: truth.slider_inertia_perp - nom.slider_inertia_perp,
        ..*nom
    };
    let (f, p) = (case.link_inertia, case.payload);
    let (mut r_lo, mut r_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut j_lo, mut j_hi, mut jdot) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    let mut coupling = 0.0f64;
    // The reference velocities of the other joints (they follow the reference exactly).
    let vref: [f64; 3] = std::array::from_fn(|j| setup.amplitude[j] * case.ref_scale * case.omega);
    for a in 0..CELLS {
        for b in 0..CELLS {
            let sub = |r: Iv, k: usize| {
                let h = (r.hi - r.lo) / CELLS as f64;
                span(r.lo + h * k as f64, r.lo + h * (k + 1) as f64)
            };
            let cell = Cell::new(nom, sub(th, a), sub(d3, b));
            let (aa, bb) = cell.split(nom, i);
            let den_lo = aa.lo + bb.lo;
            let w_lo = if bb.lo <= 0.0 {
                0.0
            } else {
                bb.lo / (aa.hi + bb.lo)
            };
            let w_hi = if aa.lo <= 0.0 {
                1.0
            } else {
                bb.hi / (aa.lo + bb.hi)
            };
            let (x, y) = (f * (1.0 + (p - 1.0) * w_lo), f * (1.0 + (p - 1.0) * w_hi));
            r_lo = r_lo.min(x.min(y));
            r_hi = r_hi.max(x.max(y));
            j_lo = j_lo.min(den_lo);
            j_hi = j_hi.max(aa.hi + bb.hi);
            let (na, nb, nd) = cell.abd(nom);
            jdot = jdot.max(match i {
                0 => na.mag() * vref[1] + nb.mag() * vref[2],
                1 => nd.mag() * vref[2],
                _ => 0.0,
            });
            let (da, db, dd) = cell.abd(&delta);
            let grav = nom.gravity;
            let tc = match i {
                0 => da.mag() * v[0] * v[1] + db.mag() * v[0] * v[2],
                1 => {
                    let gm = (pt(delta.arm_mass * delta.arm_com) + cell.r3 * pt(delta.slider_mass))
                        * cell.c
                        * pt(grav);
                    0.5 * da.mag() * v[0] * v[0] + dd.mag() * v[1] * v[2] + gm.mag()
                }
                _ => {
                    0.5 * db.mag() * v[0] * v[0]
                        + 0.5 * dd.mag() * v[1] * v[1]
                        + (grav * delta.slider_mass).abs() * cell.s.mag()
                }
            };
            coupling = coupling.max(tc);
        }
    }
    let (r_lo, r_hi) = (r_lo * (1.0 - 1e-12), r_hi * (1.0 + 1e-12));
    let eta = TS * jdot / j_lo;
    let mu = (r_hi * (1.0 + eta) - 1.0)
        .max(1.0 - r_lo * (1.0 - eta))
        .max(0.0)
        * (1.0 + 1e-12);
    JointBox {
        ratio: [r_lo, r_hi],
        eta,
        inertia_nominal: [j_lo, j_hi],
        mu,
        coupling: coupling * (1.0 + 1e-12),
    }
}

/// The a-priori prediction of a case: the box, the bounds and [`crate::reduced::Prediction`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotPrediction {
    pub joint_box: JointBox,
    pub apriori: AprioriBounds,
    pub prediction: crate::reduced::Prediction,
    /// Outer fixed-point iterations (E, V).
    pub outer_iterations: usize,
}

/// The a-priori prediction of `case` (nothing of the run enters it).
pub fn predict_case(setup: &RobotSetup, case: &RobotCase) -> Result<RobotPrediction, VerifyError> {
    predict_with(setup, case, false, false)
}

/// Why a case is not covered: the first of the coupling bound, the inertia error μ and the
/// initial error whose removal (in this order, cumulatively) lets the prediction close, or
/// "does not close even then (gains and reference alone)".
pub fn uncovered_cause(setup: &RobotSetup, case: &RobotCase) -> &'static str {
    if predict_with(setup, case, true, false).is_ok() {
        return "closes without the coupling bound (gravity/Coriolis mismatch)";
    }
    if predict_with(setup, case, true, true).is_ok() {
        return "closes only without the coupling bound and with mu = 0 (inertia error)";
    }
    let c0 = RobotCase {
        e0: 0.0,
        e_dot0: 0.0,
        dist_amplitude: 0.0,
        ..*case
    };
    if predict_with(setup, &c0, true, true).is_ok() {
        "closes only without coupling, mu, initial error and disturbance"
    } else {
        "does not close even then (gains and reference alone)"
    }
}

fn predict_with(
    setup: &RobotSetup,
    case: &RobotCase,
    no_coupling: bool,
    no_mu: bool,
) -> Result<RobotPrediction, VerifyError> {
    case.tsm
        .validate("case.tsm")
        .map_err(|e| VerifyError::Case(e.to_string()))?;
    let i = case.joint;
    let truth = setup.true_masses(case.link_inertia, case.payload);
    let a = setup.amplitude[i] * case.ref_scale;
    let w = case.omega;
    let vref: [f64; 3] = std::array::from_fn(|j| setup.amplitude[j] * case.ref_scale * w);
    let b_nom = setup.damping_nominal(i);
    let s0 = case.tsm.surface(case.e0, case.e_dot0);
    let (mut e_own, mut v_own) = (case.e0.abs().max(1e-6), case.e_dot0.abs() + vref[i]);
    for it in 1..=40 {
        let mut v = vref;
        v[i] = v_own;
        let mut jb = joint_box(setup, case, &truth, e_own, v);
        if no_coupling {
            jb.coupling = 0.0;
        }
        if no_mu {
            jb.mu = 0.0;
        }
        if jb.mu.is_nan() || jb.mu >= 1.0 {
            return Err(VerifyError::NotCovered(format!(
                "mu >= 1 for the inertia factor box [{:.3}, {:.3}] (eta {:.1e}, mu = {:.3})",
                jb.ratio[0], jb.ratio[1], jb.eta, jb.mu
            )));
        }
        let ap = AprioriBounds {
            ts: TS,
            inertia_nominal: jb.inertia_nominal[0],
            inertia_rel_error: jb.mu,
            damping_abs_error: b_nom * (case.damping_factor - 1.0).abs(),
            damping_max: b_nom * case.damping_factor.max(1.0),
            disturbance_max: case.dist_amplitude.abs() + jb.coupling,
            ref_vel_max: a * w,
            ref_acc_max: a * w * w,
            ref_jerk_max: a * w * w * w,
            torque_lag: 0.0,
            torque_error_floor: 0.0,
            torque_rel_error: 0.0,
            encoder_quantum: 0.0,
            estimator_gain: 0.0,
        };
        // Outside a closed form's conditions (e.g. T k_max λ > 1 for a wide box: the sampled
        // map overshoots) is outside what the analysis covers, not a violation.
        let pred = predict(&case.tsm, case.reaching, &ap, s0, case.e0).map_err(|e| match e {
            VerifyError::Prediction(p) => {
                VerifyError::NotCovered(format!("outside the conditions of the prediction: {p}"))
            }
            e => e,
        })?;
        let st = pred.bound.states;
        if st.e <= e_own && st.link_velocity <= v_own {
            return Ok(RobotPrediction {
                joint_box: jb,
                apriori: ap,
                prediction: pred,
                outer_iterations: it,
            });
        }
        e_own = e_own.max(st.e) * 1.1;
        v_own = v_own.max(st.link_velocity) * 1.1;
    }
    Err(VerifyError::NotCovered(
        "the coupling bound does not close: the predicted |e| and |q_dot| keep exceeding the ones assumed for it".into(),
    ))
}

/// Run length: twice the nominal reaching time plus eight sliding time constants, in [0.5, 4] s.
pub fn duration(case: &RobotCase) -> f64 {
    let s0 = case.tsm.surface(case.e0, case.e_dot0);
    crate::reduced::run_length(&case.tsm, case.reaching, s0, 4.0)
}

/// Simulate the reduced loop of `case` for `duration` s (module docs): the real TSM law and
/// `ControlModel::inertia_and_damping` (M̂(q)a + B̂q̇) held over each sample, the true
/// M_ii(q(t)) and the coupling (C q̇ + g) − (Ĉq̇ + ĝ) of `nsa_plant::dynamics` on the
/// continuous state, the other joints on their reference. RK4, 10 substeps per sample.
pub fn simulate(
    setup: &RobotSetup,
    case: &RobotCase,
    duration: f64,
) -> Result<ReducedTrace, VerifyError> {
    let i = case.joint;
    let p = case.tsm;
    let law = case.reaching;
    let truth = setup.true_masses(case.link_inertia, case.payload);
    let nom = setup.masses;
    let b_true = setup.damping_nominal(i) * case.damping_factor;
    // Injected bug (tests only): the plant's inertia half of what the declared box allows.
    let j_scale = if crate::mutation::active(crate::mutation::Mutant::RobotInertiaOutsideBox) {
        0.5
    } else {
        1.0
    };
    let reference = |t: f64| -> ([f64; 3], [f64; 3], [f64; 3]) {
        let (mut q, mut qd, mut qdd) = ([0.0; 3], [0.0; 3], [0.0; 3]);
        for j in 0..3 {
            let a = setup.amplitude[j] * case.ref_scale;
            let (s, c) = (case.omega * t + setup.phase[j]).sin_cos();
            q[j] = setup.centre[j] + a * s;
            qd[j] = a * case.omega * c;
            qdd[j] = -a * case.omega * case.omega * s;
        }
        (q, qd, qdd)
    };
    let dist = |t: f64| {
        case.dist_amplitude
            * (2.0 * std::f64::consts::PI * case.dist_freq_hz * t + case.dist_phase).sin()
    };
    // Full configuration at t with joint i at (θ, θ̇).
    let config = |t: f64, x: &[f64; 3]| {
        let (mut q, mut qd, _) = reference(t);
        q[i] = x[0];
        qd[i] = x[1];
        (q, qd)
    };
    let n = (duration / TS).round().max(1.0) as usize;
    let h = TS / SUBSTEPS as f64;
    let (q0, qd0, _) = reference(0.0);
    // x = [θ_i, θ̇_i, ∫k dt over the current sample].
    let mut x = [q0[i] - case.e0, qd0[i] - case.e_dot0, 0.0];
    let mut tr = ReducedTrace::default();
    let mut m = MeasuredMaxima::default();
    let mut prev: Option<(f64, f64)> = None;
    for k in 0..=n {
        let t = k as f64 * TS;
        let (qr, qdr, qddr) = reference(t);
        let (e, e_dot) = (qr[i] - x[0], qdr[i] - x[1]);
        let s = p.surface(e, e_dot);
        let edd_star = if crate::mutation::active(crate::mutation::Mutant::FlippedAlphaS) {
            TsmParams {
                alpha_t: -p.alpha_t,
                ..p
            }
            .required_error_acceleration(e, e_dot, law)
        } else {
            p.required_error_acceleration(e, e_dot, law)
        };
        let (q, qd) = config(t, &x);
        let mut acc = qddr;
        acc[i] = qddr[i] - edd_star;
        let u = setup.model.inertia_and_damping(&q, &qd, &acc)[i];
        let j_hat = nom.mass_matrix(&q)[(i, i)];
        if !(s.is_finite() && u.is_finite()) {
            return Err(VerifyError::Diverged { t });
        }
        if let Some((s_prev, rate_prev)) = prev {
            tr.d_bar.push((s - s_prev) / TS - x[2] / TS * rate_prev);
        }
        prev = Some((s, p.reaching_rate(s, law)));
        tr.t.push(t);
        tr.s.push(s);
        tr.e.push(e);
        tr.e_dot.push(e_dot);
        m.required_error_acc = m.required_error_acc.max(edd_star.abs());
        m.e_dot = m.e_dot.max(e_dot.abs());
        m.link_velocity = m.link_velocity.max(x[1].abs());
        if k == n {
            break;
        }
        let f = |tt: f64, y: &[f64; 3]| -> [f64; 3] {
            let (q, qd) = config(tt, y);
            let (dt, bt) = truth.diagonal_and_bias(&q, &qd);
            let (_, bn) = nom.diagonal_and_bias(&q, &qd);
            let jt = dt[i] * j_scale;
            // (Ĉq̇ + ĝ) − (Cq̇ + g) = b_true − b_nom (b = −Cq̇ − g).
            let force = u - b_true * y[1] + (bt[i] - bn[i]) + dist(tt);
            [y[1], force / jt, j_hat / jt]
        };
        x[2] = 0.0;
        for sub in 0..SUBSTEPS {
            let t0 = t + sub as f64 * h;
            let k1 = f(t0, &x);
            let y = |kk: &[f64; 3], c: f64| std::array::from_fn(|q| x[q] + c * kk[q]);
            let k2 = f(t0 + 0.5 * h, &y(&k1, 0.5 * h));
            let k3 = f(t0 + 0.5 * h, &y(&k2, 0.5 * h));
            let k4 = f(t0 + h, &y(&k3, h));
            for q in 0..3 {
                x[q] += h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q]);
            }
            m.link_acceleration = m.link_acceleration.max(k4[1].abs());
        }
        if !x.iter().all(|v| v.is_finite()) {
            return Err(VerifyError::Diverged { t });
        }
    }
    tr.maxima = m;
    Ok(tr)
}

/// One checked case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotCaseReport {
    pub case: RobotCase,
    pub prediction: RobotPrediction,
    pub checks: Checks,
    /// max |s_k| over the last quarter of the samples (rad/s or m/s).
    pub tail_s_max: f64,
}

/// Predict (a priori), simulate and check `case`.
pub fn check_case(setup: &RobotSetup, case: &RobotCase) -> Result<RobotCaseReport, VerifyError> {
    let pred = predict_case(setup, case)?;
    let d = duration(case);
    let tr = simulate(setup, case, d)?;
    let checks = evaluate_trace(
        &case.tsm,
        &pred.prediction.bound,
        &pred.prediction.band,
        &tr,
        d,
        EXACT_STATE_FLOOR,
        None,
    );
    let tail = &tr.s[tr.s.len() * 3 / 4..];
    Ok(RobotCaseReport {
        case: *case,
        prediction: pred,
        checks,
        tail_s_max: tail.iter().fold(0.0f64, |m, x| m.max(x.abs())),
    })
}

/// Per-joint coverage and tightness over the generated cases.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct JointSummary {
    /// 1-based joint number.
    pub joint: usize,
    pub units: String,
    pub cases: usize,
    pub covered: usize,
    /// Not covered a priori, by reason (the reason's first words).
    pub uncovered: Vec<(String, usize)>,
    /// Covered cases starting outside their target band (reaching tests).
    pub reaching_nontrivial: usize,
    /// Cases with the deployed gains exactly, and those of them covered.
    pub deployed_cases: usize,
    pub covered_deployed: usize,
    /// Cases with the experiment file's own mismatch factors, and those of them covered.
    pub file_mismatch_cases: usize,
    pub covered_file_mismatch: usize,
    /// Covered cases with α ≥ half the deployed α.
    pub covered_alpha_ge_half_deployed: usize,
    /// Covered cases with a disturbance above half the range's maximum.
    pub covered_large_disturbance: usize,
    /// Covered cases with a payload factor ≠ 1 (the inertia box is then not a point).
    pub covered_with_payload: usize,
    pub violations: usize,
    pub by_check: Vec<(CheckKind, usize)>,
    /// Runs that ended in an error (diverged; counted as violations).
    pub errors: usize,
    /// Cases with a sliding-rate window.
    pub rate_windows: usize,
    /// Worst ratios over the covered cases.
    pub worst_d_ratio: f64,
    pub worst_reach_ratio: f64,
    pub worst_lower_ratio: f64,
    pub worst_band_ratio: f64,
    /// Inertia factor boxes: the widest [r_lo, r_hi] and the largest μ over covered cases.
    pub ratio_range: [f64; 2],
    pub mu_max: f64,
    /// Largest coupling bound τ̄_c over covered cases (N·m or N).
    pub coupling_max: f64,
    /// measured/predicted: d̄ mapping, reaching time (measured/latest), band (max|s| after
    /// reaching/target: usually the entry sample), ultimate band (max|s| over the last quarter
    /// of the run/target, where reached).
    pub histograms: Vec<Histogram>,
    /// First violation: case index and what failed.
    pub first_violation: Option<(u64, String)>,
}

/// The outcome of one case for the summary (index order fold).
type Outcome = Result<RobotCaseReport, VerifyError>;

/// Run `n` cases of joint `joint` (0-based) for `seed` on `threads` threads (0: all cores).
/// Deterministic: every case depends on (seed, joint, index) only and the fold runs in index
/// order.
pub fn run_joint(
    setup: &RobotSetup,
    joint: usize,
    n: usize,
    seed: u64,
    threads: usize,
) -> Result<JointSummary, VerifyError> {
    if joint > 2 {
        return Err(VerifyError::Setup(format!(
            "robot joint {joint} (0-based) does not exist"
        )));
    }
    let mut out = run_cases(setup, joint, n, seed, threads);
    out.sort_by_key(|(k, _)| *k);
    let mut sum = JointSummary {
        joint: joint + 1,
        units: units(joint).into(),
        cases: n,
        ratio_range: [f64::INFINITY, f64::NEG_INFINITY],
        ..JointSummary::default()
    };
    // A lost case (panicked worker) counts as an error.
    sum.errors = n - out.len();
    sum.violations = sum.errors;
    // Ratios for the histograms: mapping, reaching, band, ultimate band.
    let mut hists: [Vec<f64>; 4] = Default::default();
    let mut by: Vec<(CheckKind, usize)> = Vec::new();
    let is_file_mismatch = |c: &RobotCase| setup.has_file_mismatch(c);
    let is_deployed = |c: &RobotCase| setup.has_deployed_gains(joint, c);
    for (k, o) in &out {
        let c = case_at(setup, joint, seed, *k as u64);
        sum.deployed_cases += usize::from(is_deployed(&c));
        sum.file_mismatch_cases += usize::from(is_file_mismatch(&c));
        match o {
            Err(VerifyError::NotCovered(r)) => {
                let head = r.split([':', '(', '[']).next().unwrap_or(r).trim();
                let key = format!("{head}, {}", uncovered_cause(setup, &c));
                match sum.uncovered.iter_mut().find(|(s, _)| *s == key) {
                    Some(e) => e.1 += 1,
                    None => sum.uncovered.push((key, 1)),
                }
            }
            Err(e) => {
                sum.errors += 1;
                sum.violations += 1;
                if sum.first_violation.is_none() {
                    sum.first_violation = Some((*k as u64, e.to_string()));
                }
            }
            Ok(rep) => add_covered(&mut sum, setup, *k as u64, rep, &mut by, &mut hists),
        }
    }
    sum.by_check = by;
    let [hd, hr, hb, ht] = hists;
    sum.histograms = vec![
        Histogram::of("mapping: max|d_bar| / d'_max", hd),
        Histogram::of("reaching: measured / latest (+T)", hr),
        Histogram::of("band: max|s| after reaching / target", hb),
        Histogram::of("ultimate band: max|s| over the last quarter / target", ht),
    ];
    Ok(sum)
}

/// Cases 0..`n` of joint `joint` for `seed`, checked on `threads` threads (0: all cores), with
/// their indices (in the order the workers finished them).
fn run_cases(
    setup: &RobotSetup,
    joint: usize,
    n: usize,
    seed: u64,
    threads: usize,
) -> Vec<(usize, Outcome)> {
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |x| x.get())
    } else {
        threads
    };
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mutant = crate::mutation::current();
    std::thread::scope(|sc| {
        let hs: Vec<_> = (0..threads)
            .map(|_| {
                let next = &next;
                sc.spawn(move || {
                    crate::mutation::set(mutant);
                    let mut v = Vec::new();
                    loop {
                        let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if k >= n {
                            break v;
                        }
                        let c = case_at(setup, joint, seed, k as u64);
                        v.push((k, check_case(setup, &c)));
                    }
                })
            })
            .collect();
        hs.into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    })
}

/// Fold the covered case `index` (its report `rep`) into the joint's summary `sum`, its
/// violations by check `by` and the ratios of the histograms `hists`.
fn add_covered(
    sum: &mut JointSummary,
    setup: &RobotSetup,
    index: u64,
    rep: &RobotCaseReport,
    by: &mut Vec<(CheckKind, usize)>,
    hists: &mut [Vec<f64>; 4],
) {
    let joint = sum.joint - 1;
    let is_file_mismatch = |c: &RobotCase| setup.has_file_mismatch(c);
    let is_deployed = |c: &RobotCase| setup.has_deployed_gains(joint, c);
    sum.covered += 1;
    let c = &rep.checks;
    let dep = setup
        .deployed
        .iter()
        .map(|d| d[joint])
        .fold(0.0f64, |m, d| m.max(d.alpha));
    sum.covered_deployed += usize::from(is_deployed(&rep.case));
    sum.covered_file_mismatch += usize::from(is_file_mismatch(&rep.case));
    if rep.case.tsm.alpha >= 0.5 * dep {
        sum.covered_alpha_ge_half_deployed += 1;
    }
    let dmax = if joint == 2 { 1.0 } else { 0.3 };
    if rep.case.dist_amplitude > 0.5 * dmax {
        sum.covered_large_disturbance += 1;
    }
    if rep.case.payload != 1.0 {
        sum.covered_with_payload += 1;
    }
    let jb = &rep.prediction.joint_box;
    sum.ratio_range[0] = sum.ratio_range[0].min(jb.ratio[0]);
    sum.ratio_range[1] = sum.ratio_range[1].max(jb.ratio[1]);
    sum.mu_max = sum.mu_max.max(jb.mu);
    sum.coupling_max = sum.coupling_max.max(jb.coupling);
    if c.rate.is_some() {
        sum.rate_windows += 1;
    }
    let dr = c.d_measured_max / c.bound.d_max;
    sum.worst_d_ratio = sum.worst_d_ratio.max(dr);
    hists[0].push(dr);
    let nontrivial = c.s0.abs() > c.band.target;
    if nontrivial {
        sum.reaching_nontrivial += 1;
        if let Some(t) = c.reach_measured {
            let r = t / (c.reach_predicted + TS);
            sum.worst_reach_ratio = sum.worst_reach_ratio.max(r);
            hists[1].push(r);
            if t > 0.0 {
                sum.worst_lower_ratio = sum.worst_lower_ratio.max(c.reach_lower / t);
            }
        }
    }
    if let Some(sm) = c.s_max_after {
        let r = sm / c.band.target;
        sum.worst_band_ratio = sum.worst_band_ratio.max(r);
        hists[2].push(r);
        // Where the run reached the band before its last quarter: the tail.
        if c.reach_measured.is_some_and(|t| t < 0.75 * c.duration) {
            hists[3].push(rep.tail_s_max / c.band.target);
        }
    }
    if !c.violations.is_empty() {
        sum.violations += 1;
        for v in &c.violations {
            match by.iter_mut().find(|(k, _)| *k == v.check) {
                Some(e) => e.1 += 1,
                None => by.push((v.check, 1)),
            }
        }
        if sum.first_violation.is_none() {
            sum.first_violation = Some((index, c.violations[0].detail.clone()));
        }
    }
}

/// Load models/robot-circle.toml from `models`.
pub fn setup_from_models(models: &std::path::Path) -> Result<RobotSetup, VerifyError> {
    let p = models.join("robot-circle.toml");
    let exp = Experiment::load(&p).map_err(|e| VerifyError::Setup(format!("{e}")))?;
    RobotSetup::from_experiment(&exp)
}

/// The generated cases of the three joints of models/robot-circle.toml: `n` per joint of
/// `seed` on `threads` threads, each predicted a priori from the model files and the case's
/// declared quantities only; the setup they were drawn from and one summary per joint.
pub fn run_joints(
    models: &std::path::Path,
    seed: u64,
    threads: usize,
    n: usize,
) -> Result<(RobotSetup, Vec<JointSummary>), VerifyError> {
    let setup = setup_from_models(models)?;
    let joints = (0..3)
        .map(|joint| run_joint(&setup, joint, n, seed, threads))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((setup, joints))
}

/// The declared full-plant quantities of robot joint `joint` added to a reduced-loop bound
/// `ap` (as `crate::traces::full_plant_apriori` does for the single joint): the inner loop as
/// the first-order lag 2ζ/ω_n, the Bouc–Wen half-height k_h A/(β + γ) (NSA joints) as a torque
/// error floor, the spring/cable stiffness mismatch as a relative torque error, the link's
/// static friction level as disturbance, the link encoder's quantum plus 5σ of its noise and
/// the velocity filter's smoothing.
fn full_plant_bounds(exp: &Experiment, joint: usize, ap: &AprioriBounds) -> AprioriBounds {
    let PlantParams::Robot3dof(r) = exp.nominal else {
        return *ap;
    };
    let (fric, hyst, enc, prismatic) = match joint {
        0 | 1 => {
            let j = if joint == 0 { &r.joint1 } else { &r.joint2 };
            let h = &j.hysteresis;
            let hb = if h.k_h == 0.0 {
                0.0
            } else {
                (h.k_h * h.a / (h.beta + h.gamma)).abs()
            };
            (j.link_friction.static_level.abs(), hb, j.encoder, false)
        }
        _ => (
            r.joint3.link_friction.static_level.abs(),
            0.0,
            r.joint3.encoder,
            true,
        ),
    };
    let inner = &exp.file.inner;
    AprioriBounds {
        disturbance_max: ap.disturbance_max + fric,
        torque_lag: 2.0 * inner.damping_ratio / inner.bandwidth,
        torque_error_floor: hyst,
        torque_rel_error: (exp.file.mismatch.stiffness - 1.0).abs(),
        encoder_quantum: enc.link_resolution(prismatic) * (1.0 + 5.0 * enc.noise_counts.abs()),
        estimator_gain: nsa_control::estimator::smoothing(
            exp.file.estimator.link_cutoff_hz,
            exp.file.ts,
        ),
        ..*ap
    }
}

/// One joint of the full 3-DOF robot's run on the circle, with the a-priori predictions of its
/// band.
#[derive(Debug, Clone, PartialEq)]
pub struct FullRobotJoint {
    /// 0-based joint number.
    pub joint: usize,
    /// Started with an initial offset (else on the reference).
    pub offset: bool,
    /// The full declared plant's band on the controller's s (the band of the prediction plus
    /// what measuring s adds) \[rad/s or m/s\], or why it has none.
    pub full_band: Result<f64, String>,
    /// The reduced loop's band of the joint (exact state, ideal spring; for comparison only),
    /// or why it has none.
    pub reduced_band: Result<f64, String>,
    /// Measured over the steady-state window: max |s| (the controller's) and max |e_true|.
    pub s_max: f64,
    pub e_max: f64,
    /// The steady-state window \[s\].
    pub window: [f64; 2],
}

/// The full 3-DOF robot (monolithic loop of nsa-experiment, the "tsm" controller of
/// models/robot-circle.toml, 12 s, with and without an initial offset): per joint the
/// controller's s over the steady-state window and the a-priori prediction of its band, that
/// of the full declared plant (`full_plant_bounds`: lag, hysteresis, friction, encoder,
/// estimator) where its fixed point closes, and the reduced loop's for comparison.
pub fn full_robot_traces(models: &std::path::Path) -> Result<Vec<FullRobotJoint>, VerifyError> {
    let path = models.join("robot-circle.toml");
    let exp = Experiment::load(&path).map_err(|e| VerifyError::Setup(format!("{e}")))?;
    let setup = RobotSetup::from_experiment(&exp)?;
    let (params, reaching) = match exp.law("tsm") {
        Ok(nsa_control::OuterLaw::Tsm {
            params, reaching, ..
        }) => (params, reaching),
        _ => {
            return Err(VerifyError::Setup(format!(
                "{}: no TSM controller named tsm",
                path.display()
            )))
        }
    };
    let [w0, w1] = exp.file.steady_state_window;
    let mut out = Vec::new();
    for (tag, offset) in [("", [0.0; 3]), ("-offset", [0.02, 0.02, 0.005])] {
        let mut e = exp.clone();
        e.initial_offset = offset;
        let law = e
            .law("tsm")
            .map_err(|err| VerifyError::Setup(format!("{err}")))?;
        let run = e.run("tsm", law, true).map_err(|err| VerifyError::Run {
            run: format!("robot-circle tsm{tag}"),
            detail: err.to_string(),
        })?;
        let tr = run.traces.ok_or_else(|| VerifyError::Run {
            run: format!("robot-circle tsm{tag}"),
            detail: "no traces recorded".into(),
        })?;
        for joint in 0..3 {
            let a = setup.amplitude[joint];
            // The fitted sinusoid, widened to cover the circle's range (its residual).
            let case = RobotCase {
                joint,
                tsm: params[joint],
                reaching,
                e0: -offset[joint],
                e_dot0: 0.0,
                ref_scale: if a > 0.0 {
                    1.0 + setup.fit_residual[joint] / a
                } else {
                    1.0
                },
                omega: setup.omega,
                dist_amplitude: 0.0,
                dist_freq_hz: 1.0,
                dist_phase: 0.0,
                link_inertia: exp.file.mismatch.link_inertia,
                payload: exp.file.mismatch.payload,
                damping_factor: exp.file.mismatch.link_damping,
            };
            let reduced = predict_case(&setup, &case);
            let full = reduced.as_ref().map_err(|e| e.to_string()).and_then(|p| {
                let ap = full_plant_bounds(&exp, joint, &p.apriori);
                predict(
                    &case.tsm,
                    reaching,
                    &ap,
                    case.tsm.surface(case.e0, 0.0),
                    case.e0,
                )
                .map_err(|e| e.to_string())
            });
            let (mut s_max, mut e_max) = (0.0f64, 0.0f64);
            for (k, t) in tr.t.iter().enumerate() {
                if *t >= w0 - 1e-12 && *t <= w1 + 1e-12 {
                    s_max = s_max.max(tr.s[k][joint].abs());
                    e_max = e_max.max((tr.q_ref[k][joint] - tr.q[k][joint]).abs());
                }
            }
            out.push(FullRobotJoint {
                joint,
                offset: !tag.is_empty(),
                // The band plus what measuring s adds (the controller's s).
                full_band: full.map(|p| p.band.target + p.bound.states.surface_error),
                reduced_band: reduced
                    .as_ref()
                    .map(|p| p.prediction.band.target)
                    .map_err(|e| e.to_string()),
                s_max,
                e_max,
                window: [w0, w1],
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> RobotSetup {
        setup_from_models(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models"))
            .expect("robot-circle.toml")
    }

    /// Bitwise the same summary on 1 and 2 threads (every case depends on seed, joint and
    /// index only; the fold runs in index order).
    #[test]
    fn the_summary_does_not_depend_on_the_thread_count() {
        let s = setup();
        for joint in 0..3 {
            let a = run_joint(&s, joint, 24, 11, 1).unwrap();
            let b = run_joint(&s, joint, 24, 11, 2).unwrap();
            assert_eq!(format!("{a:?}"), format!("{b:?}"));
        }
        assert!(run_joint(&s, 3, 1, 1, 1).is_err());
    }

    #[test]
    fn interval_sin_covers_samples() {
        for (lo, hi) in [
            (-0.3, 0.2),
            (1.0, 2.0),
            (-2.0, -1.4),
            (3.0, 9.0),
            (0.1, 0.1),
        ] {
            let (is, ic) = (span(lo, hi).sin(), span(lo, hi).cos());
            for k in 0..=200 {
                let x = lo + (hi - lo) * k as f64 / 200.0;
                assert!(is.lo <= x.sin() && x.sin() <= is.hi, "sin {lo} {hi} {x}");
                assert!(ic.lo <= x.cos() && x.cos() <= ic.hi, "cos {lo} {hi} {x}");
            }
        }
        // Tight where monotone: a bug returning [-1, 1] everywhere fails here.
        let iv = span(0.1, 0.2).sin();
        assert!((iv.lo - 0.1f64.sin()).abs() < 1e-12 && (iv.hi - 0.2f64.sin()).abs() < 1e-12);
        let iv = span(0.1, 0.2).cos();
        assert!((iv.lo - 0.2f64.cos()).abs() < 1e-12 && (iv.hi - 0.1f64.cos()).abs() < 1e-12);
        // The extrema inside: cos over [−0.1, 3.2] holds 0 and π.
        assert_eq!(
            (span(-0.1, 3.2).cos().lo, span(-0.1, 3.2).cos().hi),
            (-1.0, 1.0)
        );
        // Outward: the enclosure of a point is not the bare rounded value.
        let p = span(1.0, 1.0).sin();
        assert!(p.lo < 1f64.sin() && 1f64.sin() < p.hi);
    }

    #[test]
    fn the_box_contains_the_inertia_ratio_along_the_reference() {
        let s = setup();
        for joint in 0..3 {
            for idx in 0..20 {
                let c = case_at(&s, joint, 7, idx);
                let truth = s.true_masses(c.link_inertia, c.payload);
                let jb = joint_box(&s, &c, &truth, 0.0, [0.0; 3]);
                for k in 0..400 {
                    let t = k as f64 * 0.01;
                    let q: [f64; 3] = std::array::from_fn(|j| {
                        s.centre[j]
                            + s.amplitude[j] * c.ref_scale * (c.omega * t + s.phase[j]).sin()
                    });
                    let r = truth.mass_matrix(&q)[(joint, joint)]
                        / s.masses.mass_matrix(&q)[(joint, joint)];
                    assert!(
                        r >= jb.ratio[0] && r <= jb.ratio[1],
                        "{joint} {idx} {r} {jb:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_coupling_bound_covers_the_coupling_on_the_box() {
        // Random points of the box with |q̇_j| ≤ V_j: |bias_true − bias_nom| ≤ τ̄_c.
        let s = setup();
        for joint in 0..3 {
            let c = RobotCase {
                link_inertia: 1.2,
                payload: 1.4,
                ..case_at(&s, joint, 3, 1)
            };
            let truth = s.true_masses(c.link_inertia, c.payload);
            let v = [0.5, 0.4, 0.1];
            let e_own = 0.05;
            let jb = joint_box(&s, &c, &truth, e_own, v);
            let mut g = Gen::from_size_and_seed(100, 99);
            let mut worst = 0.0f64;
            for _ in 0..5000 {
                let q: [f64; 3] = std::array::from_fn(|j| {
                    let w = s.amplitude[j] * c.ref_scale + if j == joint { e_own } else { 0.0 };
                    s.centre[j] + uni(&mut g, -w, w)
                });
                let mut vr: [f64; 3] =
                    std::array::from_fn(|j| s.amplitude[j] * c.ref_scale * c.omega);
                vr[joint] = v[joint];
                let qd: [f64; 3] = std::array::from_fn(|j| uni(&mut g, -vr[j], vr[j]));
                let (_, bt) = truth.diagonal_and_bias(&q, &qd);
                let (_, bn) = s.masses.diagonal_and_bias(&q, &qd);
                worst = worst.max((bt[joint] - bn[joint]).abs());
            }
            assert!(
                worst <= jb.coupling,
                "joint {joint}: {worst} > {}",
                jb.coupling
            );
            // Not vacuous: the sampled worst reaches a fair share of the bound.
            assert!(
                worst >= 0.3 * jb.coupling,
                "joint {joint}: {worst} vs {}",
                jb.coupling
            );
        }
    }

    #[test]
    fn the_reference_fit_matches_the_circle() {
        let s = setup();
        // The circle's joint motion is close to a sinusoid (residual well below the amplitude).
        for j in 0..3 {
            assert!(s.amplitude[j] > 0.0);
            assert!(s.fit_residual[j] < 0.1 * s.amplitude[j], "{j}: {s:?}");
        }
    }

    #[test]
    fn every_joint_is_covered_and_holds() {
        let s = setup();
        for joint in 0..3 {
            let sum = run_joint(&s, joint, 60, 1, 0).unwrap();
            assert_eq!(sum.violations, 0, "{sum:?}");
            assert!(sum.covered >= 15, "{sum:?}");
            assert!(sum.reaching_nontrivial >= 3, "{sum:?}");
            assert!(sum.worst_d_ratio > 0.05, "{sum:?}");
        }
    }
}
