//! The catalogue of the claims table: for every row its id, the claim in words and what the
//! paper says ([`Claim`]), and the notes every table carries. The sections of the
//! table fill in what was computed and measured; the texts live here, in the
//! order of the table.

use std::borrow::Cow;

use crate::certify::CertBox;

/// What a row claims: its id (stable, the key of `claims.json` and of the JUnit testcase), the
/// claim in words and what the paper says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Claim {
    pub id: Cow<'static, str>,
    pub claim: Cow<'static, str>,
    pub paper: Cow<'static, str>,
}

impl Claim {
    /// A claim of fixed text.
    pub const fn fixed(id: &'static str, claim: &'static str, paper: &'static str) -> Claim {
        Claim {
            id: Cow::Borrowed(id),
            claim: Cow::Borrowed(claim),
            paper: Cow::Borrowed(paper),
        }
    }

    /// A claim whose text depends on its case (a robot joint, a certificate's box).
    pub fn owned(id: String, claim: String, paper: String) -> Claim {
        Claim {
            id: Cow::Owned(id),
            claim: Cow::Owned(claim),
            paper: Cow::Owned(paper),
        }
    }
}

/// The note on what "a priori" means in the table.
pub const NOTE_A_PRIORI: &str = "A-priori basis: every predicted number is computed before the \
     run from declared quantities only (gains, T, the parameter box, disturbance, friction and \
     hysteresis levels, encoder resolution, the estimator's and the inner loop's design); the \
     state magnitudes the perturbation bound needs are derived from the bound on |s| by a fixed \
     point (crate::reduced::predict), never measured. A full-plant trace prediction starts from \
     the measured state at the window start (its initial condition) and nothing else.";

/// The note on the informational rows and the tightness.
pub const NOTE_INFORMATIONAL: &str = "Informational rows compare with the paper's numbers or \
     show measurements the analysis cannot predict; they never fail the run. Tightness = \
     measured/predicted (for a lower bound: predicted/measured); a check that states a factor \
     also fails when its prediction is looser than that factor.";

/// The note of a run without packaged FMUs.
pub const NOTE_MONOLITHIC: &str = "No packaged FMUs given: traces come from nsa-experiment's \
     monolithic loop (the FMU tests show it equals the co-simulation to 1e-9).";

pub const COSIM_EQUALS_MONOLITHIC: Claim = Claim::fixed(
    "cosim-equals-monolithic",
    "The FMU co-simulation (Jacobi, nsa-master) is the monolithic closed loop",
    "(not a paper claim: precondition of every trace check)",
);

pub const EQ15_PRINTED: Claim = Claim::fixed(
    "eq15-printed",
    "Eq. (15) as printed, read in its own sign convention (e' = theta_l - theta_exp) and realised through the inner loop, makes the joint track",
    "a = -a~s - b~sig(s)^rho + qdd_exp - a e_dot/(b + x g|e_dot|^(g-1)) (the bracket of Eq. (15))",
);

pub const EQ15_PRINTED_MOTOR_TORQUE: Claim = Claim::fixed(
    "eq15-printed-motor-torque",
    "The control law Eq. (15) as printed, as a literal motor-torque law, makes the joint track (TSM, Eq. (13)-(16))",
    "tau_m = (1/R1R2)(J_e(-a~s - b~sig(s)^rho + qdd_exp - a e_dot/(b + x g|e_dot|^(g-1))) + b_e q_dot) + J_eq qdd_r + b_eq qd_r",
);

pub const EQ15_CORRECTED: Claim = Claim::fixed(
    "eq15-corrected",
    "The law realises s_dot = -a~ s - b~ psi(s) + d with |d| <= d_max (Eq. (24)-(28))",
    "s_dot = -a~s - b~sig(s)^rho - R1R2 D (b + x g|e_dot|^(g-1))/J_e (Eq. (28))",
);

pub const EQ20_22_REACHING: Claim = Claim::fixed(
    "eq20-22-reaching",
    "s reaches 0 in finite time; Lemma 1 with V = s^2/2 bounds the time (Eq. (17)-(22))",
    "V_dot = -2a~V - 2b~V^((1+rho)/2) (Eq. (21))",
);

pub const EQ23_PRINTED: Claim = Claim::fixed(
    "eq23-printed",
    "Reaching time bound Eq. (23) as printed",
    "T <= ln((2b~V0^(1-(1+rho)/2) + 2a~)/(2a~)) / (2b~(1-(1+rho)/2))",
);

pub const EQ23_PRINTED_CASES: Claim = Claim::fixed(
    "eq23-printed-cases",
    "Reaching time bound Eq. (23) as printed, over generated gains",
    "T <= ln((2b~V0^(1-(1+rho)/2) + 2a~)/(2a~)) / (2b~(1-(1+rho)/2))",
);

pub const EQ16_BOUNDARY_LAYER: Claim = Claim::fixed(
    "eq16-boundary-layer",
    "The saturation sat(s/delta) removes chattering while keeping finite-time convergence (Eq. (16))",
    "replace sgn(s)^rho by sat(s/delta)",
);

pub const SLIDING_PHASE: Claim = Claim::fixed(
    "sliding-phase",
    "On s = 0 the error converges (the paper calls the whole scheme finite-time)",
    "s = a e + b e_dot + x sig(e_dot)^g with 1 < g < 2 (Eq. (13)); finite-time stability claimed",
);

pub const EQ24_34_PROPERTY: Claim = Claim::fixed(
    "eq24-34-property",
    "Under bounded parameter error and disturbance the state still converges in finite time (Eq. (24)-(34))",
    "s_dot = -a~' s - b~' sig(s)^rho with a~' = a~ + R1R2 D G/(J_e s) (Eq. (30)-(31)), finite time (Eq. (34))",
);

const EQUILIBRIUM_CLAIM: &str = "The ultimate bound s* of the reaching law under |d| <= d_max is attained by a constant disturbance (Eq. (24)-(34))";
const EQUILIBRIUM_PAPER: &str = "bounded D is rejected to a neighbourhood of s = 0 (Eq. (34))";
pub const EQ24_34_EQUILIBRIUM_SAT: Claim = Claim::fixed(
    "eq24-34-equilibrium-sat",
    EQUILIBRIUM_CLAIM,
    EQUILIBRIUM_PAPER,
);
pub const EQ24_34_EQUILIBRIUM_SAT_LAYER: Claim = Claim::fixed(
    "eq24-34-equilibrium-sat-layer",
    EQUILIBRIUM_CLAIM,
    EQUILIBRIUM_PAPER,
);
pub const EQ24_34_EQUILIBRIUM_POWER: Claim = Claim::fixed(
    "eq24-34-equilibrium-power",
    EQUILIBRIUM_CLAIM,
    EQUILIBRIUM_PAPER,
);

pub const TSM_VALIDATION: Claim = Claim::fixed(
    "tsm-validation",
    "Every prediction assumes 0 < rho < 1, 1 < gamma < 2 and positive gains; the controller refuses anything else",
    "rho > 0 (the paper asks no more)",
);

const TRACE_CLAIM: &str = "Robustness on the full NSA joint (friction, hysteresis, inner loop, estimation, 10 % J and 50 % b mismatch)";
const TRACE_PAPER: &str = "bounded D is rejected, convergence in finite time (Eq. (34))";
pub const EQ24_34_TRACE_BAND: Claim = Claim::fixed("eq24-34-trace-band", TRACE_CLAIM, TRACE_PAPER);
pub const EQ24_34_TRACE_ERROR: Claim =
    Claim::fixed("eq24-34-trace-error", TRACE_CLAIM, TRACE_PAPER);
pub const EQ24_34_TRACE_POWER: Claim =
    Claim::fixed("eq24-34-trace-power", TRACE_CLAIM, TRACE_PAPER);

pub const EQ24_34_TRACE_MAPPING: Claim = Claim::fixed(
    "eq24-34-trace-mapping",
    "The lumped perturbation D of the full plant is covered by the a-priori bound",
    "D: inertia/damping changes, elastic-element losses, external torque (Eq. (25))",
);

pub const FULL_JOINT_GENERATED: Claim = Claim::fixed(
    "full-joint-generated",
    "Under bounded parameter error, disturbance, friction, hysteresis, quantisation and estimation the full NSA joint's s obeys the perturbation mapping and stays in its band (Eq. (24)-(34), full plant)",
    "bounded D is rejected to a neighbourhood of s = 0 (Eq. (34))",
);

const EXP1_PREDICTED_PAPER: &str =
    "(not a paper claim: our prediction of the experiment before running it)";
pub const EXP1_TSM_ERROR_PREDICTED: Claim = Claim::fixed(
    "exp1-tsm-error-predicted",
    "Single joint, theta_exp = 0.5 sin(2t): the steady-state error of 'tsm' is what the declared model predicts",
    EXP1_PREDICTED_PAPER,
);
pub const EXP1_PD_ERROR_PREDICTED: Claim = Claim::fixed(
    "exp1-pd-error-predicted",
    "Single joint, theta_exp = 0.5 sin(2t): the steady-state error of 'pd-cascade' is what the declared model predicts",
    EXP1_PREDICTED_PAPER,
);
pub const EXP1_TSM_OPTIMISED_ERROR_PREDICTED: Claim = Claim::fixed(
    "exp1-tsm-optimised-error-predicted",
    "Single joint, theta_exp = 0.5 sin(2t): the steady-state error of 'tsm-optimised' is what the declared model predicts",
    EXP1_PREDICTED_PAPER,
);

pub const EXP1_VARIANTS_ERROR_PREDICTED: Claim = Claim::fixed(
    "exp1-variants-error-predicted",
    "The declared model predicts the full joint's steady-state error across gains and mismatch boxes (a subset of cases on the full NSA joint)",
    "(not a paper claim: our prediction of the full joint before running it)",
);

pub const EXP1_TSM_ERROR: Claim = Claim::fixed(
    "exp1-tsm-error",
    "Single joint, theta_exp = 0.5 sin(2t): TSM stabilised error about 0.001 rad (paper §5.2, Figure 6)",
    "about 0.001 rad",
);

pub const EXP1_PD_ERROR: Claim = Claim::fixed(
    "exp1-pd-error",
    "Single joint: optimised PD stabilised error below 0.002 rad (paper §5.2, Figure 5)",
    "< 0.002 rad",
);

pub const EXP1_TSM_BETTER: Claim = Claim::fixed(
    "exp1-tsm-better",
    "Single joint: TSM tracks better than the optimised PD (paper §5.2)",
    "TSM error smaller than PD",
);

pub const EXP1_TSM_OPTIMISED_BETTER: Claim = Claim::fixed(
    "exp1-tsm-optimised-better",
    "Single joint: TSM (gains optimised with the PD's cost and budget) tracks better than the optimised PD (paper §5.2)",
    "TSM error smaller than PD",
);

pub const EXP2_RMSE: Claim = Claim::fixed(
    "exp2-rmse",
    "3-DOF circle: Cartesian RMSE TSM 1.23 mm vs PD 2.37 mm (paper §5.3, Figure 9)",
    "TSM 1.23 mm, PD 2.37 mm (ratio 0.52)",
);

pub const EXP2_RMSE_OPTIMISED: Claim = Claim::fixed(
    "exp2-rmse-optimised",
    "3-DOF circle: TSM (optimised gains) RMSE below the optimised PD's (paper §5.3: 1.23 vs 2.37 mm)",
    "TSM 1.23 mm, PD 2.37 mm (ratio 0.52)",
);

pub const EXP2_JOINTS: Claim = Claim::fixed(
    "exp2-joints",
    "3-DOF: TSM joint errors below PD's on every joint; joints 1-2 below 0.002 rad (paper §5.3, Figure 10)",
    "joints 1, 2 mean error < 0.002 rad; TSM < PD on all three",
);

/// Every claim of fixed text, in the order of the table.
pub const FIXED: [&Claim; 30] = [
    &COSIM_EQUALS_MONOLITHIC,
    &EQ15_PRINTED,
    &EQ15_PRINTED_MOTOR_TORQUE,
    &EQ15_CORRECTED,
    &EQ20_22_REACHING,
    &EQ23_PRINTED,
    &EQ23_PRINTED_CASES,
    &EQ16_BOUNDARY_LAYER,
    &SLIDING_PHASE,
    &EQ24_34_PROPERTY,
    &EQ24_34_EQUILIBRIUM_SAT,
    &EQ24_34_EQUILIBRIUM_SAT_LAYER,
    &EQ24_34_EQUILIBRIUM_POWER,
    &TSM_VALIDATION,
    &EQ24_34_TRACE_BAND,
    &EQ24_34_TRACE_ERROR,
    &EQ24_34_TRACE_POWER,
    &EQ24_34_TRACE_MAPPING,
    &FULL_JOINT_GENERATED,
    &EXP1_TSM_ERROR_PREDICTED,
    &EXP1_PD_ERROR_PREDICTED,
    &EXP1_TSM_OPTIMISED_ERROR_PREDICTED,
    &EXP1_VARIANTS_ERROR_PREDICTED,
    &EXP1_TSM_ERROR,
    &EXP1_PD_ERROR,
    &EXP1_TSM_BETTER,
    &EXP1_TSM_OPTIMISED_BETTER,
    &EXP2_RMSE,
    &EXP2_RMSE_OPTIMISED,
    &EXP2_JOINTS,
];

/// `robot-joint<i>-generated`: the generated cases of robot joint `joint` (0-based).
pub fn robot_joint_generated(joint: usize) -> Claim {
    Claim::owned(
        format!("robot-joint{}-generated", joint + 1),
        format!(
            "Joint {} of the 3-DOF robot under the TSM law: bounded model error and disturbance are rejected to a band (Eq. (24)-(34))",
            joint + 1
        ),
        "each joint of the 3-DOF robot tracks under the TSM law (§5.3, Figure 9), robust by Eq. (24)-(34)".into(),
    )
}

/// `robot-joint<i>-full-trace[-offset]`: robot joint `joint` (0-based) in the full 3-DOF
/// robot's run on the circle, started on the reference or with an initial offset.
pub fn robot_joint_full_trace(joint: usize, offset: bool) -> Claim {
    Claim::owned(
        format!(
            "robot-joint{}-full-trace{}",
            joint + 1,
            if offset { "-offset" } else { "" }
        ),
        format!(
            "Joint {} of the full 3-DOF robot (circle{}): s stays in the predicted band (Eq. (24)-(34))",
            joint + 1,
            if offset { ", initial offset" } else { "" }
        ),
        "the TSM law on the 3-DOF robot (§5.3, Figure 9)".into(),
    )
}

/// `cert-<name>`: the interval certificate of the box `spec`.
pub fn certificate(spec: &CertBox) -> Claim {
    Claim::owned(
        format!("cert-{}", spec.name),
        format!(
            "interval certificate: quasi-sliding band invariant and reached within the \
             predicted samples, |J/J^-1| <= {}, |b/b^-1| <= {}, |tau_d| <= {} N m, \
             |e| <= {} rad, |s| <= {} rad/s",
            spec.inertia_rel_error,
            spec.damping_rel_error,
            spec.disturbance_max,
            spec.e_max,
            spec.s_max
        ),
        "Eq. (24)-(34): bounded perturbation, the sliding variable converges to a \
         neighbourhood of s = 0 in finite time"
            .into(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every id is unique and in kebab case (the JSON and JUnit keys).
    #[test]
    fn the_ids_are_unique_kebab_case() {
        let mut ids: Vec<String> = FIXED.iter().map(|c| c.id.to_string()).collect();
        ids.extend((0..3).map(|j| robot_joint_generated(j).id.into_owned()));
        ids.extend(
            (0..3)
                .flat_map(|j| [false, true].map(|o| robot_joint_full_trace(j, o).id.into_owned())),
        );
        for id in &ids {
            assert!(
                id.chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-'),
                "{id}"
            );
        }
        let n = ids.len();
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), n);
        assert_eq!(
            robot_joint_full_trace(1, true).id,
            "robot-joint2-full-trace-offset"
        );
    }
}
