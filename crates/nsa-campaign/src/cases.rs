//! Cases: the factor values of each run, drawn from the spec, and the experiment they make.
//!
//! **Sampling.** Case `i` draws its values from its own SplitMix64 stream seeded by
//! (`seed`, `i`), one draw per factor in [`FACTORS`] order whether the factor varies or not, so
//! a case's values depend on the seed and its index only: not on the number of threads, not on
//! which other cases run. With `corners = true` the first 2^d cases are the corners of the box
//! of the d range factors (corner c takes the maximum of range factor j when bit j of c is
//! set); their other factors are drawn like any case's. Then follow the `cases` sampled cases.
//!
//! **What a case changes.** The multipliers scale the real plant on top of the experiment's
//! own `[mismatch]` (real = nominal × experiment factor × case factor; `spring_stiffness` is
//! the mismatch's `stiffness`); the controller keeps its nominal model. `disturbance_amplitude`
//! and `disturbance_frequency_hz` replace the experiment's sine amplitude and frequency on
//! every joint (N·m on the revolute joints, N on the robot's prismatic joint 3; the bias is the
//! experiment's); an amplitude of 0 leaves the experiment's disturbance as it is.
//! `initial_offset` starts the revolute joints at rest at q_exp(t0) + offset (the prismatic
//! joint 3 of the robot at q_exp(t0)); `first_sample_fault` makes the controller's first
//! encoder sample read 0 ([`nsa_experiment::Experiment::first_sample_fault`]).

use nsa_experiment::{Disturbance, Experiment, ExperimentError};
use nsa_plant::encoder::SplitMix64;
use nsa_plant::PlantParams;
use serde::Serialize;

use crate::spec::{CampaignSpec, Factor, FactorKind, FACTORS};

/// One case: its index, whether it is a corner, and every factor's value in [`FACTORS`] order
/// (flags as 0/1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case {
    /// Index in the campaign (corners first).
    pub index: usize,
    /// A corner of the ranges' box.
    pub corner: bool,
    /// Values in [`FACTORS`] order.
    pub values: [f64; FACTORS.len()],
}

impl Case {
    /// The value of factor `name` (panics only for a name not in [`FACTORS`], a programming
    /// error: callers iterate over [`FACTORS`]).
    pub fn get(&self, name: &str) -> f64 {
        let i = crate::spec::factor_index(name).expect("a factor of FACTORS");
        self.values[i]
    }

    /// The factors as a JSON object (flags as booleans).
    pub fn factors_json(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        for (f, v) in FACTORS.iter().zip(self.values) {
            let j = match f.kind {
                FactorKind::Flag => serde_json::Value::Bool(v != 0.0),
                _ => serde_json::json!(v),
            };
            m.insert(f.name.to_string(), j);
        }
        serde_json::Value::Object(m)
    }
}

/// Every case of the spec: corners (if asked) then `spec.cases` sampled ones.
pub fn generate(spec: &CampaignSpec) -> Vec<Case> {
    let ranges = spec.range_factors();
    let n_corners = if spec.corners {
        1usize << ranges.len()
    } else {
        0
    };
    (0..n_corners + spec.cases)
        .map(|index| {
            // SplitMix64 (Steele, Lea, Flood 2014): a small, fully specified generator, so the
            // cases of a seed are the same on every platform and in every version of the
            // dependencies.
            let mut rng =
                SplitMix64(spec.seed ^ (index as u64).wrapping_mul(0xD1B5_4A32_D192_ED03));
            let mut values = [0.0; FACTORS.len()];
            for (k, f) in FACTORS.iter().enumerate() {
                let u = rng.unit();
                values[k] = match spec.factors.get(f.name) {
                    None => f.default,
                    Some(Factor::Fixed(x)) => *x,
                    Some(Factor::Values(v)) => v[((u * v.len() as f64) as usize).min(v.len() - 1)],
                    Some(Factor::Range([lo, hi])) => {
                        if index < n_corners {
                            let bit = ranges.iter().position(|r| *r == f.name).unwrap_or(0);
                            if index >> bit & 1 == 1 {
                                *hi
                            } else {
                                *lo
                            }
                        } else {
                            lo + (hi - lo) * u
                        }
                    }
                };
            }
            Case {
                index,
                corner: index < n_corners,
                values,
            }
        })
        .collect()
}

/// The experiment of one case (see the module doc), validated like an experiment file.
pub fn apply(base: &Experiment, case: &Case) -> Result<Experiment, ExperimentError> {
    let mut file = base.file.clone();
    let m = &mut file.mismatch;
    // x * 1.0 is exactly x: a factor at 1 leaves the experiment's plant bitwise as it is.
    m.link_inertia *= case.get("link_inertia");
    m.link_damping *= case.get("link_damping");
    m.stiffness *= case.get("spring_stiffness");
    m.motor_inertia *= case.get("motor_inertia");
    m.payload *= case.get("payload");
    m.friction *= case.get("friction");
    m.hysteresis *= case.get("hysteresis");
    m.encoder_noise *= case.get("encoder_noise");
    let n = base.n_joints();
    let amp = case.get("disturbance_amplitude");
    if amp != 0.0 {
        let bias = file
            .disturbance
            .as_ref()
            .map(|d| d.bias.clone())
            .unwrap_or_default();
        file.disturbance = Some(Disturbance {
            bias,
            amplitude: vec![amp; n],
            frequency_hz: vec![case.get("disturbance_frequency_hz"); n],
        });
    }
    let mut exp = Experiment::from_parts(file, base.path.clone(), base.nominal)?;
    let off = case.get("initial_offset");
    let robot = matches!(base.nominal, PlantParams::Robot3dof(_));
    for i in 0..n {
        let revolute = !(robot && i == 2);
        if revolute {
            exp.initial_offset[i] = off;
        }
    }
    exp.first_sample_fault = case.get("first_sample_fault") != 0.0;
    Ok(exp)
}
