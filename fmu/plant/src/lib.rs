//! `NsaRobot`: the plant of nsa-plant as an FMI 2.0 Co-Simulation FMU.
//!
//! One FMU for both experiments: the Integer parameter `configuration` selects the 3-DOF robot
//! (1, `models/robot-3dof.toml`, the default) or the single-joint rig of the paper's first
//! experiment (0, `models/nsa-joint.toml`). Both files are compiled into the binary, so the
//! FMU needs no resources; their values are the defaults. FMU parameters, whose XML start
//! values are read from those files: the drive, spring, link-damping, mass, geometry and cable parameters
//! of [`plant_params`] (the same names as in the controller FMU), the initial configuration,
//! the RK4 substep and the mismatch factors (`mismatch_*`: the four of the experiments and
//! the plant-only friction, hysteresis, encoder-noise and payload factors of the robustness
//! campaigns). Friction, hysteresis and encoder parameters are otherwise the file's values.
//!
//! Per-joint variables are arrays `name[j]`, j = 1..3. In the single-joint configuration only
//! j = 1 is meaningful (the rest read 0). Joint 3 of the robot is prismatic: its link
//! coordinate is in m, its spring "torque" is the cable force in N.
//!
//! Semantics: inputs (motor torques, disturbances) are held constant over [t, t+h]
//! (zero-order hold) and the plant integrates that interval with its own integrator
//! (`Plant::advance`), for any h > 0. No output depends directly on an input.

use nsa_fmi2::description::DefaultExperiment;
use nsa_fmi2::export::{
    CoSimModel, Exported, ModelError, ModelInfo, SetResult, StateError, StateReader, StateWriter,
    TableBuilder,
};
pub mod plant_params;

use nsa_plant::integrate::Integrator;
use nsa_plant::mismatch::{apply_mismatch, Mismatch};
use nsa_plant::{Plant, PlantInputs, PlantOutputs, PlantParams, RobotParams, SingleJointParams};

/// `models/nsa-joint.toml`, compiled in.
pub const SINGLE_JOINT_TOML: &str = include_str!("../../../models/nsa-joint.toml");
/// The smallest `max_substep` the FMU accepts (declared as its `min`).
pub const MIN_SUBSTEP: f64 = 1e-6;

/// The most RK4 substeps one `fmi2DoStep` integrates; a step that needs more
/// (h / max_substep > this) is refused with `fmi2Error` (FMI 2.0 §4.2.2), so every call does
/// bounded work.
pub const MAX_SUBSTEPS_PER_STEP: u64 = 1_000_000;

/// `models/robot-3dof.toml`, compiled in.
pub const ROBOT_TOML: &str = include_str!("../../../models/robot-3dof.toml");

/// `configuration` value of the single-joint rig.
pub const CONFIG_SINGLE_JOINT: i32 = 0;
/// `configuration` value of the 3-DOF robot.
pub const CONFIG_ROBOT: i32 = 1;

/// The default parameter sets (the compiled-in model files).
pub fn default_params() -> (SingleJointParams, RobotParams) {
    let rig = match PlantParams::from_toml_str(SINGLE_JOINT_TOML, "models/nsa-joint.toml") {
        Ok(PlantParams::SingleJoint(p)) => p,
        // A build-time constant: the unit test `compiled_in_model_files_parse` guards it.
        other => panic!("models/nsa-joint.toml is not a single-joint file: {other:?}"),
    };
    let robot = match PlantParams::from_toml_str(ROBOT_TOML, "models/robot-3dof.toml") {
        Ok(PlantParams::Robot3dof(p)) => p,
        other => panic!("models/robot-3dof.toml is not a robot file: {other:?}"),
    };
    (rig, robot)
}

/// The FMU model: parameters, inputs held over the step, the plant and its cached outputs.
#[derive(Debug, Clone)]
pub struct RobotFmu {
    configuration: i32,
    rig: SingleJointParams,
    robot: RobotParams,
    q0: [f64; 3],
    max_substep: f64,
    mismatch: Mismatch,
    t0: f64,
    inputs: PlantInputs,
    plant: Option<Plant>,
    out: PlantOutputs,
    energy: f64,
    /// `out` and `energy` are not those of the current plant state. No output depends on an
    /// input, so only a step, a rebuild or a state restore makes them stale (not a set of
    /// the inputs, after which the export layer asks for a recomputation too).
    out_stale: bool,
}

impl Default for RobotFmu {
    fn default() -> Self {
        let (rig, robot) = default_params();
        let max_substep = match robot.integrator {
            Integrator::Rk4 { max_substep } => max_substep,
            Integrator::Dopri5 { max_step, .. } => max_step,
        };
        RobotFmu {
            configuration: CONFIG_ROBOT,
            rig,
            robot,
            q0: [0.0, 0.0, 0.1],
            max_substep,
            mismatch: Mismatch::default(),
            t0: 0.0,
            inputs: PlantInputs::default(),
            plant: None,
            out: PlantOutputs::default(),
            energy: 0.0,
            out_stale: true,
        }
    }
}

impl RobotFmu {
    /// The plant parameters of the selected configuration, with the FMU parameters applied
    /// and then the mismatch factors ([`nsa_plant::mismatch::apply_mismatch`], the same
    /// function the monolithic experiment builds its "real" plant with).
    pub fn plant_params(&self) -> PlantParams {
        apply_mismatch(&self.nominal_params(), &self.mismatch)
    }

    /// The plant parameters before the mismatch factors.
    pub fn nominal_params(&self) -> PlantParams {
        let integrator = Integrator::Rk4 {
            max_substep: self.max_substep,
        };
        if self.configuration == CONFIG_SINGLE_JOINT {
            PlantParams::SingleJoint(SingleJointParams {
                integrator,
                ..self.rig
            })
        } else {
            PlantParams::Robot3dof(RobotParams {
                integrator,
                ..self.robot
            })
        }
    }

    fn n_joints(&self) -> usize {
        if self.configuration == CONFIG_SINGLE_JOINT {
            1
        } else {
            3
        }
    }

    /// (Re)builds the plant at rest at `q0` (springs in equilibrium with gravity) at `t0`.
    fn build(&mut self) -> Result<(), ModelError> {
        // The nominal parameters first, so that an error names the value as set, then the
        // factors, then the real plant they make.
        Plant::new(&self.nominal_params())
            .map_err(|e| ModelError::Error(format!("plant parameters: {e}")))?;
        self.mismatch
            .validate()
            .map_err(|e| ModelError::Error(format!("{e}")))?;
        if self.configuration == CONFIG_SINGLE_JOINT && self.mismatch.payload != 1.0 {
            return Err(ModelError::Error(format!(
                "mismatch_payload = {} applies to the robot's tool; the single-joint rig (configuration 0) has none and needs 1",
                self.mismatch.payload
            )));
        }
        let params = self.plant_params();
        let mut plant =
            Plant::new(&params).map_err(|e| ModelError::Error(format!("plant parameters: {e}")))?;
        let n = self.n_joints();
        plant
            .set_rest_configuration(self.t0, &self.q0[..n])
            .map_err(|e| ModelError::Error(format!("initial configuration q0: {e}")))?;
        self.plant = Some(plant);
        self.out_stale = true;
        Ok(())
    }

    /// Parameters changed: the plant is rebuilt at the next read or at initialization end.
    fn touch(&mut self) -> SetResult {
        self.plant = None;
        Ok(())
    }
}

impl plant_params::HasPlantParams for RobotFmu {
    fn configuration(&self) -> i32 {
        self.configuration
    }
    fn rig(&self) -> &SingleJointParams {
        &self.rig
    }
    fn rig_mut(&mut self) -> &mut SingleJointParams {
        &mut self.rig
    }
    fn robot(&self) -> &RobotParams {
        &self.robot
    }
    fn robot_mut(&mut self) -> &mut RobotParams {
        &mut self.robot
    }
    fn touch(&mut self) -> SetResult {
        RobotFmu::touch(self)
    }
}

fn finite_positive(name: &str, v: f64) -> SetResult {
    if v > 0.0 {
        Ok(())
    } else {
        Err(format!("{name} = {v} must be > 0"))
    }
}

// ---- per-joint accessors (const generic joint index, so each is a plain fn pointer) ----

fn tau_m<const J: usize>(m: &RobotFmu) -> f64 {
    m.inputs.motor_torque[J]
}
fn set_tau_m<const J: usize>(m: &mut RobotFmu, v: f64) -> SetResult {
    m.inputs.motor_torque[J] = v;
    Ok(())
}
fn tau_ext<const J: usize>(m: &RobotFmu) -> f64 {
    m.inputs.external[J]
}
fn set_tau_ext<const J: usize>(m: &mut RobotFmu, v: f64) -> SetResult {
    m.inputs.external[J] = v;
    Ok(())
}
fn q0<const J: usize>(m: &RobotFmu) -> f64 {
    m.q0[J]
}
fn set_q0<const J: usize>(m: &mut RobotFmu, v: f64) -> SetResult {
    m.q0[J] = v;
    m.touch()
}
macro_rules! joint_output {
    ($fn:ident, $field:ident) => {
        fn $fn<const J: usize>(m: &RobotFmu) -> f64 {
            m.out.joints[J].$field
        }
    };
}
joint_output!(q_l, link_position);
joint_output!(qd_l, link_velocity);
joint_output!(q_m, motor_position);
joint_output!(qd_m, motor_velocity);
joint_output!(phi, deflection);
joint_output!(tau_k, spring_torque);
joint_output!(enc_l, link_encoder);
joint_output!(enc_m, motor_encoder);
fn p_ee<const J: usize>(m: &RobotFmu) -> f64 {
    m.out.end_effector[J]
}

type Get = fn(&RobotFmu) -> f64;
type Set = fn(&mut RobotFmu, f64) -> SetResult;

/// Link-side unit of joint j (joint 3 is prismatic).
fn link_unit(j: usize, revolute: &'static str, prismatic: &'static str) -> &'static str {
    if j == 2 {
        prismatic
    } else {
        revolute
    }
}

impl CoSimModel for RobotFmu {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "NsaRobot".into(),
            model_identifier: "NsaRobot".into(),
            description: "Compliant 3-DOF robot with nonlinear stiffness actuators (and the single-joint rig), Micromachines 2022, 13, 409".into(),
            author: "nsa-cosim".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            license: "MIT OR Apache-2.0".into(),
            default_experiment: DefaultExperiment {
                start_time: Some(0.0),
                stop_time: Some(2.0),
                tolerance: None,
                step_size: Some(1e-3),
            },
            variable_step: true,
        }
    }

    fn variables(t: &mut TableBuilder<Self>) {
        t.documentation(include_str!("../documentation.html"));
        t.integer(
            "configuration",
            "0 = single-joint rig (models/nsa-joint.toml), 1 = 3-DOF robot (models/robot-3dof.toml)",
        )
        .parameter()
        .min(0)
        .max(1)
        .access(
            |m| m.configuration,
            |m, v| {
                m.configuration = v;
                m.touch()
            },
        );
        let q0s: [(Get, Set); 3] = [
            (q0::<0>, set_q0::<0>),
            (q0::<1>, set_q0::<1>),
            (q0::<2>, set_q0::<2>),
        ];
        for (j, (g, s)) in q0s.into_iter().enumerate() {
            t.real(
                &format!("q0[{}]", j + 1),
                "Initial link position (at rest, springs in equilibrium with gravity)",
            )
            .parameter()
            .unit(link_unit(j, "rad", "m"))
            .access(g, s);
        }
        t.real("max_substep", "Largest RK4 substep of the plant integrator")
            .parameter()
            .unit("s")
            .min(MIN_SUBSTEP)
            .access(
                |m| m.max_substep,
                |m, v| {
                    finite_positive("max_substep", v)?;
                    if v < MIN_SUBSTEP {
                        return Err(format!("max_substep = {v} must be >= {MIN_SUBSTEP} s"));
                    }
                    m.max_substep = v;
                    m.touch()
                },
            );
        plant_params::declare(t);
        type Factor = (&'static str, &'static str, Get, Set);
        let factors: [Factor; 4] = [
            (
                "mismatch_link_inertia",
                "Real/nominal factor on the link inertia (robot: all link masses and inertias)",
                |m| m.mismatch.link_inertia,
                |m, v| {
                    finite_positive("mismatch_link_inertia", v)?;
                    m.mismatch.link_inertia = v;
                    m.touch()
                },
            ),
            (
                "mismatch_link_damping",
                "Real/nominal factor on the link viscous damping",
                |m| m.mismatch.link_damping,
                |m, v| {
                    finite_positive("mismatch_link_damping", v)?;
                    m.mismatch.link_damping = v;
                    m.touch()
                },
            ),
            (
                "mismatch_stiffness",
                "Real/nominal factor on the spring curves (k1, k3) and the cable stiffness",
                |m| m.mismatch.stiffness,
                |m, v| {
                    finite_positive("mismatch_stiffness", v)?;
                    m.mismatch.stiffness = v;
                    m.touch()
                },
            ),
            (
                "mismatch_motor_inertia",
                "Real/nominal factor on the motor-side inertias of Eq. (6)",
                |m| m.mismatch.motor_inertia,
                |m, v| {
                    finite_positive("mismatch_motor_inertia", v)?;
                    m.mismatch.motor_inertia = v;
                    m.touch()
                },
            ),
        ];
        for (name, desc, g, s) in factors {
            t.real(name, desc).parameter().min(1e-9).access(g, s);
        }
        // Plant-only factors of the robustness campaigns (`nsa-campaign`): no counterpart in
        // the controller's model at all, so they are not plant_params.
        let plant_only: [Factor; 4] = [
            (
                "mismatch_friction",
                "Real/nominal factor on every friction level (motor drives and link bearings)",
                |m| m.mismatch.friction,
                |m, v| {
                    finite_positive("mismatch_friction", v)?;
                    m.mismatch.friction = v;
                    m.touch()
                },
            ),
            (
                "mismatch_hysteresis",
                "Real/nominal factor on the Bouc-Wen hysteresis stiffness k_h of the NSA springs",
                |m| m.mismatch.hysteresis,
                |m, v| {
                    finite_positive("mismatch_hysteresis", v)?;
                    m.mismatch.hysteresis = v;
                    m.touch()
                },
            ),
            (
                "mismatch_encoder_noise",
                "Real/nominal factor on the encoder reading jitter (noise_counts)",
                |m| m.mismatch.encoder_noise,
                |m, v| {
                    finite_positive("mismatch_encoder_noise", v)?;
                    m.mismatch.encoder_noise = v;
                    m.touch()
                },
            ),
            (
                "mismatch_payload",
                "Robot: real/nominal factor on the slider (tool) mass and inertias; must be 1 on the single-joint rig",
                |m| m.mismatch.payload,
                |m, v| {
                    finite_positive("mismatch_payload", v)?;
                    m.mismatch.payload = v;
                    m.touch()
                },
            ),
        ];
        for (name, desc, g, s) in plant_only {
            t.real(name, desc).parameter().min(1e-9).access(g, s);
        }
        let taus: [(Get, Set); 3] = [
            (tau_m::<0>, set_tau_m::<0>),
            (tau_m::<1>, set_tau_m::<1>),
            (tau_m::<2>, set_tau_m::<2>),
        ];
        for (j, (g, s)) in taus.into_iter().enumerate() {
            t.real(
                &format!("tau_m[{}]", j + 1),
                "Motor torque command (rotor side, held over the step, saturated at torque_limit)",
            )
            .input()
            .unit("N.m")
            .access(g, s);
        }
        let exts: [(Get, Set); 3] = [
            (tau_ext::<0>, set_tau_ext::<0>),
            (tau_ext::<1>, set_tau_ext::<1>),
            (tau_ext::<2>, set_tau_ext::<2>),
        ];
        for (j, (g, s)) in exts.into_iter().enumerate() {
            t.real(
                &format!("tau_ext[{}]", j + 1),
                "External disturbance torque (force for joint 3) on the link, Eq. (8)",
            )
            .input()
            .unit(link_unit(j, "N.m", "N"))
            .access(g, s);
        }
        type Out = (
            &'static str,
            &'static str,
            &'static str,
            &'static str,
            [Get; 3],
        );
        let outs: [Out; 8] = [
            (
                "q_l",
                "Link position",
                "rad",
                "m",
                [q_l::<0>, q_l::<1>, q_l::<2>],
            ),
            (
                "qd_l",
                "Link velocity",
                "rad/s",
                "m/s",
                [qd_l::<0>, qd_l::<1>, qd_l::<2>],
            ),
            (
                "q_m",
                "Motor position (rotor side, before the gears)",
                "rad",
                "rad",
                [q_m::<0>, q_m::<1>, q_m::<2>],
            ),
            (
                "qd_m",
                "Motor velocity (rotor side)",
                "rad/s",
                "rad/s",
                [qd_m::<0>, qd_m::<1>, qd_m::<2>],
            ),
            (
                "enc_l",
                "Link encoder reading (quantised, with noise)",
                "rad",
                "m",
                [enc_l::<0>, enc_l::<1>, enc_l::<2>],
            ),
            (
                "enc_m",
                "Motor encoder reading (quantised, with noise)",
                "rad",
                "rad",
                [enc_m::<0>, enc_m::<1>, enc_m::<2>],
            ),
            (
                "phi",
                "Spring deflection (cable stretch for joint 3)",
                "rad",
                "m",
                [phi::<0>, phi::<1>, phi::<2>],
            ),
            (
                "tau_k",
                "Elastic torque of the joint (cable force for joint 3)",
                "N.m",
                "N",
                [tau_k::<0>, tau_k::<1>, tau_k::<2>],
            ),
        ];
        for (name, desc, ru, pu, gets) in outs {
            for (j, g) in gets.into_iter().enumerate() {
                t.real(&format!("{name}[{}]", j + 1), desc)
                    .output()
                    .unit(link_unit(j, ru, pu))
                    .get(g);
            }
        }
        let pee: [Get; 3] = [p_ee::<0>, p_ee::<1>, p_ee::<2>];
        for (j, g) in pee.into_iter().enumerate() {
            t.real(
                &format!("p_ee[{}]", j + 1),
                "End-effector position by forward kinematics (x, y, z; 0 for the rig)",
            )
            .output()
            .unit("m")
            .get(g);
        }
        t.real("energy", "Mechanical energy (kinetic + elastic + gravity)")
            .output()
            .unit("J")
            .get(|m| m.energy);
    }

    fn enter_initialization(&mut self, start_time: f64) -> Result<(), ModelError> {
        self.t0 = start_time;
        self.plant = None;
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        if self.plant.is_none() {
            self.build()?;
        }
        Ok(())
    }

    fn calculate_values(&mut self) -> Result<(), ModelError> {
        if self.plant.is_none() {
            self.build()?;
        }
        if let (true, Some(p)) = (self.out_stale, &self.plant) {
            self.out = p.outputs();
            self.energy = p.energy();
            self.out_stale = false;
        }
        Ok(())
    }

    fn check_step(&self, _t: f64, h: f64) -> Result<(), String> {
        // The substeps Plant::advance takes: ⌈snap(h) / max_substep⌉ (rk4_substeps).
        let n = (nsa_plant::integrate::snap_time(h) / self.max_substep).ceil();
        if n.is_nan() || n > MAX_SUBSTEPS_PER_STEP as f64 {
            return Err(format!(
                "communicationStepSize {h:e} s needs {n:e} RK4 substeps of max_substep = {} s, more than the limit of {MAX_SUBSTEPS_PER_STEP} per fmi2DoStep: use communicationStepSize <= {:e} s or a larger max_substep",
                self.max_substep,
                MAX_SUBSTEPS_PER_STEP as f64 * self.max_substep
            ));
        }
        Ok(())
    }

    fn do_step(&mut self, _t: f64, h: f64) -> Result<(), ModelError> {
        if self.plant.is_none() {
            self.build()?;
        }
        let inputs = self.inputs;
        let plant = self
            .plant
            .as_mut()
            .ok_or_else(|| ModelError::Error("no plant".into()))?;
        self.out_stale = true;
        plant
            .advance(h, &inputs)
            .map_err(|e| ModelError::Error(format!("plant: {e}")))
    }

    fn write_state(&self, w: &mut StateWriter) {
        // Every parameter and input, through the same table that drives fmi2Get/Set.
        if let Ok(table) = <Self as Exported>::table() {
            table.write_settable(self, w);
        }
        w.f64(self.t0);
        match &self.plant {
            None => w.u32(0),
            Some(p) => {
                w.u32(p.state().len() as u32);
                w.f64s(p.state());
            }
        }
    }

    fn read_state(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError> {
        let table = <Self as Exported>::table().map_err(|e| StateError::Invalid {
            offset: 0,
            what: e.to_string(),
        })?;
        table.read_settable(self, r)?;
        self.t0 = r.f64()?;
        let at = r.position();
        let n = r.u32()? as usize;
        self.plant = None;
        if n > 0 {
            if n > 1 + nsa_plant::STATE_PER_JOINT * nsa_plant::MAX_JOINTS {
                return Err(StateError::Invalid {
                    offset: at,
                    what: format!("plant state length {n}"),
                });
            }
            let mut s = Vec::with_capacity(n);
            for _ in 0..n {
                s.push(r.f64()?);
            }
            let invalid = |what: String| StateError::Invalid { offset: at, what };
            self.build().map_err(|e| invalid(e.to_string()))?;
            if let Some(p) = self.plant.as_mut() {
                p.set_state(&s).map_err(|e| invalid(e.to_string()))?;
            }
        }
        self.out_stale = true;
        Ok(())
    }
}

nsa_fmi2::export_fmu!(RobotFmu);

#[cfg(test)]
mod tests {
    use super::*;
    use nsa_fmi2::export::build_table;

    #[test]
    fn compiled_in_model_files_parse() {
        let (rig, robot) = default_params();
        assert!(rig.link_inertia > 0.0);
        assert!(robot.masses.gravity > 0.0);
    }

    #[test]
    fn table_builds_and_outputs_do_not_depend_on_inputs() {
        let t = build_table::<RobotFmu>().expect("valid table");
        let md = t.model_description();
        assert!(md.model_structure.outputs.len() >= 28);
        for o in &md.model_structure.outputs {
            assert_eq!(o.dependencies, Some(vec![]));
        }
        assert_eq!(
            md.co_simulation
                .as_ref()
                .map(|c| c.model_identifier.as_str()),
            Some("NsaRobot")
        );
    }
}
