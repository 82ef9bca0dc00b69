//! `NsaRobot`: the plant of nsa-plant as an FMI 2.0 Co-Simulation FMU.
//!
//! One FMU for both experiments: the Integer parameter `configuration` selects the single-joint
//! rig of the paper's first experiment (0, `models/nsa-joint.toml`, the default) or the 3-DOF
//! robot (1, `models/robot-3dof.toml`). Both files are compiled in (nsa-vocab), so the FMU
//! needs no resources; their values are the defaults, and the mismatch factors default to
//! those of `models/single-joint-sine.toml`, so that with no start value set the FMU is the
//! real plant of that experiment. FMU parameters, whose XML start values are read
//! from those files: the drive, spring, link-damping, mass, geometry and cable parameters of
//! [`plant_params::declare`] (the same names as in the controller FMU), the plant-only
//! friction, hysteresis and encoder parameters of [`plant_params::declare_plant_only`], the
//! initial configuration, the integrator (`integrator`: 0 = RK4 with n = ⌈h / max_substep⌉
//! substeps, the default; 1 = the event-locating RK4 `Integrator::RK4_EVENTS`), the RK4
//! substep and the mismatch factors (`mismatch_*`: the four of
//! the experiments and the plant-only friction, hysteresis, encoder-noise and payload factors
//! of the robustness campaigns).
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
use nsa_vocab::names as n;
pub use nsa_vocab::plant_params;
pub use nsa_vocab::{
    default_params, Configuration, PlantIntegrator, ROBOT_TOML, SINGLE_JOINT_TOML,
};

use nsa_plant::integrate::Integrator;
use nsa_plant::mismatch::{apply_mismatch, Mismatch};
use nsa_plant::{
    EncoderReadings, Plant, PlantInputs, PlantOutputs, PlantParams, RobotParams, SingleJointParams,
};
use std::cell::OnceCell;

/// The smallest `max_substep` the FMU accepts (declared as its `min`).
pub const MIN_SUBSTEP: f64 = 1e-6;

/// The most RK4 substeps one `fmi2DoStep` integrates; a step that needs more
/// (h / max_substep > this) is refused with `fmi2Error` (FMI 2.0 §4.2.2), so every call does
/// bounded work.
pub const MAX_SUBSTEPS_PER_STEP: u64 = 1_000_000;

/// The segment length of `Integrator::RK4_EVENTS` (`integrator = 1`) \[s\].
const EVENTS_MAX_STEP: f64 = match Integrator::RK4_EVENTS {
    Integrator::Rk4Events { max_step, .. } => max_step,
    _ => 1e-3,
};

/// `configuration` value of the single-joint rig.
pub const CONFIG_SINGLE_JOINT: i32 = Configuration::SingleJoint.code();
/// `configuration` value of the 3-DOF robot.
pub const CONFIG_ROBOT: i32 = Configuration::Robot.code();

/// The FMU model: parameters, inputs held over the step, the plant and its cached outputs.
#[derive(Debug, Clone)]
pub struct RobotFmu {
    configuration: i32,
    rig: SingleJointParams,
    robot: RobotParams,
    q0: [f64; 3],
    /// The `integrator` code ([`PlantIntegrator`]).
    integrator: i32,
    max_substep: f64,
    mismatch: Mismatch,
    t0: f64,
    inputs: PlantInputs,
    plant: Option<Plant>,
    /// The outputs of the current plant state, each group computed when first read.
    out: OutputCache,
}

/// The outputs of the plant's current state, each group computed on its first read and kept
/// until the state changes: the encoder readings (what the controller reads every step),
/// the other outputs ([`Plant::outputs`], read when recorded) and the energy
/// ([`Plant::energy`]). The values are those of the same functions on the same state, so a
/// read gives the bits an eager computation gives. No output depends on an input: only a
/// step, a rebuild or a state restore makes them stale ([`OutputCache::clear`]).
#[derive(Debug, Clone, Default)]
struct OutputCache {
    encoders: OnceCell<EncoderReadings>,
    all: OnceCell<PlantOutputs>,
    energy: OnceCell<f64>,
}

impl OutputCache {
    fn clear(&mut self) {
        *self = Self::default();
    }
}

/// `f(plant)`, computed on the first call after a [`OutputCache::clear`] (zero values while
/// there is no plant; the layer builds it before every read, see
/// [`CoSimModel::calculate_values`], and the build clears the cache).
fn cached<'a, T: Default>(
    cell: &'a OnceCell<T>,
    plant: &Option<Plant>,
    f: fn(&Plant) -> T,
) -> &'a T {
    cell.get_or_init(|| plant.as_ref().map_or_else(T::default, f))
}

impl RobotFmu {
    /// Every output (the encoders' readings included, which [`Self::link_encoder`] and
    /// [`Self::motor_encoder`] read from here once it is computed).
    fn outputs(&self) -> &PlantOutputs {
        cached(&self.out.all, &self.plant, Plant::outputs)
    }
    /// The encoder readings alone ([`Plant::encoders`], the call [`Plant::outputs`] makes).
    fn encoders(&self) -> &EncoderReadings {
        cached(&self.out.encoders, &self.plant, Plant::encoders)
    }
    fn link_encoder(&self, j: usize) -> f64 {
        match self.out.all.get() {
            Some(o) => o.joints[j].link_encoder,
            None => self.encoders().link[j],
        }
    }
    fn motor_encoder(&self, j: usize) -> f64 {
        match self.out.all.get() {
            Some(o) => o.joints[j].motor_encoder,
            None => self.encoders().motor[j],
        }
    }
    fn energy(&self) -> f64 {
        *cached(&self.out.energy, &self.plant, Plant::energy)
    }
}

impl Default for RobotFmu {
    fn default() -> Self {
        let (rig, robot) = default_params();
        let max_substep = match rig.integrator {
            Integrator::Rk4 { max_substep } => max_substep,
            Integrator::Rk4Events { max_step, .. } | Integrator::Dopri5 { max_step, .. } => {
                max_step
            }
        };
        // RK4 unless the compiled-in file says otherwise (it says RK4).
        let integrator = PlantIntegrator::of(&rig.integrator)
            .unwrap_or(PlantIntegrator::Rk4)
            .code();
        // With no start values the FMU is the real plant of the paper's first experiment
        // (models/single-joint-sine.toml: the rig with that file's mismatch factors).
        let (experiment, _) = nsa_experiment::system_file::fmu_default_experiment();
        RobotFmu {
            configuration: CONFIG_SINGLE_JOINT,
            rig,
            robot,
            q0: [0.0, 0.0, 0.1],
            integrator,
            max_substep,
            mismatch: experiment.mismatch,
            t0: 0.0,
            inputs: PlantInputs::default(),
            plant: None,
            out: OutputCache::default(),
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
        // The setter admits only valid codes.
        let integrator = PlantIntegrator::try_from(self.integrator)
            .unwrap_or(PlantIntegrator::Rk4)
            .integrator(self.max_substep);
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
        self.out.clear();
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

/// The configuration, the initial link positions and the RK4 substep.
fn declare_setup(t: &mut TableBuilder<RobotFmu>) {
    t.integer(n::CONFIGURATION, Configuration::ALLOWED)
        .parameter()
        .min(Configuration::MIN)
        .max(Configuration::MAX)
        .access(
            |m| m.configuration,
            |m, v| {
                Configuration::try_from(v).map_err(|e| e.to_string())?;
                m.configuration = v;
                m.touch()
            },
        );
    t.real_array(
        n::Q0,
        3,
        "Initial link position (at rest, springs in equilibrium with gravity)",
    )
    .parameter()
    .units(&["rad", "rad", "m"])
    .display_units(&["deg", "deg", "mm"])
    .access(
        |m, j| m.q0[j],
        |m, j, v| {
            m.q0[j] = v;
            m.touch()
        },
    );
    t.real(
        n::MAX_SUBSTEP,
        "Largest RK4 substep of the plant integrator (integrator = 0, rk4)",
    )
    .parameter()
    .unit("s")
    .min(MIN_SUBSTEP)
    .access(
        |m| m.max_substep,
        |m, v| {
            finite_positive(n::MAX_SUBSTEP, v)?;
            if v < MIN_SUBSTEP {
                return Err(format!("max_substep = {v} must be >= {MIN_SUBSTEP} s"));
            }
            m.max_substep = v;
            m.touch()
        },
    );
}

/// The integrator ([`PlantIntegrator`]), declared last so that the value references of the
/// variables declared before it stay those of the FMUs without it.
fn declare_integrator(t: &mut TableBuilder<RobotFmu>) {
    t.integer(n::INTEGRATOR, PlantIntegrator::ALLOWED)
        .parameter()
        .min(PlantIntegrator::MIN)
        .max(PlantIntegrator::MAX)
        .access(
            |m| m.integrator,
            |m, v| {
                PlantIntegrator::try_from(v).map_err(|e| e.to_string())?;
                m.integrator = v;
                m.touch()
            },
        );
}

/// The real/nominal factors (`mismatch_*`) that make the real plant differ from the
/// nominal one.
fn declare_mismatch(t: &mut TableBuilder<RobotFmu>) {
    macro_rules! factor {
        ($name:expr, $desc:literal, $f:ident) => {
            t.real($name, $desc)
                .parameter()
                .unit("1")
                .min_excluded(0.0)
                .access(
                    |m| m.mismatch.$f,
                    |m, v| {
                        m.mismatch.$f = v;
                        m.touch()
                    },
                )
        };
    }
    factor!(
        n::MISMATCH_LINK_INERTIA,
        "Real/nominal factor on the link inertia (robot: all link masses and inertias)",
        link_inertia
    );
    factor!(
        n::MISMATCH_LINK_DAMPING,
        "Real/nominal factor on the link viscous damping",
        link_damping
    );
    factor!(
        n::MISMATCH_STIFFNESS,
        "Real/nominal factor on the spring curves (k1, k3) and the cable stiffness",
        stiffness
    );
    factor!(
        n::MISMATCH_MOTOR_INERTIA,
        "Real/nominal factor on the motor-side inertias of Eq. (6)",
        motor_inertia
    );
    // Plant-only factors of the robustness campaigns (`nsa-campaign`): no counterpart in
    // the controller's model at all, so they are not plant_params.
    factor!(
        n::MISMATCH_FRICTION,
        "Real/nominal factor on every friction level (motor drives and link bearings)",
        friction
    );
    factor!(
        n::MISMATCH_HYSTERESIS,
        "Real/nominal factor on the Bouc-Wen hysteresis stiffness k_h of the NSA springs",
        hysteresis
    );
    factor!(
        n::MISMATCH_ENCODER_NOISE,
        "Real/nominal factor on the encoder reading jitter (noise_counts)",
        encoder_noise
    );
    factor!(n::MISMATCH_PAYLOAD, "Robot: real/nominal factor on the slider (tool) mass and inertias; must be 1 on the single-joint rig", payload);
}

/// The inputs: motor torque commands and external disturbances, per joint.
fn declare_inputs(t: &mut TableBuilder<RobotFmu>) {
    t.real_array(
        n::TAU_M,
        3,
        "Motor torque command (rotor side, held over the step, saturated at torque_limit)",
    )
    .input()
    .unit("N.m")
    .access(
        |m, j| m.inputs.motor_torque[j],
        |m, j, v| {
            m.inputs.motor_torque[j] = v;
            Ok(())
        },
    );
    t.real_array(
        n::TAU_EXT,
        3,
        "External disturbance torque (force for joint 3) on the link, Eq. (8)",
    )
    .input()
    .units(&["N.m", "N.m", "N"])
    .access(
        |m, j| m.inputs.external[j],
        |m, j, v| {
            m.inputs.external[j] = v;
            Ok(())
        },
    );
}

/// The outputs: per-joint states and encoder readings, the end effector, the energy.
fn declare_outputs(t: &mut TableBuilder<RobotFmu>) {
    macro_rules! joint_output {
        ($name:expr, $desc:literal, [$($u:literal),+] $(=> [$($d:literal),+])?, $field:ident) => {
            t.real_array($name, 3, $desc)
                .output()
                .units(&[$($u),+])
                $(.display_units(&[$($d),+]))?
                .get(|m, j| m.outputs().joints[j].$field)
        };
    }
    // The encoder readings from their own cache: read every step, without the rest.
    macro_rules! encoder_output {
        ($name:expr, $desc:literal, [$($u:literal),+] => [$($d:literal),+], $get:ident) => {
            t.real_array($name, 3, $desc)
                .output()
                .units(&[$($u),+])
                .display_units(&[$($d),+])
                .get(|m, j| m.$get(j))
        };
    }
    joint_output!(
        n::Q_L,
        "Link position",
        ["rad", "rad", "m"] => ["deg", "deg", "mm"],
        link_position
    );
    joint_output!(
        n::QD_L,
        "Link velocity",
        ["rad/s", "rad/s", "m/s"] => ["deg/s", "deg/s", "mm/s"],
        link_velocity
    );
    joint_output!(
        n::Q_M,
        "Motor position (rotor side, before the gears)",
        ["rad", "rad", "rad"] => ["deg", "deg", "deg"],
        motor_position
    );
    joint_output!(
        n::QD_M,
        "Motor velocity (rotor side)",
        ["rad/s", "rad/s", "rad/s"] => ["deg/s", "deg/s", "deg/s"],
        motor_velocity
    );
    encoder_output!(
        n::ENC_L,
        "Link encoder reading (quantised, with noise)",
        ["rad", "rad", "m"] => ["deg", "deg", "mm"],
        link_encoder
    );
    encoder_output!(
        n::ENC_M,
        "Motor encoder reading (quantised, with noise)",
        ["rad", "rad", "rad"] => ["deg", "deg", "deg"],
        motor_encoder
    );
    joint_output!(
        n::PHI,
        "Spring deflection (cable stretch for joint 3)",
        ["rad", "rad", "m"] => ["deg", "deg", "mm"],
        deflection
    );
    joint_output!(
        n::TAU_K,
        "Elastic torque of the joint (cable force for joint 3)",
        ["N.m", "N.m", "N"],
        spring_torque
    );
    t.real_array(
        n::P_EE,
        3,
        "End-effector position by forward kinematics (x, y, z; 0 for the rig)",
    )
    .output()
    .unit("m")
    .display_unit("mm")
    .get(|m, j| m.outputs().end_effector[j]);
    t.real(n::ENERGY, "Mechanical energy (kinetic + elastic + gravity)")
        .output()
        .unit("J")
        .get(|m| m.energy());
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
                stop_time: Some(12.0),
                tolerance: None,
                step_size: Some(1e-3),
            },
            variable_step: true,
        }
    }

    fn variables(t: &mut TableBuilder<Self>) {
        t.documentation(include_str!("../documentation.html"));
        declare_setup(t);
        plant_params::declare(t);
        plant_params::declare_plant_only(t);
        declare_mismatch(t);
        declare_inputs(t);
        declare_outputs(t);
        declare_integrator(t);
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

    /// Builds the plant if needed; the outputs are computed when they are read.
    fn calculate_values(&mut self) -> Result<(), ModelError> {
        if self.plant.is_none() {
            self.build()?;
        }
        Ok(())
    }

    fn check_step(&self, _t: f64, h: f64) -> Result<(), String> {
        // The substeps (rk4) or segments (rk4-events, each of bounded work: at most
        // `max_events` restarts and a fallback of fixed substeps) Plant::advance takes:
        // ⌈snap(h) / max_substep⌉ or ⌈snap(h) / max_step⌉ (rk4_substeps).
        // (From the code, not `nominal_params`, which copies every parameter: this runs
        // every step.)
        let (step, what, remedy) = match PlantIntegrator::try_from(self.integrator) {
            Ok(PlantIntegrator::Rk4Events) => (
                EVENTS_MAX_STEP,
                "segments of the event-locating RK4 (integrator = 1), each at most",
                "",
            ),
            _ => (
                self.max_substep,
                "RK4 substeps of max_substep =",
                " or a larger max_substep",
            ),
        };
        let n = (nsa_plant::integrate::snap_time(h) / step).ceil();
        if n.is_nan() || n > MAX_SUBSTEPS_PER_STEP as f64 {
            return Err(format!(
                "communicationStepSize {h:e} s needs {n:e} {what} {step} s, more than the limit of {MAX_SUBSTEPS_PER_STEP} per fmi2DoStep: use communicationStepSize <= {:e} s{remedy}",
                MAX_SUBSTEPS_PER_STEP as f64 * step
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
        self.out.clear();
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
        self.out.clear();
        Ok(())
    }
}

nsa_fmi2::export_fmu!(RobotFmu);

#[cfg(test)]
mod tests {
    use super::*;
    use nsa_fmi2::export::build_table;
    use nsa_fmi2::export::table::Accessor;
    use nsa_fmi2::export::VariableTable;

    /// Every unit, min, max and description the table declares is in the XML (read back with
    /// the import side's parser), the non-idealities included.
    #[test]
    fn every_declared_unit_and_bound_reaches_the_xml() {
        let t = build_table::<RobotFmu>().expect("valid table");
        nsa_fmi2_testing::assert_declarations_reach_xml(&t);
        let unit = |name: &str| t.by_name(name).and_then(|v| v.unit.clone());
        assert_eq!(unit("link_friction_coulomb[3]").as_deref(), Some("N"));
        assert_eq!(unit("hysteresis_beta[2]").as_deref(), Some("1/rad"));
        assert_eq!(unit("R1[1]").as_deref(), Some("1"));
        assert!(t.by_name("encoder_seed[3]").is_some());
        assert!(
            t.by_name("hysteresis_k_h[3]").is_none(),
            "joint 3 has a cable, no NSA"
        );
    }

    /// The display units (FMI 2.0 §2.2.2, §2.2.7) the table declares reach the XML: each
    /// variable's `displayUnit`, read back by the import side's parser (which refuses a
    /// displayUnit its unit does not define), with the `<DisplayUnit>` factor under the unit;
    /// and the documentation page shows them. Values stay in the unit (display only).
    #[test]
    fn angles_are_shown_in_deg_and_lengths_in_mm() {
        let t = build_table::<RobotFmu>().expect("valid table");
        nsa_fmi2_testing::assert_deg_and_mm_display_units(
            &t,
            &[
                ("q_l[1]", "rad", Some("deg")),
                ("q_l[3]", "m", Some("mm")),
                ("qd_l[2]", "rad/s", Some("deg/s")),
                ("qd_l[3]", "m/s", Some("mm/s")),
                ("q_m[3]", "rad", Some("deg")),
                ("enc_m[1]", "rad", Some("deg")),
                ("enc_l[3]", "m", Some("mm")),
                ("q0[1]", "rad", Some("deg")),
                ("p_ee[2]", "m", Some("mm")),
                ("tau_m[1]", "N.m", None),
            ],
        );
    }

    /// The eager outputs of the model's current plant, by FMU variable name.
    fn eager(m: &RobotFmu) -> Vec<(String, f64)> {
        let p = m.plant.as_ref().expect("a built plant");
        let (o, mut v) = (p.outputs(), Vec::new());
        let e = p.encoders();
        for j in 0..3 {
            let x = &o.joints[j];
            for (name, val) in [
                (n::Q_L, x.link_position),
                (n::QD_L, x.link_velocity),
                (n::Q_M, x.motor_position),
                (n::QD_M, x.motor_velocity),
                (n::ENC_L, e.link[j]),
                (n::ENC_M, e.motor[j]),
                (n::PHI, x.deflection),
                (n::TAU_K, x.spring_torque),
                (n::P_EE, o.end_effector[j]),
            ] {
                v.push((format!("{name}[{}]", j + 1), val));
            }
        }
        v.push((n::ENERGY.to_string(), p.energy()));
        v
    }

    /// Reads every output through the table (the path of `fmi2GetReal`, after the layer's
    /// `calculate_values`) in the order `first` gives (encoders first, the rest first, or
    /// the energy first) and compares each with the eager value, bit for bit.
    fn reads_are_eager(t: &VariableTable<RobotFmu>, m: &mut RobotFmu, first: &str, at: &str) {
        m.calculate_values().expect("calculate_values");
        let want = eager(m);
        let mut order: Vec<&(String, f64)> =
            want.iter().filter(|(k, _)| k.starts_with(first)).collect();
        order.extend(want.iter().filter(|(k, _)| !k.starts_with(first)));
        for (name, value) in order {
            let got = match &t.by_name(name).expect("declared").accessor {
                Accessor::Real { get, .. } => get(m),
                _ => panic!("{name} is not a Real"),
            };
            assert_eq!(
                got.to_bits(),
                value.to_bits(),
                "{name} {at}: lazy {got}, eager {value}"
            );
        }
    }

    /// The outputs are computed when read and cached until the state changes ([`OutputCache`]):
    /// at every point of the FMU's life (before and after initialization, after steps with
    /// every output read, with none read and with only the encoders read, after an input
    /// set, after a restored state, after a parameter set that rebuilds the plant), a read
    /// of any output, whichever group is read first, gives exactly the bits of the eager
    /// `Plant::outputs` / `Plant::encoders` / `Plant::energy` of the current plant.
    /// Mutants that fail it: `self.out.clear()` left out of `do_step` (the outputs of the
    /// step before), or out of `build` (after `q0` is set, the outputs of the old plant).
    #[test]
    fn lazy_outputs_read_the_eager_bits_at_every_point() {
        let t = build_table::<RobotFmu>().expect("valid table");
        let set = |m: &mut RobotFmu, name: &str, v: f64| match &t
            .by_name(name)
            .expect("declared")
            .accessor
        {
            Accessor::Real { set: Some(s), .. } => s(m, v).expect("accepted"),
            _ => panic!("{name} is not a settable Real"),
        };
        let mut m = RobotFmu {
            configuration: CONFIG_ROBOT,
            ..RobotFmu::default()
        };
        set(&mut m, "q0[2]", 0.12697278961407893);
        set(&mut m, "q0[3]", 0.17381430961928535);
        reads_are_eager(&t, &mut m, n::ENC_L, "before initialization");
        m.enter_initialization(0.0).expect("enter");
        m.exit_initialization().expect("exit");
        reads_are_eager(&t, &mut m, n::Q_L, "after initialization");
        let h = 1e-3;
        let mut tk = 0.0;
        let mut step = |m: &mut RobotFmu| {
            m.do_step(tk, h).expect("step");
            tk += h;
        };
        for (k, first) in [n::ENC_L, n::ENERGY, n::P_EE, n::ENC_M]
            .into_iter()
            .enumerate()
        {
            set(&mut m, "tau_m[1]", 0.02 * (k as f64 + 1.0));
            set(&mut m, "tau_m[3]", -0.01);
            reads_are_eager(&t, &mut m, first, &format!("after an input set, step {k}"));
            step(&mut m);
            reads_are_eager(&t, &mut m, first, &format!("after step {k}"));
            step(&mut m); // nothing read
                          // Only the encoders read (what the controller reads every step), then a step.
            let enc = match &t.by_name("enc_l[2]").expect("declared").accessor {
                Accessor::Real { get, .. } => get(&m),
                _ => unreachable!(),
            };
            assert!(enc.is_finite());
            step(&mut m);
            reads_are_eager(
                &t,
                &mut m,
                first,
                &format!("after the encoders alone, step {k}"),
            );
        }
        let mut w = StateWriter::new();
        m.write_state(&mut w);
        let saved = w.into_bytes();
        let before: Vec<u64> = eager(&m).iter().map(|(_, v)| v.to_bits()).collect();
        for _ in 0..3 {
            step(&mut m);
        }
        reads_are_eager(&t, &mut m, n::Q_L, "three steps after the saved state");
        let mut r = StateReader::new(&saved);
        m.read_state(&mut r).expect("state reads back");
        reads_are_eager(&t, &mut m, n::ENC_L, "after the restored state");
        let restored: Vec<u64> = eager(&m).iter().map(|(_, v)| v.to_bits()).collect();
        assert_eq!(before, restored, "the restored state is the saved one");
        set(&mut m, "q0[2]", 0.2);
        reads_are_eager(&t, &mut m, n::QD_L, "after q0 was set (rebuilt plant)");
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
