//! The FMU variable names as they appear in the modelDescription.xml of `NsaController` and
//! `NsaRobot`. Per-joint variables are arrays `name[j]`, j = 1..3: [`at`] writes the element
//! name. The FMUs declare their variables with these constants and the system-file generator
//! (nsa-experiment) writes start values, connections and records with them.

/// Model identifier (and FMU file stem) of the controller FMU.
pub const CONTROLLER_MODEL: &str = "NsaController";
/// Model identifier (and FMU file stem) of the plant FMU.
pub const PLANT_MODEL: &str = "NsaRobot";

/// The element `name[j]` of an array variable, `j` 1-based as in the XML.
pub fn at(name: &str, j: usize) -> String {
    format!("{name}[{j}]")
}

// ---- both FMUs ----
/// Integer: [`crate::Configuration`].
pub const CONFIGURATION: &str = "configuration";

// ---- controller: parameters ----
/// Sample period T_s.
pub const TS: &str = "Ts";
/// Integer: [`crate::Law`].
pub const LAW: &str = "law";
/// Integer: [`crate::Reaching`].
pub const REACHING: &str = "reaching";
/// Integer: [`crate::Reference`].
pub const REFERENCE: &str = "reference";
/// Boolean: use the inputs `q_ref`, `qd_ref`, `qdd_ref`.
pub const USE_EXTERNAL_REFERENCE: &str = "use_external_reference";
/// TSM gains of Eq. (13)-(16), arrays over the joints, in the order of `TsmParams`.
pub const ALPHA: &str = "alpha";
/// See [`ALPHA`].
pub const BETA: &str = "beta";
/// See [`ALPHA`].
pub const CHI: &str = "chi";
/// See [`ALPHA`].
pub const GAMMA: &str = "gamma";
/// See [`ALPHA`].
pub const ALPHA_T: &str = "alpha_t";
/// See [`ALPHA`].
pub const BETA_T: &str = "beta_t";
/// See [`ALPHA`].
pub const RHO: &str = "rho";
/// See [`ALPHA`].
pub const DELTA: &str = "delta";
/// PD gains (laws 1 and 3), arrays.
pub const KP: &str = "kp";
/// See [`KP`].
pub const KD: &str = "kd";
/// Inner spring-torque loop.
pub const INNER_BANDWIDTH: &str = "inner_bandwidth";
/// See [`INNER_BANDWIDTH`].
pub const INNER_DAMPING_RATIO: &str = "inner_damping_ratio";
/// See [`INNER_BANDWIDTH`].
pub const DEFLECTION_RATE_CUTOFF: &str = "deflection_rate_cutoff";
/// Velocity estimator.
pub const LINK_VELOCITY_CUTOFF: &str = "link_velocity_cutoff";
/// See [`LINK_VELOCITY_CUTOFF`].
pub const MOTOR_VELOCITY_CUTOFF: &str = "motor_velocity_cutoff";
/// Joint-sine reference, arrays.
pub const REF_AMPLITUDE: &str = "ref_amplitude";
/// See [`REF_AMPLITUDE`].
pub const REF_OMEGA: &str = "ref_omega";
/// See [`REF_AMPLITUDE`].
pub const REF_PHASE: &str = "ref_phase";
/// See [`REF_AMPLITUDE`].
pub const REF_OFFSET: &str = "ref_offset";
/// Circle reference (arrays of 3: centre, u, v).
pub const CIRCLE_CENTRE: &str = "circle_centre";
/// See [`CIRCLE_CENTRE`].
pub const CIRCLE_U: &str = "circle_u";
/// See [`CIRCLE_CENTRE`].
pub const CIRCLE_V: &str = "circle_v";
/// See [`CIRCLE_CENTRE`].
pub const CIRCLE_RADIUS: &str = "circle_radius";
/// See [`CIRCLE_CENTRE`].
pub const CIRCLE_PERIOD: &str = "circle_period";
/// See [`CIRCLE_CENTRE`].
pub const CIRCLE_START_ANGLE: &str = "circle_start_angle";
/// See [`CIRCLE_CENTRE`].
pub const CIRCLE_RAMP_TIME: &str = "circle_ramp_time";

// ---- controller: inputs and outputs ----
/// Link encoder reading: plant output, controller input (arrays).
pub const ENC_L: &str = "enc_l";
/// Motor encoder reading: plant output, controller input.
pub const ENC_M: &str = "enc_m";
/// External reference inputs of the controller.
pub const Q_REF: &str = "q_ref";
/// See [`Q_REF`].
pub const QD_REF: &str = "qd_ref";
/// See [`Q_REF`].
pub const QDD_REF: &str = "qdd_ref";
/// Motor torque: controller output, plant input.
pub const TAU_M: &str = "tau_m";
/// Controller diagnostics outputs.
pub const E: &str = "e";
/// See [`E`].
pub const E_DOT: &str = "e_dot";
/// See [`E`].
pub const S: &str = "s";
/// See [`E`].
pub const TAU_K_STAR: &str = "tau_k_star";
/// See [`E`].
pub const Q_EXP: &str = "q_exp";

// ---- plant ----
/// Initial rest position (array).
pub const Q0: &str = "q0";
/// Largest RK4 substep (of `integrator` = rk4).
pub const MAX_SUBSTEP: &str = "max_substep";
/// Integer: [`crate::PlantIntegrator`].
pub const INTEGRATOR: &str = "integrator";
/// External disturbance input (array).
pub const TAU_EXT: &str = "tau_ext";
/// Mismatch factors real/nominal (those of the experiments).
pub const MISMATCH_LINK_INERTIA: &str = "mismatch_link_inertia";
/// See [`MISMATCH_LINK_INERTIA`].
pub const MISMATCH_LINK_DAMPING: &str = "mismatch_link_damping";
/// See [`MISMATCH_LINK_INERTIA`].
pub const MISMATCH_STIFFNESS: &str = "mismatch_stiffness";
/// See [`MISMATCH_LINK_INERTIA`].
pub const MISMATCH_MOTOR_INERTIA: &str = "mismatch_motor_inertia";
/// Plant-only mismatch factors of the robustness campaigns.
pub const MISMATCH_FRICTION: &str = "mismatch_friction";
/// See [`MISMATCH_FRICTION`].
pub const MISMATCH_HYSTERESIS: &str = "mismatch_hysteresis";
/// See [`MISMATCH_FRICTION`].
pub const MISMATCH_ENCODER_NOISE: &str = "mismatch_encoder_noise";
/// See [`MISMATCH_FRICTION`].
pub const MISMATCH_PAYLOAD: &str = "mismatch_payload";
/// Plant outputs (arrays).
pub const Q_L: &str = "q_l";
/// See [`Q_L`].
pub const QD_L: &str = "qd_l";
/// See [`Q_L`].
pub const Q_M: &str = "q_m";
/// See [`Q_L`].
pub const QD_M: &str = "qd_m";
/// See [`Q_L`].
pub const PHI: &str = "phi";
/// See [`Q_L`].
pub const TAU_K: &str = "tau_k";
/// End-effector position (array of 3).
pub const P_EE: &str = "p_ee";
/// Mechanical energy.
pub const ENERGY: &str = "energy";

// ---- plant non-idealities (arrays over the joints) ----
/// Motor (+ gearhead) friction at the rotor, Coulomb level.
pub const MOTOR_COULOMB: &str = "motor_friction_coulomb";
/// Motor friction, Stribeck (static) level.
pub const MOTOR_STATIC: &str = "motor_friction_static";
/// Motor friction, Stribeck velocity.
pub const MOTOR_STRIBECK_VELOCITY: &str = "motor_friction_stribeck_velocity";
/// Motor friction, viscous coefficient.
pub const MOTOR_VISCOUS: &str = "motor_friction_viscous";
/// Link bearing friction, Coulomb level.
pub const LINK_COULOMB: &str = "link_friction_coulomb";
/// Link friction, Stribeck (static) level.
pub const LINK_STATIC: &str = "link_friction_static";
/// Link friction, Stribeck velocity.
pub const LINK_STRIBECK_VELOCITY: &str = "link_friction_stribeck_velocity";
/// Link friction, viscous coefficient.
pub const LINK_VISCOUS: &str = "link_friction_viscous";
/// Bouc–Wen hysteresis stiffness k_h of the NSA springs.
pub const HYSTERESIS_K_H: &str = "hysteresis_k_h";
/// Bouc–Wen A.
pub const HYSTERESIS_A: &str = "hysteresis_a";
/// Bouc–Wen β.
pub const HYSTERESIS_BETA: &str = "hysteresis_beta";
/// Bouc–Wen γ.
pub const HYSTERESIS_GAMMA: &str = "hysteresis_gamma";
/// Motor encoder resolution.
pub const MOTOR_COUNTS_PER_REV: &str = "motor_counts_per_rev";
/// Link encoder resolution.
pub const LINK_COUNTS_PER_REV: &str = "link_counts_per_rev";
/// Encoder noise σ in counts.
pub const NOISE_COUNTS: &str = "encoder_noise_counts";
/// Encoder noise seed (Integer, one for the plant).
pub const NOISE_SEED: &str = "encoder_seed";
