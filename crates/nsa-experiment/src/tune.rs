//! PD "optimised parameters" (paper §5.2/§5.3): grid + Nelder–Mead on the closed loop.
//!
//! Cost of a gain set: the RMS tracking error of the PD run over the steady-state window (rad
//! for the single joint; the Cartesian RMSE in m for the robot, the paper's metric), multiplied
//! by 1 + 20·(f_sat − f_allowed) when the motor spends more than the allowed fraction f_allowed
//! of the window saturated (same torque limit as the TSM), and replaced by 10³ when the loop goes
//! unstable (run aborted). Search: a coarse grid over a natural frequency ω and damping ratio ζ
//! (K_p,i = m_i ω², K_d,i = 2ζω m_i, m_i the nominal link inertia at the start configuration),
//! then Nelder–Mead in log-gain space over all 2·n gains from the best grid point. The cost is
//! evaluated robustly: the worst of (the gains on the mismatched plant, the gains ×1.2
//! ([`GAIN_MARGIN`]) on the mismatched plant, the gains on the plant without mismatch), so the
//! optimum keeps a margin against the saturation limit cycle instead of sitting on its edge.

use nsa_control::tuner::nelder_mead;
use nsa_control::{OuterLaw, OuterLawSpec, PdGains, TsmMode, TsmParams};
use nsa_plant::PlantParams;

use crate::{Experiment, ExperimentError, RunMetrics, TuningSpec};

/// Result of [`tune_pd`].
#[derive(Debug, Clone)]
pub struct PdTuning {
    /// Tuned gains per joint.
    pub gains: Vec<PdGains>,
    /// Cost at the optimum.
    pub cost: f64,
    /// Closed-loop evaluations used.
    pub evaluations: usize,
    /// Metrics of the tuned PD run.
    pub metrics: RunMetrics,
    /// Best grid point (ω, ζ).
    pub grid_best: (f64, f64),
}

fn default_spec() -> TuningSpec {
    TuningSpec {
        omega: vec![10.0, 20.0, 40.0, 80.0, 160.0],
        zeta: vec![0.5, 0.8, 1.2],
        max_evaluations: 200,
        allowed_saturation: 0.02,
    }
}

/// Robust cost: the worst of [`pd_cost`] at the gains, at all gains scaled by `1 + margin`,
/// and at the gains on the plant without mismatch (without this the optimiser parks the gains
/// on the edge of the saturation limit cycle, where a rounding of the printed gains or a lighter
/// payload tips the loop over).
pub fn robust_pd_cost(
    exp: &Experiment,
    gains: &[PdGains],
    allowed_saturation: f64,
    margin: f64,
) -> Result<(f64, RunMetrics), ExperimentError> {
    let (c0, m0) = pd_cost(exp, gains, allowed_saturation)?;
    if c0 >= 1e3 {
        return Ok((c0, m0));
    }
    let scaled: Vec<PdGains> = gains
        .iter()
        .map(|g| PdGains {
            kp: g.kp * (1.0 + margin),
            kd: g.kd * (1.0 + margin),
        })
        .collect();
    let (c1, _) = pd_cost(exp, &scaled, allowed_saturation)?;
    let (c2, _) = pd_cost(&without_mismatch(exp), gains, allowed_saturation)?;
    Ok((c0.max(c1).max(c2), m0))
}

/// The same experiment with the real plant equal to the controller's model (no mismatch).
pub fn without_mismatch(exp: &Experiment) -> Experiment {
    let mut e = exp.clone();
    e.actual = e.nominal;
    e
}

/// Gain margin required by the tuner.
pub const GAIN_MARGIN: f64 = 0.2;

/// Cost of one PD gain set (see the module docs).
pub fn pd_cost(
    exp: &Experiment,
    gains: &[PdGains],
    allowed_saturation: f64,
) -> Result<(f64, RunMetrics), ExperimentError> {
    if gains
        .iter()
        .any(|g| !(g.kp.is_finite() && g.kp > 0.0 && g.kd.is_finite() && g.kd >= 0.0))
    {
        return Err(ExperimentError::Invalid {
            path: exp.path.display().to_string(),
            name: "pd gains".into(),
            reason: "non-positive or non-finite gain".into(),
        });
    }
    law_cost(
        exp,
        "pd",
        &OuterLawSpec::Pd {
            joints: gains.to_vec(),
        },
        allowed_saturation,
    )
}

/// Cost of any outer law (the same definition for PD and TSM, see the module docs).
pub fn law_cost(
    exp: &Experiment,
    label: &str,
    spec: &OuterLawSpec,
    allowed_saturation: f64,
) -> Result<(f64, RunMetrics), ExperimentError> {
    let law = OuterLaw::from_spec(spec, exp.n_joints())?;
    let m = exp.run(label, law, false)?.metrics;
    if m.failure.is_some() {
        return Ok((1e3, m));
    }
    let base = match m.cartesian_rmse_mm {
        Some(mm) => mm * 1e-3,
        None => m.rms_error[0],
    };
    let sat = m.saturation_fraction.iter().cloned().fold(0.0, f64::max);
    let penalty = if sat > allowed_saturation {
        1.0 + 20.0 * (sat - allowed_saturation)
    } else {
        1.0
    };
    Ok((base * penalty, m))
}

/// Nominal link inertias at the start configuration.
fn nominal_inertias(exp: &Experiment) -> Result<Vec<f64>, ExperimentError> {
    Ok(match &exp.nominal {
        PlantParams::SingleJoint(s) => vec![s.link_inertia],
        PlantParams::Robot3dof(r) => {
            let q0 = exp.reference.sample(exp.file.t0)?.q;
            let m = r.masses.mass_matrix(&q0);
            vec![m[(0, 0)], m[(1, 1)], m[(2, 2)]]
        }
    })
}

/// Tune the PD gains of an experiment.
pub fn tune_pd(exp: &Experiment) -> Result<PdTuning, ExperimentError> {
    tune_pd_with_progress(exp, &mut |_, _| {})
}

/// A tuner's progress: `(evaluations done, budget)`, the budget being the grid, the
/// Nelder–Mead limit and the final run (the search may stop before it).
pub type TuneProgress<'a> = &'a mut dyn FnMut(usize, usize);

/// [`tune_pd`], reporting every closed-loop cost evaluation to `progress`.
pub fn tune_pd_with_progress(
    exp: &Experiment,
    progress: TuneProgress<'_>,
) -> Result<PdTuning, ExperimentError> {
    let spec = exp.file.tuning.clone().unwrap_or_else(default_spec);
    let budget = spec.omega.len() * spec.zeta.len() + spec.max_evaluations + 1;
    let inertia = nominal_inertias(exp)?;
    let n = exp.n_joints();
    let to_gains = |x: &[f64]| -> Vec<PdGains> {
        (0..n)
            .map(|i| PdGains {
                kp: x[2 * i],
                kd: x[2 * i + 1],
            })
            .collect()
    };
    let mut evals = 0usize;
    let mut best: Option<(Vec<f64>, f64, (f64, f64))> = None;
    for &w in &spec.omega {
        for &z in &spec.zeta {
            let x: Vec<f64> = (0..n)
                .flat_map(|i| [inertia[i] * w * w, 2.0 * z * w * inertia[i]])
                .collect();
            let (c, _) = robust_pd_cost(exp, &to_gains(&x), spec.allowed_saturation, GAIN_MARGIN)?;
            evals += 1;
            progress(evals, budget);
            if best.as_ref().is_none_or(|b| c < b.1) {
                best = Some((x, c, (w, z)));
            }
        }
    }
    let (x0, _, grid_best) = best.ok_or_else(|| ExperimentError::Invalid {
        path: exp.path.display().to_string(),
        name: "tuning".into(),
        reason: "empty grid".into(),
    })?;
    let mut done = evals;
    let (x, nm_evaluations) = minimise_in_log_space(&x0, spec.max_evaluations, |x| {
        done += 1;
        progress(done, budget);
        robust_pd_cost(exp, &to_gains(x), spec.allowed_saturation, GAIN_MARGIN).map(|(c, _)| c)
    })?;
    let gains = to_gains(&x);
    let (cost, metrics) = robust_pd_cost(exp, &gains, spec.allowed_saturation, GAIN_MARGIN)?;
    progress(budget, budget);
    Ok(PdTuning {
        gains,
        cost,
        evaluations: evals + nm_evaluations + 1,
        metrics,
        grid_best,
    })
}

/// Result of [`tune_tsm`].
#[derive(Debug, Clone)]
pub struct TsmTuning {
    /// Tuned parameters per joint.
    pub params: Vec<TsmParams>,
    /// Robust cost at the optimum.
    pub cost: f64,
    /// Closed-loop evaluations used.
    pub evaluations: usize,
    /// Metrics of the tuned TSM run.
    pub metrics: RunMetrics,
}

fn scaled_tsm(base: &[TsmParams], x: &[f64]) -> Vec<TsmParams> {
    base.iter()
        .enumerate()
        .map(|(i, p)| TsmParams {
            alpha: x[2 * i],
            alpha_t: x[2 * i + 1],
            ..*p
        })
        .collect()
}

/// Robust TSM cost: the worst of the parameters, α, α̃, β̃ all scaled by `1 + margin`, and the
/// parameters on the plant without mismatch (same scenarios as [`robust_pd_cost`]).
pub fn robust_tsm_cost(
    exp: &Experiment,
    params: &[TsmParams],
    allowed_saturation: f64,
    margin: f64,
) -> Result<(f64, RunMetrics), ExperimentError> {
    let spec = |joints: Vec<TsmParams>| OuterLawSpec::Tsm {
        joints,
        mode: TsmMode::Corrected,
        reaching: Default::default(),
    };
    let (c0, m0) = law_cost(exp, "tsm", &spec(params.to_vec()), allowed_saturation)?;
    if c0 >= 1e3 {
        return Ok((c0, m0));
    }
    let hi: Vec<TsmParams> = params
        .iter()
        .map(|p| TsmParams {
            alpha: p.alpha * (1.0 + margin),
            alpha_t: p.alpha_t * (1.0 + margin),
            beta_t: p.beta_t * (1.0 + margin),
            ..*p
        })
        .collect();
    let (c1, _) = law_cost(exp, "tsm", &spec(hi), allowed_saturation)?;
    let (c2, _) = law_cost(
        &without_mismatch(exp),
        "tsm",
        &spec(params.to_vec()),
        allowed_saturation,
    )?;
    Ok((c0.max(c1).max(c2), m0))
}

/// Tune the TSM exactly like the PD (same cost, same 20 % margin, same budget): starting from
/// the experiment's `tsm` entry, a grid of common multipliers on (α, α̃), then Nelder–Mead in log
/// space on (α_i, α̃_i) of every joint; β, χ, γ, β̃, ρ, δ stay as in the file. The paper
/// optimised only the PD; this gives the comparison with equal tuning effort.
pub fn tune_tsm(exp: &Experiment) -> Result<TsmTuning, ExperimentError> {
    tune_tsm_with_progress(exp, &mut |_, _| {})
}

/// [`tune_tsm`], reporting every closed-loop cost evaluation to `progress`.
pub fn tune_tsm_with_progress(
    exp: &Experiment,
    progress: TuneProgress<'_>,
) -> Result<TsmTuning, ExperimentError> {
    const MULTIPLIERS: [f64; 5] = [0.5, 0.75, 1.0, 1.5, 2.0];
    let spec = exp.file.tuning.clone().unwrap_or_else(default_spec);
    let budget = MULTIPLIERS.len() * MULTIPLIERS.len() + spec.max_evaluations + 1;
    let base = match exp.law("tsm")? {
        OuterLaw::Tsm { params, .. } => params[..exp.n_joints()].to_vec(),
        OuterLaw::Pd { .. } => {
            return Err(ExperimentError::Invalid {
                path: exp.path.display().to_string(),
                name: "controllers.tsm".into(),
                reason: "the controller named tsm is not a TSM law".into(),
            })
        }
    };
    let n = exp.n_joints();
    let x_file: Vec<f64> = base.iter().flat_map(|p| [p.alpha, p.alpha_t]).collect();
    let mut evals = 0usize;
    let mut best: Option<(Vec<f64>, f64)> = None;
    for ma in MULTIPLIERS {
        for mt in MULTIPLIERS {
            let x: Vec<f64> = (0..n)
                .flat_map(|i| [x_file[2 * i] * ma, x_file[2 * i + 1] * mt])
                .collect();
            let (c, _) = robust_tsm_cost(
                exp,
                &scaled_tsm(&base, &x),
                spec.allowed_saturation,
                GAIN_MARGIN,
            )?;
            evals += 1;
            progress(evals, budget);
            if best.as_ref().is_none_or(|b| c < b.1) {
                best = Some((x, c));
            }
        }
    }
    let (x0, _) = best.unwrap_or((x_file, f64::MAX));
    let mut done = evals;
    let (x, nm_evaluations) = minimise_in_log_space(&x0, spec.max_evaluations, |x| {
        done += 1;
        progress(done, budget);
        robust_tsm_cost(
            exp,
            &scaled_tsm(&base, x),
            spec.allowed_saturation,
            GAIN_MARGIN,
        )
        .map(|(c, _)| c)
    })?;
    let params = scaled_tsm(&base, &x);
    let (cost, metrics) = robust_tsm_cost(exp, &params, spec.allowed_saturation, GAIN_MARGIN)?;
    progress(budget, budget);
    Ok(TsmTuning {
        params,
        cost,
        evaluations: evals + nm_evaluations + 1,
        metrics,
    })
}

/// Nelder–Mead on the logarithms of positive gains `x0` (so every gain stays positive and the
/// initial simplex steps are relative, 0.4 in ln), at most `max_evaluations` cost evaluations.
/// The first error of the cost function (a run that could not be set up, not a poor run)
/// aborts the tuning with that error. Returns the best gains found and the number of
/// evaluations used.
fn minimise_in_log_space(
    x0: &[f64],
    max_evaluations: usize,
    mut cost: impl FnMut(&[f64]) -> Result<f64, ExperimentError>,
) -> Result<(Vec<f64>, usize), ExperimentError> {
    let log0: Vec<f64> = x0.iter().map(|v| v.ln()).collect();
    let mut first_error: Option<ExperimentError> = None;
    let mut x = vec![0.0; x0.len()];
    let res = nelder_mead(
        |lx| {
            for (xi, l) in x.iter_mut().zip(lx) {
                *xi = l.exp();
            }
            cost(&x).unwrap_or_else(|e| {
                first_error.get_or_insert(e);
                f64::INFINITY
            })
        },
        &log0,
        &vec![0.4; x0.len()],
        max_evaluations,
        1e-4,
    );
    match first_error {
        Some(e) => Err(e),
        None => Ok((res.best.iter().map(|v| v.exp()).collect(), res.evaluations)),
    }
}
