//! The reproduction of the paper as a library: the pipeline behind `nsa-cosim reproduce`
//! ([`reproduce`]), the runs in one shape ([`RunData`]), the paper's numbers ([`paper`]), the
//! figures ([`figures`], drawn by [`plots`]), `report.md` ([`markdown`]), `summary.json`
//! ([`summary`]) with its [`provenance`], the digests of the deterministic outputs
//! ([`digest`]), and plots of a user's own recordings ([`plot_run`], `nsa-cosim plot`).
//!
//! A run comes either from the co-simulation of the two FMUs through the master
//! ([`RunData::from_cosim`], what `reproduce` reports) or from the monolithic loop of
//! `nsa-experiment` ([`RunData::from_monolithic`], the reference the co-simulation is compared
//! against). Metrics of both are computed by the same accumulator
//! (`nsa_experiment::metrics::MetricsAccumulator`, Eq. (35) with its missing square restored),
//! so the two are comparable number for number.

#![forbid(unsafe_code)]

pub mod campaign;
pub mod digest;
pub mod figures;
pub mod markdown;
pub mod mechanism;
pub mod plot_run;
pub mod plots;
pub mod reproduce;
pub mod summary;
pub mod systems;
pub mod verification;

/// Version, commit, date and machine of a run (shared with the master's MCAP metadata).
pub use nsa_master::provenance;

use nsa_experiment::metrics::MetricsAccumulator;
use nsa_experiment::{Experiment, RunMetrics};
use std::path::PathBuf;

/// The numbers the paper reports (§5.2, §5.3, Figures 5–10).
pub mod paper {
    /// Single joint, PD: "the stabilized error is lower than 0.002 rad" (§5.2, Figure 5).
    pub const SINGLE_JOINT_PD_MAX_RAD: f64 = 0.002;
    /// Single joint, TSM: "the stabilized error is about 0.001 rad" (§5.2, Figure 6).
    pub const SINGLE_JOINT_TSM_MAX_RAD: f64 = 0.001;
    /// Circle, TSM: "its root mean square error value is 1.23 mm" (§5.3, Figure 9a, Eq. (35)).
    pub const CIRCLE_TSM_RMSE_MM: f64 = 1.23;
    /// Circle, PD: "the 2.37 mm value pertaining to the PD controller" (§5.3, Figure 9b).
    pub const CIRCLE_PD_RMSE_MM: f64 = 2.37;
    /// Circle, joints 1 and 2: "mean tracking errors ... lower than 0.002 rad in both the PD
    /// controller and TSM controller" (§5.3, Figure 10a–b).
    pub const CIRCLE_ROTARY_MEAN_RAD: f64 = 0.002;
}

/// Errors turning recorded traces into a [`RunData`].
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    /// A variable the report needs was not recorded.
    #[error("run '{run}': the recording has no column '{column}' (recorded: {available})")]
    MissingColumn {
        run: String,
        column: String,
        available: String,
    },
    /// Nothing was recorded.
    #[error("run '{run}': the recording is empty")]
    Empty { run: String },
    /// The reference of the experiment could not be evaluated.
    #[error("run '{run}': reference at t = {t}: {message}")]
    Reference {
        run: String,
        t: f64,
        message: String,
    },
}

/// End-effector positions (x, y, z) \[m\], desired and achieved.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Cartesian {
    pub p_ref: [Vec<f64>; 3],
    pub p: [Vec<f64>; 3],
}

/// One closed-loop run in the shape the report needs: per-joint columns sampled at t_k.
#[derive(Debug, Clone)]
pub struct RunData {
    /// Experiment name ("single-joint-sine", "robot-circle").
    pub experiment: String,
    /// Controller label ("tsm", "pd-paper", "pd-cascade", "tsm-optimised").
    pub controller: String,
    /// How the run was computed (one line, for the report).
    pub source: String,
    /// t_k \[s\].
    pub t: Vec<f64>,
    /// Per joint: reference q_exp(t_k).
    pub q_ref: Vec<Vec<f64>>,
    /// Per joint: true link position q(t_k).
    pub q: Vec<Vec<f64>>,
    /// Per joint: e = q_exp − q (true position, as the metrics use it).
    pub e: Vec<Vec<f64>>,
    /// Per joint: the controller's sliding variable s, Eq. (13) (0 for PD).
    pub s: Vec<Vec<f64>>,
    /// Per joint: applied motor torque [N·m].
    pub tau_m: Vec<Vec<f64>>,
    /// Robot only.
    pub cartesian: Option<Cartesian>,
    /// Metrics over the experiment's steady-state window.
    pub metrics: RunMetrics,
    /// Recordings written for this run (relative to the output directory).
    pub recordings: Vec<PathBuf>,
    /// Wall time of the stepping loop \[s\].
    pub wall_s: f64,
    /// The law's step probe (the tuner's damping measure, monolithic), when computed.
    pub probe: Option<nsa_experiment::tune::StepProbe>,
}

impl RunData {
    /// Number of joints.
    pub fn n_joints(&self) -> usize {
        self.q.len()
    }

    /// A run of the monolithic loop (`Experiment::run` with traces).
    pub fn from_monolithic(
        exp: &Experiment,
        metrics: RunMetrics,
        traces: &nsa_experiment::Traces,
        wall_s: f64,
    ) -> Self {
        let n = exp.n_joints();
        let col = |v: &Vec<[f64; 3]>, i: usize| v.iter().map(|x| x[i]).collect::<Vec<f64>>();
        let q_ref: Vec<Vec<f64>> = (0..n).map(|i| col(&traces.q_ref, i)).collect();
        let q: Vec<Vec<f64>> = (0..n).map(|i| col(&traces.q, i)).collect();
        let e = (0..n)
            .map(|i| q_ref[i].iter().zip(&q[i]).map(|(r, y)| r - y).collect())
            .collect();
        let cartesian = (!traces.p.is_empty()).then(|| Cartesian {
            p_ref: std::array::from_fn(|j| col(&traces.p_ref, j)),
            p: std::array::from_fn(|j| col(&traces.p, j)),
        });
        RunData {
            probe: None,
            experiment: exp.file.name.clone(),
            controller: metrics.controller.clone(),
            source: "monolithic loop (nsa-experiment)".into(),
            t: traces.t.clone(),
            q_ref,
            q,
            e,
            s: (0..n).map(|i| col(&traces.s, i)).collect(),
            tau_m: (0..n).map(|i| col(&traces.tau_m, i)).collect(),
            cartesian,
            metrics,
            recordings: Vec::new(),
            wall_s,
        }
    }

    /// A co-simulation run from the master's in-memory traces. Columns are found by variable
    /// name whatever the instance is called: `q_exp[i]`, `s[i]`, `tau_m[i]` of the controller
    /// FMU and `q_l[i]`, `p_ee[j]` of the plant FMU. The desired end-effector position is the
    /// experiment's reference (the controller FMU does not output it), the torque limit for the
    /// saturation fraction that of the experiment's real plant.
    pub fn from_cosim(
        exp: &Experiment,
        controller: &str,
        traces: &nsa_master::record::Traces,
        source: String,
        wall_s: f64,
    ) -> Result<Self, TraceError> {
        let run = format!("{}/{}", exp.file.name, controller);
        if traces.time.is_empty() {
            return Err(TraceError::Empty { run });
        }
        let find = |var: &str| -> Result<Vec<f64>, TraceError> {
            let hit = traces
                .names
                .iter()
                .find(|n| n.split_once('.').is_some_and(|(_, v)| v == var));
            match hit.and_then(|n| traces.column(n)) {
                Some(c) => Ok(c),
                None => Err(TraceError::MissingColumn {
                    run: run.clone(),
                    column: format!("<instance>.{var}"),
                    available: traces.names.join(", "),
                }),
            }
        };
        let n = exp.n_joints();
        let mut q_ref = Vec::with_capacity(n);
        let mut q = Vec::with_capacity(n);
        let mut s = Vec::with_capacity(n);
        let mut tau_m = Vec::with_capacity(n);
        for i in 1..=n {
            q_ref.push(find(&format!("q_exp[{i}]"))?);
            q.push(find(&format!("q_l[{i}]"))?);
            s.push(find(&format!("s[{i}]"))?);
            tau_m.push(find(&format!("tau_m[{i}]"))?);
        }
        let e: Vec<Vec<f64>> = (0..n)
            .map(|i| q_ref[i].iter().zip(&q[i]).map(|(r, y)| r - y).collect())
            .collect();
        let t = traces.time.clone();
        let robot = exp.error_units().len() == 3;
        let cartesian = if robot {
            let p: [Vec<f64>; 3] = [find("p_ee[1]")?, find("p_ee[2]")?, find("p_ee[3]")?];
            let mut p_ref: [Vec<f64>; 3] = Default::default();
            for &tk in &t {
                let r = exp
                    .reference
                    .sample(tk)
                    .map_err(|e| TraceError::Reference {
                        run: run.clone(),
                        t: tk,
                        message: e.to_string(),
                    })?;
                let pr = r.p.ok_or_else(|| TraceError::Reference {
                    run: run.clone(),
                    t: tk,
                    message: "the robot experiment's reference has no Cartesian position".into(),
                })?;
                for j in 0..3 {
                    p_ref[j].push(pr[j]);
                }
            }
            Some(Cartesian { p_ref, p })
        } else {
            None
        };
        let limits = torque_limits(exp);
        let mut acc = MetricsAccumulator::new(n, exp.file.steady_state_window, robot);
        for k in 0..t.len() {
            let mut ek = [0.0; 3];
            let mut uk = [0.0; 3];
            let mut sat = [false; 3];
            for i in 0..n {
                ek[i] = e[i][k];
                uk[i] = tau_m[i][k];
                sat[i] = uk[i].abs() >= limits[i] * (1.0 - 1e-9);
            }
            let cart2 = cartesian.as_ref().map_or(0.0, |c| {
                (0..3).map(|j| (c.p[j][k] - c.p_ref[j][k]).powi(2)).sum()
            });
            acc.add(t[k], &ek, cart2, &uk, &sat);
        }
        let failure = first_divergence(exp, &t, &e);
        let metrics = acc.finish(controller, exp.error_units(), failure);
        Ok(RunData {
            probe: None,
            experiment: exp.file.name.clone(),
            controller: controller.to_string(),
            source,
            t,
            q_ref,
            q,
            e,
            s,
            tau_m,
            cartesian,
            metrics,
            recordings: Vec::new(),
            wall_s,
        })
    }

    /// Largest |q_self − q_other| over the samples both runs share (same t_k to 1e-9 s), per
    /// joint, and the number of shared samples.
    pub fn max_deviation(&self, other: &RunData) -> (Vec<f64>, usize) {
        let n = self.n_joints().min(other.n_joints());
        let mut dev = vec![0.0f64; n];
        let mut shared = 0;
        let (mut a, mut b) = (0, 0);
        while a < self.t.len() && b < other.t.len() {
            let (ta, tb) = (self.t[a], other.t[b]);
            if (ta - tb).abs() <= 1e-9 {
                for (i, d) in dev.iter_mut().enumerate() {
                    let x = (self.q[i][a] - other.q[i][b]).abs();
                    *d = if x.is_nan() { f64::NAN } else { d.max(x) };
                }
                shared += 1;
                a += 1;
                b += 1;
            } else if ta < tb {
                a += 1;
            } else {
                b += 1;
            }
        }
        (dev, shared)
    }
}

/// Motor torque limit per joint of the experiment's real plant.
/// The co-simulated runs in report order: single joint TSM, PD-paper, TSM-optimised,
/// PD-cascade, then the circle likewise (the optional ones where the experiment has them). The
/// one place that order is spelled out, for report.md and summary.json alike.
pub fn runs_in_order<'a>(
    single: (&'a RunData, &'a RunData),
    circle: (&'a RunData, &'a RunData),
    optimised: (Option<&'a RunData>, Option<&'a RunData>),
    cascade: (Option<&'a RunData>, Option<&'a RunData>),
) -> Vec<&'a RunData> {
    [
        Some(single.0),
        Some(single.1),
        optimised.0,
        cascade.0,
        Some(circle.0),
        Some(circle.1),
        optimised.1,
        cascade.1,
    ]
    .into_iter()
    .flatten()
    .collect()
}

pub fn torque_limits(exp: &Experiment) -> [f64; 3] {
    match &exp.actual {
        nsa_plant::PlantParams::SingleJoint(s) => {
            [s.joint.motor.torque_limit, f64::INFINITY, f64::INFINITY]
        }
        nsa_plant::PlantParams::Robot3dof(r) => [
            r.joint1.motor.torque_limit,
            r.joint2.motor.torque_limit,
            r.joint3.motor.torque_limit,
        ],
    }
}

/// The first sample where |e| exceeds the experiment's abort threshold (or is NaN), as the
/// monolithic runner reports it.
fn first_divergence(exp: &Experiment, t: &[f64], e: &[Vec<f64>]) -> Option<String> {
    let big = exp.file.abort_error;
    for k in 0..t.len() {
        for (i, ei) in e.iter().enumerate() {
            if ei[k].is_nan() || ei[k].abs() > big {
                return Some(format!(
                    "diverged: |e[{i}]| = {:.3e} exceeds abort_error = {big} at t = {}",
                    ei[k].abs(),
                    t[k]
                ));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn experiment(name: &str) -> Experiment {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join("models")
            .join(format!("{name}.toml"));
        Experiment::load(&p).expect("experiment file")
    }

    /// The monolithic traces laid out as the master records them.
    fn as_master_traces(
        exp: &Experiment,
        tr: &nsa_experiment::Traces,
    ) -> nsa_master::record::Traces {
        let n = exp.n_joints();
        let mut names = Vec::new();
        for v in ["q_exp", "s", "tau_m"] {
            for i in 1..=n {
                names.push(format!("controller.{v}[{i}]"));
            }
        }
        for i in 1..=n {
            names.push(format!("plant.q_l[{i}]"));
        }
        let robot = !tr.p.is_empty();
        if robot {
            for j in 1..=3 {
                names.push(format!("plant.p_ee[{j}]"));
            }
        }
        let mut values = Vec::new();
        for k in 0..tr.t.len() {
            values.extend_from_slice(&tr.q_ref[k][..n]);
            values.extend_from_slice(&tr.s[k][..n]);
            values.extend_from_slice(&tr.tau_m[k][..n]);
            values.extend_from_slice(&tr.q[k][..n]);
            if robot {
                values.extend_from_slice(&tr.p[k]);
            }
        }
        nsa_master::record::Traces {
            names,
            time: tr.t.clone(),
            values,
        }
    }

    /// Metrics computed from recorded columns equal the monolithic runner's own metrics when
    /// the samples are the same: the co-simulation and the monolithic numbers of the report are
    /// comparable number for number.
    #[test]
    fn metrics_from_recorded_columns_equal_the_runners() {
        for (name, label) in [
            ("single-joint-sine", "pd-cascade"),
            ("robot-circle", "pd-paper"),
            ("robot-circle", "tsm"),
        ] {
            let exp = experiment(name);
            let law = exp.law(label).expect("law");
            let r = exp.run(label, law, true).expect("run");
            let tr = r.traces.as_ref().expect("traces");
            let mt = as_master_traces(&exp, tr);
            let run =
                RunData::from_cosim(&exp, label, &mt, "test".into(), 0.0).expect("from_cosim");
            let (a, b) = (&run.metrics, &r.metrics);
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1e-300);
            for i in 0..exp.n_joints() {
                assert!(
                    close(a.max_abs_error[i], b.max_abs_error[i]),
                    "{name} max e[{i}]"
                );
                assert!(close(a.rms_error[i], b.rms_error[i]), "{name} rms e[{i}]");
                assert!(close(a.max_abs_actuation[i], b.max_abs_actuation[i]));
            }
            assert_eq!(a.window_samples, b.window_samples);
            match (a.cartesian_rmse_mm, b.cartesian_rmse_mm) {
                (Some(x), Some(y)) => assert!(close(x, y), "{name}: {x} vs {y}"),
                (None, None) => {}
                other => panic!("{name}: Cartesian RMSE {other:?}"),
            }
            assert!(a.failure.is_none());
            // The same samples deviate by nothing.
            let mono = RunData::from_monolithic(&exp, r.metrics.clone(), tr, 0.0);
            let (dev, shared) = run.max_deviation(&mono);
            assert_eq!(shared, tr.t.len());
            assert!(dev.iter().all(|d| *d == 0.0), "{dev:?}");
        }
    }

    #[test]
    fn a_missing_column_is_named() {
        let exp = experiment("single-joint-sine");
        let tr = nsa_master::record::Traces {
            names: vec!["controller.q_exp[1]".into()],
            time: vec![0.0],
            values: vec![0.0],
        };
        let e = RunData::from_cosim(&exp, "tsm", &tr, String::new(), 0.0).expect_err("accepted");
        assert!(e.to_string().contains("q_l[1]"), "{e}");
        let empty = nsa_master::record::Traces::default();
        let e = RunData::from_cosim(&exp, "tsm", &empty, String::new(), 0.0).expect_err("accepted");
        assert!(e.to_string().contains("empty"), "{e}");
    }

    #[test]
    fn divergence_is_reported_as_a_failure() {
        let exp = experiment("single-joint-sine");
        let n = 3;
        let big = 2.0 * exp.file.abort_error;
        let tr = nsa_master::record::Traces {
            names: vec![
                "c.q_exp[1]".into(),
                "c.s[1]".into(),
                "c.tau_m[1]".into(),
                "p.q_l[1]".into(),
            ],
            time: (0..n).map(|k| k as f64 * 1e-3).collect(),
            values: vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, big],
        };
        let run = RunData::from_cosim(&exp, "tsm", &tr, String::new(), 0.0).expect("from_cosim");
        let f = run.metrics.failure.expect("divergence not reported");
        assert!(f.contains("diverged"), "{f}");
    }
}
