//! The co-simulation system file (nsa-master's TOML format) of an experiment: the one generator
//! behind both `nsa-cosim reproduce` (its `DIR/systems/*.toml`) and the committed
//! `models/*.system.toml` (`nsa-cosim experiment FILE --write-systems models/`).
//!
//! The experiment file (`models/single-joint-sine.toml`, `models/robot-circle.toml`) is the one
//! source of truth for a run: the same file drives the monolithic loop of this crate, so the
//! system file is generated from it rather than kept by hand beside it (where the two could
//! drift apart; tests/cosim/master_models.rs checks that the committed files are exactly what
//! [`model_system_files`] writes, and that they reproduce the monolithic runs).
//!
//! **Coupling to the FMU pair.** This module knows the variable names, enumerations and file
//! names of the two FMUs of this workspace, `NsaController` (fmu/controller) and `NsaRobot`
//! (fmu/plant): `configuration`, `Ts`, `law`, `reaching`, the per-joint gains `alpha[i]` ...
//! `kd[i]`, the inner-loop, estimator and reference parameters, `q0[i]`, `mismatch_*`, the
//! encoders `enc_l[i]`/`enc_m[i]` and the torque `tau_m[i]`. Names and enumeration codes come
//! from nsa-vocab (`nsa_vocab::names`, `Law`, `Reaching`, `Reference`, `Configuration`), the
//! crate the FMUs declare their variables with, so a rename is one edit there (and the round
//! trip through nsa-master in tests/cosim/master_models.rs checks the result, as the master's check
//! names unknown variables). nsa-master itself stays generic.
//!
//! Each system couples one `NsaController` and one `NsaRobot` instance:
//!
//! ```text
//! plant.enc_l[i] -> controller.enc_l[i]     (link encoders)
//! plant.enc_m[i] -> controller.enc_m[i]     (motor encoders)
//! controller.tau_m[i] -> plant.tau_m[i]     (motor torque, held over T_s)
//! ```
//!
//! Start values: the controller's configuration, sample period T_s, outer law and its gains
//! (TSM Eq. (13)-(16) or PD), inner loop, estimator and reference; the plant's configuration,
//! initial rest position q(t0) = q_exp(t0), the experiment's mismatch factors and
//! `tau_ext[i]` = 0. [`start_values`] gives them as data (name, typed value, comment, in the
//! order they are set); the system file renders exactly that list, and the FMU tests
//! (fmu/controller/tests) set exactly that list on the loaded libraries, so the mapping
//! "experiment file → FMU start values" is written once.
//!
//! The master steps **Jacobi** with h = T_s from t0 for N = round(duration / T_s) steps: at t_k
//! it propagates the outputs in feedthrough order (plant encoders y_k → controller, whose
//! torque output depends directly on them → u_k → plant), then steps both FMUs from t_k with
//! those inputs, which is exactly the monolithic loop `y_k → u_k = C(y_k) →
//! plant.advance(T_s, u_k)` of [`crate::Experiment::run`].
//!
//! The controller's external reference input stays 0. The experiment's disturbance
//! τ_ext,i(t) = bias_i + amplitude_i sin(2π f_i t) becomes one nsa-master source per joint with
//! a non-zero term (`sources = [...]`, written only then, so the committed files of the
//! undisturbed experiments do not change): `kind = "sine"` with `offset = bias_i` if
//! `amplitude_i ≠ 0`, else `kind = "constant"`. The master evaluates it at t_k = t0 + k·T_s
//! with the formula of [`crate::Experiment::disturbance`] (`phase = 0` adds an exact 0) and
//! sets `plant.tau_ext[i]` before stepping, which is what the monolithic loop hands
//! `plant.advance` at t_k; the coupled run is thus bitwise the monolithic one. The start value
//! `tau_ext[i]` = 0 stays (it only applies during initialisation). Such a system cannot be
//! exported to SSP (nsa-master refuses sources there).
//!
//! **Variants of a run.** [`system_file`] writes the experiment as it stands. The trace checks
//! of nsa-verification run variants of it through the same FMUs: another outer law (a
//! reaching-law variant or other TSM gains), an initial error (the link at rest away from
//! q_exp(t0)), a shorter run, their own recorded variables. [`system_file_with`] takes those
//! as [`SystemOverrides`]; with `SystemOverrides::default()` it writes exactly what
//! [`system_file`] writes.

use crate::Experiment;
use nsa_control::{ControlError, OuterLaw, OuterLawSpec, ReachingLaw, ReferenceSpec, TsmMode};
use nsa_plant::integrate::Integrator;
use nsa_plant::PlantParams;
use nsa_vocab::names as n;
use nsa_vocab::{Configuration, Law, PlantIntegrator, Reaching, Reference as RefKind};

/// The experiment file both FMUs run when no start value is set (their defaults, issue
/// 14.2): `models/single-joint-sine.toml` as compiled into nsa-vocab, whose controller
/// [`nsa_vocab::DEFAULT_CONTROLLER`] gives the controller FMU's gains and whose mismatch
/// factors are the plant FMU's. A build-time constant (the test
/// `the_fmu_default_experiment_parses` guards it). Parsed once per process, then cloned.
pub fn fmu_default_experiment() -> (crate::ExperimentFile, crate::ControllerEntry) {
    static PARSED: std::sync::OnceLock<(crate::ExperimentFile, crate::ControllerEntry)> =
        std::sync::OnceLock::new();
    PARSED.get_or_init(parse_fmu_default_experiment).clone()
}

fn parse_fmu_default_experiment() -> (crate::ExperimentFile, crate::ControllerEntry) {
    let file: crate::ExperimentFile = match toml::from_str(nsa_vocab::SINGLE_JOINT_SINE_TOML) {
        Ok(f) => f,
        Err(e) => panic!("models/single-joint-sine.toml does not parse: {e}"),
    };
    let entry = file
        .controllers
        .iter()
        .find(|c| c.name == nsa_vocab::DEFAULT_CONTROLLER)
        .cloned();
    match entry {
        Some(c) => (file, c),
        None => panic!("models/single-joint-sine.toml has no controller 'tsm'"),
    }
}

/// Instance name of the controller in every system file (and so in the CSV/MCAP columns).
pub const CONTROLLER: &str = "controller";
/// Instance name of the plant, see [`CONTROLLER`].
pub const PLANT: &str = "plant";
/// File name of the packaged controller FMU (`nsa-cosim fmu`).
pub const CONTROLLER_FMU: &str = "NsaController.fmu";
/// File name of the packaged plant FMU.
pub const PLANT_FMU: &str = "NsaRobot.fmu";
/// Where the committed system files find the FMUs, relative to `models/` (`nsa-cosim fmu`
/// packages into `target/fmu/`).
pub const MODELS_FMU_DIR: &str = "../target/fmu";
/// The controllers whose system files are kept in `models/` (the paper's comparison).
pub const MODEL_CONTROLLERS: [&str; 3] = ["tsm", "pd-cascade", "pd-paper"];
/// Output interval of the committed system files, in samples (100 Hz at T_s = 1 ms).
pub const MODEL_OUTPUT_EVERY: u32 = 10;

/// Experiments whose committed system files use a shorter stem than the experiment name (the
/// names cited in the book and the benchmark); any other experiment uses its name.
const MODEL_STEMS: [(&str, &str); 1] = [("single-joint-sine", "single-joint")];

/// Why a system file could not be written for an experiment.
#[derive(Debug, thiserror::Error)]
pub enum SystemFileError {
    /// The experiment injects the first-sample fault, which a system file of the FMU pair
    /// cannot express (the master hands the controller the plant's real first outputs).
    #[error(
        "{experiment}: first_sample_fault = true has no co-simulation equivalent; only the \
         monolithic loop (nsa-cosim experiment) injects it"
    )]
    FirstSampleFault {
        /// Experiment name.
        experiment: String,
    },
    /// The requested controller is not among the experiment's `[[controllers]]`.
    #[error("{experiment}: no controller named '{controller}' in the experiment file")]
    NoController {
        /// Experiment name.
        experiment: String,
        /// The name asked for.
        controller: String,
    },
    /// The reference could not be sampled at t0 (for the plant's initial position).
    #[error("{experiment}: reference at t0 = {t0}: {source}")]
    Reference {
        /// Experiment name.
        experiment: String,
        /// Start time.
        t0: f64,
        /// What the reference said.
        #[source]
        source: ControlError,
    },
    /// A start value or simulation setting is NaN or infinite (TOML could hold it, the FMUs
    /// would reject it).
    #[error("{experiment}: {instance}.{name} = {value} is not finite")]
    NonFinite {
        /// Experiment name.
        experiment: String,
        /// Instance (`controller`, `plant`) or `simulation`.
        instance: &'static str,
        /// Variable or setting.
        name: String,
        /// The value.
        value: f64,
    },
    /// An output interval that is not a positive finite number.
    #[error("{experiment}: output interval {value} must be finite and > 0")]
    OutputInterval {
        /// Experiment name.
        experiment: String,
        /// The value given.
        value: f64,
    },
    /// An overriding outer law that is not valid for the experiment's joints.
    #[error("{experiment}: controller '{controller}': overriding law: {source}")]
    Law {
        /// Experiment name.
        experiment: String,
        /// Controller whose law was replaced.
        controller: String,
        /// Why the law was refused.
        #[source]
        source: ControlError,
    },
    /// An initial position override with the wrong number of joints.
    #[error("{experiment}: q0 override has {got} values, the experiment has {expected} joints")]
    InitialPosition {
        /// Experiment name.
        experiment: String,
        /// Values given.
        got: usize,
        /// Joints of the experiment.
        expected: usize,
    },
    /// A run length override that is not at least one sample period.
    #[error("{experiment}: duration {value} s must be finite and give at least one sample of Ts = {ts} s")]
    Duration {
        /// Experiment name.
        experiment: String,
        /// The value given.
        value: f64,
        /// The experiment's sample period.
        ts: f64,
    },
    /// The plant's integrator has no setting of the plant FMU: the FMU runs RK4 (any
    /// `max_substep`) or the event-locating RK4 with the settings of
    /// [`Integrator::RK4_EVENTS`], nothing else.
    #[error("{experiment}: the plant integrator {integrator:?} has no plant FMU setting (integrator = 0: rk4 with any max_substep; 1: rk4-events with the shipped settings)")]
    Integrator {
        /// Experiment name.
        experiment: String,
        /// The plant file's integrator.
        integrator: Integrator,
    },
    /// A recorded variable name that cannot be written as given (empty, or with a quote,
    /// backslash or control character), or an empty record list.
    #[error("{experiment}: recorded variable {name:?}: must be a non-empty `instance.variable` without quotes, backslashes or control characters")]
    Record {
        /// Experiment name.
        experiment: String,
        /// The name given (empty if the list was empty).
        name: String,
    },
}

/// How a system file is written besides the experiment's own content.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemFileOptions {
    /// Path of the controller FMU as written into the file (relative paths resolve against the
    /// system file's directory).
    pub controller_fmu: String,
    /// Path of the plant FMU, see `controller_fmu`.
    pub plant_fmu: String,
    /// Comment lines after the title line (provenance, how to regenerate and run); written
    /// with a `# ` prefix, embedded newlines split into further comment lines.
    pub header: Vec<String>,
    /// `simulation.output_interval` in seconds; `None`: every macro step is output.
    pub output_interval: Option<f64>,
}

/// What a system file may change relative to the experiment file (see the module doc,
/// "Variants of a run"). Every field `None` (the default): the experiment as written.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SystemOverrides {
    /// The controller's outer law instead of the one in the experiment file (validated for
    /// the experiment's joints). The `law`/`reaching` enumerations and gains are written from
    /// it, so a reaching-law variant, the paper-literal mode or other gains go here.
    pub law: Option<OuterLawSpec>,
    /// The plant's initial rest position `q0[i]` instead of the reference at t0 (one value
    /// per joint); the controller still starts its reference at q_exp(t0), so a difference is
    /// an initial tracking error.
    pub q0: Option<Vec<f64>>,
    /// Run length in s instead of the experiment's `duration`: stop = t0 + N T_s with
    /// N = round(duration / T_s), as [`crate::Experiment::n_samples`] counts.
    pub duration: Option<f64>,
    /// `simulation.record` instead of the default list (controller `q_exp`, `e`, `e_dot`, `s`,
    /// `tau_k_star`, `tau_m`; plant `q_l`, `qd_l`, `enc_l`, `phi`, `tau_k`, and `p_ee` for the
    /// robot). The master checks that the names exist.
    pub record: Option<Vec<String>>,
}

/// The value of one start value, typed as the FMU variable it sets (`fmi2SetReal`,
/// `fmi2SetInteger`, `fmi2SetBoolean`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StartValue {
    /// A Real variable (always finite: [`start_values`] refuses NaN and infinities).
    Real(f64),
    /// An Integer variable (an enumeration such as `law`, or `configuration`).
    Integer(i32),
    /// A Boolean variable.
    Boolean(bool),
}

/// One start value of an FMU instance: variable name (`alpha[1]`), value and an optional
/// end-of-line comment for the system file.
#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    /// The FMU variable's name, as in its modelDescription.xml.
    pub name: String,
    /// Its value.
    pub value: StartValue,
    /// Written after the value in the system file (`# ...`); no effect on the run.
    pub comment: Option<&'static str>,
}

/// The start values of both instances of a system, in the order they are to be set (the
/// controller's `configuration` first: it selects the nominal model the others refer to).
/// The one mapping "experiment file → FMU start values": the system files render exactly
/// these lists, and the FMU tests set exactly these on the loaded libraries.
#[derive(Debug, Clone, PartialEq)]
pub struct StartValues {
    /// The [`CONTROLLER`] instance (`NsaController`).
    pub controller: Vec<Start>,
    /// The [`PLANT`] instance (`NsaRobot`).
    pub plant: Vec<Start>,
}

/// Collects start values, refusing non-finite floats.
struct Starts<'a> {
    experiment: &'a str,
    instance: &'static str,
    items: Vec<Start>,
}

impl<'a> Starts<'a> {
    fn new(experiment: &'a str, instance: &'static str) -> Self {
        Starts {
            experiment,
            instance,
            items: Vec::new(),
        }
    }

    fn int(&mut self, name: impl Into<String>, v: i32, comment: Option<&'static str>) {
        self.items.push(Start {
            name: name.into(),
            value: StartValue::Integer(v),
            comment,
        });
    }

    fn real(&mut self, name: impl Into<String>, v: f64) -> Result<(), SystemFileError> {
        self.real_c(name, v, None)
    }

    fn real_c(
        &mut self,
        name: impl Into<String>,
        v: f64,
        comment: Option<&'static str>,
    ) -> Result<(), SystemFileError> {
        let name = name.into();
        if !v.is_finite() {
            return Err(SystemFileError::NonFinite {
                experiment: self.experiment.to_string(),
                instance: self.instance,
                name,
                value: v,
            });
        }
        self.items.push(Start {
            name,
            value: StartValue::Real(v),
            comment,
        });
        Ok(())
    }
}

/// A start value in TOML form (reals through [`num`], so they parse back bit-exactly).
fn toml_value(v: StartValue) -> String {
    match v {
        // Finite by construction (`Starts::real_c`); `NaN` would not be TOML, but cannot occur.
        StartValue::Real(x) => num(x).unwrap_or_else(|| format!("{x}")),
        StartValue::Integer(i) => i.to_string(),
        StartValue::Boolean(b) => b.to_string(),
    }
}

/// A finite float in TOML form that parses back to the same f64; `None` if not finite.
fn num(x: f64) -> Option<String> {
    if !x.is_finite() {
        return None;
    }
    let s = format!("{x:?}");
    Some(if s.contains('.') || s.contains('e') {
        s
    } else {
        format!("{s}.0")
    })
}

/// A TOML key: bare if it can be, else quoted (`"alpha[1]"`).
fn key(k: &str) -> String {
    if !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        k.to_string()
    } else {
        format!("{k:?}")
    }
}

fn comment_lines(out: &mut String, text: &str) {
    for line in text.lines() {
        if line.is_empty() {
            out.push_str("#\n");
        } else {
            out.push_str("# ");
            out.push_str(line);
            out.push('\n');
        }
    }
}

/// The TOML text of the system running controller `controller` of `exp` through the FMU pair.
pub fn system_file(
    exp: &Experiment,
    controller: &str,
    opts: &SystemFileOptions,
) -> Result<String, SystemFileError> {
    system_file_with(exp, controller, opts, &SystemOverrides::default())
}

/// The experiment's controller entry named `controller`.
fn controller_entry<'e>(
    exp: &'e Experiment,
    controller: &str,
) -> Result<&'e crate::ControllerEntry, SystemFileError> {
    exp.file
        .controllers
        .iter()
        .find(|c| c.name == controller)
        .ok_or_else(|| SystemFileError::NoController {
            experiment: exp.file.name.clone(),
            controller: controller.to_string(),
        })
}

/// The comment of the start value of an input of a joint the configuration does not have.
const UNUSED_JOINT: &str = "unused: the configuration has no such joint";

/// The start values of both FMU instances that run controller `controller` of `exp` (see
/// [`StartValues`]): the controller's configuration, T_s, outer law and its gains (TSM
/// Eq. (13)-(16) or PD), inner loop, estimator and reference; the plant's configuration,
/// initial rest position q(t0) = q_exp(t0), mismatch factors and `tau_ext[i]` = 0; and the
/// value 0 of every input the configuration does not use (the joints it does not have, the
/// external reference inputs).
/// `over.law` and `over.q0` apply (validated as in [`system_file_with`]); the other
/// overrides concern the simulation, not the start values, and are ignored here.
///
/// The disturbance is not a start value: [`disturbance_sources`] gives it as master sources.
pub fn start_values(
    exp: &Experiment,
    controller: &str,
    over: &SystemOverrides,
) -> Result<StartValues, SystemFileError> {
    let f = &exp.file;
    let name = f.name.as_str();
    let entry = controller_entry(exp, controller)?;
    if f.first_sample_fault {
        return Err(SystemFileError::FirstSampleFault {
            experiment: name.to_string(),
        });
    }
    let n = exp.n_joints();
    let law = match &over.law {
        Some(l) => {
            OuterLaw::from_spec(l, n).map_err(|source| SystemFileError::Law {
                experiment: name.to_string(),
                controller: controller.to_string(),
                source,
            })?;
            l
        }
        None => &entry.law,
    };
    if let Some(q) = &over.q0 {
        if q.len() != n {
            return Err(SystemFileError::InitialPosition {
                experiment: name.to_string(),
                got: q.len(),
                expected: n,
            });
        }
    }
    let configuration = Configuration::of(&exp.nominal).code();

    let mut c = Starts::new(name, CONTROLLER);
    c.int(
        n::CONFIGURATION,
        configuration,
        Some("set first: selects the nominal model"),
    );
    c.real(n::TS, f.ts)?;
    law_starts(&mut c, law)?;
    c.real(n::INNER_BANDWIDTH, f.inner.bandwidth)?;
    c.real(n::INNER_DAMPING_RATIO, f.inner.damping_ratio)?;
    c.real(n::DEFLECTION_RATE_CUTOFF, f.inner.deflection_rate_cutoff_hz)?;
    c.real(n::LINK_VELOCITY_CUTOFF, f.estimator.link_cutoff_hz)?;
    c.real(n::MOTOR_VELOCITY_CUTOFF, f.estimator.motor_cutoff_hz)?;
    reference_starts(&mut c, &f.reference, n)?;
    unused_controller_inputs(&mut c, n)?;

    let p = plant_starts(exp, over, configuration)?;
    Ok(StartValues {
        controller: c.items,
        plant: p.items,
    })
}

/// The controller's outer law and its gains: TSM (Eq. (13)-(16), its mode and reaching law)
/// or one of the two PDs.
fn law_starts(c: &mut Starts<'_>, law: &OuterLawSpec) -> Result<(), SystemFileError> {
    match law {
        OuterLawSpec::Tsm {
            joints,
            mode,
            reaching,
        } => {
            match mode {
                TsmMode::PaperLiteral => c.int(
                    n::LAW,
                    Law::TsmPaperLiteral.code(),
                    Some("TSM with Eq. (15) as printed"),
                ),
                TsmMode::ActuatorAware => c.int(
                    n::LAW,
                    Law::TsmAware.code(),
                    Some("tsm-aware: TSM, NSA inverse scheduled on the local stiffness"),
                ),
                TsmMode::Corrected => c.int(n::LAW, Law::Tsm.code(), Some("TSM, Eq. (13)-(16)")),
            }
            if *reaching == ReachingLaw::Power {
                c.int(
                    n::REACHING,
                    Reaching::Power.code(),
                    Some("power sig(s)^rho, Eq. (14)"),
                );
            } else {
                c.int(
                    n::REACHING,
                    Reaching::Saturated.code(),
                    Some("saturated sat(s/delta), Eq. (16)"),
                );
            }
            for (j, p) in joints.iter().enumerate() {
                let k = j + 1;
                for (v, x) in [
                    (n::ALPHA, p.alpha),
                    (n::BETA, p.beta),
                    (n::CHI, p.chi),
                    (n::GAMMA, p.gamma),
                    (n::ALPHA_T, p.alpha_t),
                    (n::BETA_T, p.beta_t),
                    (n::RHO, p.rho),
                    (n::DELTA, p.delta),
                ] {
                    c.real(n::at(v, k), x)?;
                }
            }
        }
        OuterLawSpec::Pd { joints } | OuterLawSpec::PdPaper { joints } => {
            if matches!(law, OuterLawSpec::PdPaper { .. }) {
                c.int(
                    n::LAW,
                    Law::PdPaper.code(),
                    Some("pd-paper: PD straight to the motor torque"),
                );
            } else {
                c.int(
                    n::LAW,
                    Law::PdCascade.code(),
                    Some("pd-cascade: PD through the inner loop"),
                );
            }
            for (j, g) in joints.iter().enumerate() {
                c.real(n::at(n::KP, j + 1), g.kp)?;
                c.real(n::at(n::KD, j + 1), g.kd)?;
            }
        }
    }
    Ok(())
}

/// The controller's built-in reference for `n` joints: joint sines or the Cartesian circle.
fn reference_starts(
    c: &mut Starts<'_>,
    reference: &ReferenceSpec,
    n: usize,
) -> Result<(), SystemFileError> {
    match reference {
        ReferenceSpec::JointSine {
            amplitude,
            omega,
            phase,
            offset,
        } => {
            c.int(n::REFERENCE, RefKind::JointSine.code(), Some("joint sines"));
            for j in 0..n {
                let k = j + 1;
                let at = |v: &Vec<f64>| v.get(j).copied().unwrap_or(0.0);
                c.real(n::at(n::REF_AMPLITUDE, k), at(amplitude))?;
                c.real(n::at(n::REF_OMEGA, k), at(omega))?;
                c.real(n::at(n::REF_PHASE, k), at(phase))?;
                c.real(n::at(n::REF_OFFSET, k), at(offset))?;
            }
        }
        ReferenceSpec::CartesianCircle {
            centre,
            radius,
            period,
            u,
            v,
            start_angle,
            ramp_time,
        } => {
            c.int(
                n::REFERENCE,
                RefKind::Circle.code(),
                Some("Cartesian circle"),
            );
            for j in 0..3 {
                let k = j + 1;
                c.real(n::at(n::CIRCLE_CENTRE, k), centre[j])?;
                c.real(n::at(n::CIRCLE_U, k), u[j])?;
                c.real(n::at(n::CIRCLE_V, k), v[j])?;
            }
            c.real(n::CIRCLE_RADIUS, *radius)?;
            c.real(n::CIRCLE_PERIOD, *period)?;
            c.real(n::CIRCLE_START_ANGLE, *start_angle)?;
            c.real(n::CIRCLE_RAMP_TIME, *ramp_time)?;
        }
    }
    Ok(())
}

/// The value 0 of every controller input a configuration of `n` joints does not use.
fn unused_controller_inputs(c: &mut Starts<'_>, n: usize) -> Result<(), SystemFileError> {
    // Every input the configuration does not use gets its value (the FMU's own start value,
    // 0) here, so that the system gives every input a value and the master's check has no
    // "not connected" finding to report: FMI 2.0 has no way to mark an input unused, and a
    // checker that guessed would also hide a forgotten connection.
    for j in n + 1..=nsa_plant::MAX_JOINTS {
        for v in [n::ENC_L, n::ENC_M] {
            c.real_c(format!("{v}[{j}]"), 0.0, Some(UNUSED_JOINT))?;
        }
    }
    for v in [n::Q_REF, n::QD_REF, n::QDD_REF] {
        for j in 1..=nsa_plant::MAX_JOINTS {
            c.real_c(
                format!("{v}[{j}]"),
                0.0,
                Some("unused: the built-in reference is used (use_external_reference = false)"),
            )?;
        }
    }
    Ok(())
}

/// The plant's integrator as start values: `integrator = 1` for the event-locating RK4,
/// `max_substep` for RK4 when it is not the compiled-in file's, nothing for the compiled-in
/// RK4 (so the committed system files of the experiments do not change).
fn integrator_starts(
    p: &mut Starts<'_>,
    exp: &Experiment,
    configuration: Configuration,
) -> Result<(), SystemFileError> {
    let integrator = exp.actual.integrator();
    let (rig, robot) = nsa_vocab::default_params();
    let compiled_in = match configuration {
        Configuration::SingleJoint => rig.integrator,
        Configuration::Robot => robot.integrator,
    };
    match (PlantIntegrator::of(&integrator), integrator) {
        (Some(PlantIntegrator::Rk4), Integrator::Rk4 { max_substep }) => {
            if integrator != compiled_in {
                p.real_c(
                    n::MAX_SUBSTEP,
                    max_substep,
                    Some("the plant file's RK4 substep"),
                )?;
            }
            Ok(())
        }
        (Some(code @ PlantIntegrator::Rk4Events), _) => {
            p.int(
                n::INTEGRATOR,
                code.code(),
                Some("rk4-events: RK4 restarted at the friction and hysteresis switching instants"),
            );
            Ok(())
        }
        _ => Err(SystemFileError::Integrator {
            experiment: exp.file.name.clone(),
            integrator,
        }),
    }
}

/// The plant's start values: configuration, the integrator unless it is the compiled-in RK4
/// ([`integrator_starts`]), initial position (the reference at t0 unless `over.q0`), mismatch
/// factors, `tau_ext[i]` = 0, and 0 for the joints it does not have.
fn plant_starts<'a>(
    exp: &'a Experiment,
    over: &SystemOverrides,
    configuration: i32,
) -> Result<Starts<'a>, SystemFileError> {
    let f = &exp.file;
    let name = f.name.as_str();
    let n = exp.n_joints();
    let q0 = exp
        .reference
        .sample(f.t0)
        .map_err(|source| SystemFileError::Reference {
            experiment: name.to_string(),
            t0: f.t0,
            source,
        })?
        .q;
    let m = f.mismatch;
    let mut p = Starts::new(name, PLANT);
    p.int(n::CONFIGURATION, configuration, None);
    integrator_starts(&mut p, exp, Configuration::of(&exp.nominal))?;
    match &over.q0 {
        Some(q) => {
            for (j, q) in q.iter().enumerate() {
                p.real_c(
                    format!("q0[{}]", j + 1),
                    *q,
                    Some("set for this run, not the reference at t0"),
                )?;
            }
        }
        None => {
            for (j, q) in q0.iter().enumerate().take(n) {
                p.real_c(format!("q0[{}]", j + 1), *q, Some("reference at t0"))?;
            }
        }
    }
    p.real(n::MISMATCH_LINK_INERTIA, m.link_inertia)?;
    p.real(n::MISMATCH_LINK_DAMPING, m.link_damping)?;
    p.real(n::MISMATCH_STIFFNESS, m.stiffness)?;
    p.real(n::MISMATCH_MOTOR_INERTIA, m.motor_inertia)?;
    // The plant-only factors of the campaigns: written only when set, so the committed system
    // files of the experiments (all 1) do not change.
    for (name, v) in [
        (n::MISMATCH_FRICTION, m.friction),
        (n::MISMATCH_HYSTERESIS, m.hysteresis),
        (n::MISMATCH_ENCODER_NOISE, m.encoder_noise),
        (n::MISMATCH_PAYLOAD, m.payload),
    ] {
        if v != 1.0 {
            p.real(name, v)?;
        }
    }
    for j in 1..=n {
        let driven = f.disturbance.as_ref().is_some_and(|d| {
            [&d.bias, &d.amplitude]
                .iter()
                .any(|v| v.get(j - 1).is_some_and(|x| *x != 0.0))
        });
        let comment = if driven {
            "initial value only: the source below drives it from t0 on"
        } else {
            "no disturbance in the experiment"
        };
        p.real_c(format!("tau_ext[{j}]"), 0.0, Some(comment))?;
    }
    for j in n + 1..=nsa_plant::MAX_JOINTS {
        for v in [n::TAU_M, n::TAU_EXT] {
            p.real_c(format!("{v}[{j}]"), 0.0, Some(UNUSED_JOINT))?;
        }
    }
    Ok(p)
}

/// [`system_file`] for a variant of the experiment's run (see [`SystemOverrides`]). The start
/// values are [`start_values`]`(exp, controller, over)`, rendered in its order.
pub fn system_file_with(
    exp: &Experiment,
    controller: &str,
    opts: &SystemFileOptions,
    over: &SystemOverrides,
) -> Result<String, SystemFileError> {
    let f = &exp.file;
    let name = f.name.as_str();
    controller_entry(exp, controller)?;
    let sources = disturbance_sources(exp)?;
    if let Some(dt) = opts.output_interval {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SystemFileError::OutputInterval {
                experiment: name.to_string(),
                value: dt,
            });
        }
    }
    let n = exp.n_joints();
    let n_samples = match over.duration {
        Some(d) => {
            let k = (d / f.ts).round();
            if !(d.is_finite() && k >= 1.0) {
                return Err(SystemFileError::Duration {
                    experiment: name.to_string(),
                    value: d,
                    ts: f.ts,
                });
            }
            k as usize
        }
        None => exp.n_samples(),
    };
    if let Some(r) = &over.record {
        let bad =
            |v: &String| v.is_empty() || v.chars().any(|c| c == '"' || c == '\\' || c.is_control());
        if let Some(v) = r.iter().find(|v| bad(v)) {
            return Err(SystemFileError::Record {
                experiment: name.to_string(),
                name: v.clone(),
            });
        }
        if r.is_empty() {
            return Err(SystemFileError::Record {
                experiment: name.to_string(),
                name: String::new(),
            });
        }
    }
    let starts = start_values(exp, controller, over)?;
    let robot = matches!(exp.nominal, PlantParams::Robot3dof(_));

    let mut s = Starts::new(name, "simulation");
    s.real("start", f.t0)?;
    s.real("stop", f.t0 + n_samples as f64 * f.ts)?;
    s.real("step", f.ts)?;
    if let Some(dt) = opts.output_interval {
        s.real("output_interval", dt)?;
    }

    let mut connections = Vec::new();
    for i in 1..=n {
        for (from, v) in [(PLANT, n::ENC_L), (PLANT, n::ENC_M), (CONTROLLER, n::TAU_M)] {
            let to = if from == PLANT { CONTROLLER } else { PLANT };
            let x = n::at(v, i);
            connections.push(format!("{from}.{x} -> {to}.{x}"));
        }
    }
    let mut record = Vec::new();
    if let Some(r) = &over.record {
        record.clone_from(r);
    } else {
        default_record(n, robot, &mut record);
    }

    let mut out = String::new();
    comment_lines(
        &mut out,
        &format!(
            "Co-simulation of experiment \"{name}\", controller \"{controller}\", through the FMUs."
        ),
    );
    if !f.description.trim().is_empty() {
        comment_lines(&mut out, &format!("({})", f.description.trim()));
    }
    for h in &opts.header {
        comment_lines(&mut out, h);
    }
    out.push_str("\nconnections = [\n");
    for cn in &connections {
        out.push_str(&format!("  \"{cn}\",\n"));
    }
    out.push_str("]\n");
    if !sources.is_empty() {
        out.push_str(
            "\n# The experiment's disturbance tau_ext[i](t) = bias + amplitude sin(2 pi f t),\n",
        );
        out.push_str("# evaluated by the master at t_k = t0 + k Ts and held over the step.\n");
        out.push_str("sources = [\n");
        for src in &sources {
            out.push_str(&format!("  {src},\n"));
        }
        out.push_str("]\n");
    }
    for (inst, fmu, items) in [
        (CONTROLLER, &opts.controller_fmu, &starts.controller),
        (PLANT, &opts.plant_fmu, &starts.plant),
    ] {
        out.push_str(&format!("\n[instances.{inst}]\nfmu = {fmu:?}\n"));
        out.push_str(&format!("\n[instances.{inst}.start]\n"));
        for st in items {
            out.push_str(&format!("{} = {}", key(&st.name), toml_value(st.value)));
            if let Some(cm) = st.comment {
                out.push_str(&format!("  # {cm}"));
            }
            out.push('\n');
        }
    }
    out.push_str("\n[simulation]\n");
    for st in &s.items {
        out.push_str(&format!("{} = {}\n", st.name, toml_value(st.value)));
    }
    out.push_str("# Jacobi: exactly the monolithic loop y_k = plant(t_k); u_k = C(y_k);\n");
    out.push_str("# plant.advance(h, u_k) (both FMUs step t_k -> t_k+1 on the values of t_k).\n");
    out.push_str("algorithm = \"jacobi\"\n");
    out.push_str("record = [\n");
    for r in &record {
        out.push_str(&format!("  \"{r}\",\n"));
    }
    out.push_str("]\n");
    Ok(out)
}

/// The experiment's disturbance as nsa-master sources, one inline TOML table per joint with a
/// non-zero bias or amplitude (see the module doc); empty without a disturbance.
pub fn disturbance_sources(exp: &Experiment) -> Result<Vec<String>, SystemFileError> {
    let mut out = Vec::new();
    let Some(d) = &exp.file.disturbance else {
        return Ok(out);
    };
    let name = exp.file.name.as_str();
    for i in 0..exp.n_joints() {
        let at = |v: &Vec<f64>| v.get(i).copied().unwrap_or(0.0);
        let (b, a, fr) = (at(&d.bias), at(&d.amplitude), at(&d.frequency_hz));
        let fin = |what: &str, x: f64| {
            num(x).ok_or_else(|| SystemFileError::NonFinite {
                experiment: name.to_string(),
                instance: "disturbance",
                name: format!("{what}[{}]", i + 1),
                value: x,
            })
        };
        let to = format!("{PLANT}.tau_ext[{}]", i + 1);
        if a != 0.0 {
            out.push(format!(
                "{{ to = \"{to}\", kind = \"sine\", amplitude = {}, frequency_hz = {}, phase = 0.0, offset = {} }}",
                fin("amplitude", a)?,
                fin("frequency_hz", fr)?,
                fin("bias", b)?
            ));
        } else if b != 0.0 {
            out.push(format!(
                "{{ to = \"{to}\", kind = \"constant\", value = {} }}",
                fin("bias", b)?
            ));
        }
    }
    Ok(out)
}

/// The default `simulation.record` list (see [`SystemOverrides::record`]).
fn default_record(n: usize, robot: bool, record: &mut Vec<String>) {
    for v in ["q_exp", "e", "e_dot", "s", "tau_k_star", "tau_m"] {
        for i in 1..=n {
            record.push(format!("{CONTROLLER}.{v}[{i}]"));
        }
    }
    for v in ["q_l", "qd_l", "enc_l", "phi", "tau_k"] {
        for i in 1..=n {
            record.push(format!("{PLANT}.{v}[{i}]"));
        }
    }
    if robot {
        for j in 1..=3 {
            record.push(format!("{PLANT}.p_ee[{j}]"));
        }
    }
}

/// A system file as kept in `models/`.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSystemFile {
    /// File name, e.g. `single-joint-tsm.system.toml`.
    pub file_name: String,
    /// The experiment's controller it runs.
    pub controller: String,
    /// The file's text.
    pub text: String,
}

/// The name of the committed system file of `controller` in experiment `experiment`:
/// `<stem>-<controller>.system.toml`, with the stem the experiment name (`single-joint` for
/// `single-joint-sine`, the name the book and the benchmark cite).
pub fn model_system_file_name(experiment: &str, controller: &str) -> String {
    let stem = MODEL_STEMS
        .iter()
        .find(|(e, _)| *e == experiment)
        .map_or(experiment, |(_, s)| *s);
    format!("{stem}-{controller}.system.toml")
}

/// The system files of `exp` as kept in `models/` (one per controller of
/// [`MODEL_CONTROLLERS`] that the experiment has): FMUs in [`MODELS_FMU_DIR`], output every
/// [`MODEL_OUTPUT_EVERY`] samples, a header naming the experiment file and the command that
/// regenerates them. Deterministic: the text depends on the experiment's content and file name
/// only, not on where it was loaded from.
pub fn model_system_files(exp: &Experiment) -> Result<Vec<ModelSystemFile>, SystemFileError> {
    let experiment_file = exp.path.file_name().map_or_else(
        || exp.file.name.clone(),
        |s| s.to_string_lossy().into_owned(),
    );
    let mut files = Vec::new();
    for controller in MODEL_CONTROLLERS {
        if !exp.file.controllers.iter().any(|c| c.name == controller) {
            continue;
        }
        let file_name = model_system_file_name(&exp.file.name, controller);
        let opts = SystemFileOptions {
            controller_fmu: format!("{MODELS_FMU_DIR}/{CONTROLLER_FMU}"),
            plant_fmu: format!("{MODELS_FMU_DIR}/{PLANT_FMU}"),
            header: vec![
                format!("GENERATED from models/{experiment_file} by"),
                format!(
                    "  cargo run --release -- experiment models/{experiment_file} --write-systems models/"
                ),
                "(do not edit by hand; tests/master_models.rs checks that this file is what the"
                    .to_string(),
                "generator writes). Run:".to_string(),
                format!(
                    "  cargo run --release -- fmu && cargo run --release -- cosim models/{file_name} --out run.csv"
                ),
            ],
            output_interval: Some(f64::from(MODEL_OUTPUT_EVERY) * exp.file.ts),
        };
        let text = system_file(exp, controller, &opts)?;
        files.push(ModelSystemFile {
            file_name,
            controller: controller.to_string(),
            text,
        });
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::{Path, PathBuf};

    fn models() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
    }

    fn load(file: &str) -> Experiment {
        Experiment::load(&models().join(file)).expect("experiment")
    }

    #[test]
    fn the_fmu_default_experiment_parses() {
        let (file, tsm) = fmu_default_experiment();
        assert_eq!(file, load("single-joint-sine.toml").file);
        assert_eq!(tsm.name, "tsm");
    }

    fn opts() -> SystemFileOptions {
        SystemFileOptions {
            controller_fmu: "../fmu/C.fmu".into(),
            plant_fmu: "../fmu/P.fmu".into(),
            header: vec!["line one\nline two".into()],
            output_interval: None,
        }
    }

    fn real(v: &toml::Value) -> f64 {
        v.as_float().unwrap_or_else(|| panic!("not a float: {v:?}"))
    }

    #[test]
    fn start_values_carry_the_experiment_exactly() {
        for (file, n) in [("single-joint-sine.toml", 1), ("robot-circle.toml", 3)] {
            let exp = load(file);
            for entry in &exp.file.controllers {
                let text = system_file(&exp, &entry.name, &opts()).expect("system file");
                let doc: toml::Table = toml::from_str(&text).expect("valid TOML");
                let conns = doc["connections"].as_array().expect("connections");
                assert_eq!(conns.len(), 3 * n);
                let c = &doc["instances"]["controller"];
                let p = &doc["instances"]["plant"];
                assert_eq!(c["fmu"].as_str(), Some("../fmu/C.fmu"));
                assert_eq!(p["fmu"].as_str(), Some("../fmu/P.fmu"));
                let cs = &c["start"];
                assert_eq!(real(&cs["Ts"]), exp.file.ts);
                assert_eq!(
                    cs["configuration"].as_integer(),
                    Some(i64::from(n == 3)),
                    "{file}"
                );
                match &entry.law {
                    OuterLawSpec::Tsm { joints, mode, .. } => {
                        let want = match mode {
                            TsmMode::PaperLiteral => 2,
                            TsmMode::ActuatorAware => 4,
                            TsmMode::Corrected => 0,
                        };
                        assert_eq!(cs["law"].as_integer(), Some(want));
                        for (j, g) in joints.iter().enumerate() {
                            assert_eq!(real(&cs[&format!("alpha[{}]", j + 1)]), g.alpha);
                            assert_eq!(real(&cs[&format!("delta[{}]", j + 1)]), g.delta);
                        }
                    }
                    OuterLawSpec::Pd { joints } | OuterLawSpec::PdPaper { joints } => {
                        let want = if matches!(entry.law, OuterLawSpec::PdPaper { .. }) {
                            3
                        } else {
                            1
                        };
                        assert_eq!(cs["law"].as_integer(), Some(want));
                        for (j, g) in joints.iter().enumerate() {
                            // Bit-exact round trip of tuned gains with many digits.
                            assert_eq!(real(&cs[&format!("kp[{}]", j + 1)]), g.kp);
                            assert_eq!(real(&cs[&format!("kd[{}]", j + 1)]), g.kd);
                        }
                    }
                }
                let q0 = exp.reference.sample(exp.file.t0).expect("reference").q;
                for j in 0..n {
                    assert_eq!(real(&p["start"][&format!("q0[{}]", j + 1)]), q0[j]);
                }
                assert_eq!(
                    real(&p["start"]["mismatch_stiffness"]),
                    exp.file.mismatch.stiffness
                );
                let sim = &doc["simulation"];
                assert_eq!(real(&sim["step"]), exp.file.ts);
                let steps = (real(&sim["stop"]) - real(&sim["start"])) / real(&sim["step"]);
                assert!((steps - exp.n_samples() as f64).abs() < 1e-6, "{steps}");
                assert!(sim.get("output_interval").is_none());
                assert_eq!(sim["algorithm"].as_str(), Some("jacobi"));
                assert!(text.starts_with("# Co-simulation of experiment"));
                assert!(text.contains("# line one\n# line two\n"));
                assert_eq!(real(&p["start"]["tau_ext[1]"]), 0.0);
            }
        }
    }

    #[test]
    fn system_file_renders_exactly_the_start_values() {
        for file in ["single-joint-sine.toml", "robot-circle.toml"] {
            let exp = load(file);
            for entry in &exp.file.controllers {
                let sv = start_values(&exp, &entry.name, &SystemOverrides::default())
                    .expect("start values");
                assert_eq!(sv.controller[0].name, "configuration");
                let text = system_file(&exp, &entry.name, &opts()).expect("system file");
                let doc: toml::Table = toml::from_str(&text).expect("valid TOML");
                for (inst, items) in [("controller", &sv.controller), ("plant", &sv.plant)] {
                    let table = doc["instances"][inst]["start"]
                        .as_table()
                        .expect("start table");
                    // Same names, in the same order (toml keeps insertion order only with
                    // preserve_order, so the order is checked on the text).
                    assert_eq!(table.len(), items.len(), "{file} {inst}");
                    let mut at = 0;
                    for st in items.iter() {
                        let v = &table[&st.name];
                        match st.value {
                            StartValue::Real(x) => assert_eq!(real(v).to_bits(), x.to_bits()),
                            StartValue::Integer(i) => {
                                assert_eq!(v.as_integer(), Some(i64::from(i)))
                            }
                            StartValue::Boolean(b) => assert_eq!(v.as_bool(), Some(b)),
                        }
                        let line = format!("\n{} = ", key(&st.name));
                        let pos = text[at..]
                            .find(&line)
                            .unwrap_or_else(|| panic!("{} out of order", st.name));
                        at += pos + line.len();
                    }
                }
            }
        }
        let exp = load("single-joint-sine.toml");
        let e = start_values(&exp, "nope", &SystemOverrides::default()).expect_err("accepted");
        assert!(matches!(e, SystemFileError::NoController { .. }), "{e}");
        let mut faulted = exp.clone();
        faulted.file.first_sample_fault = true;
        let e = start_values(&faulted, "tsm", &SystemOverrides::default()).expect_err("accepted");
        assert!(e.to_string().contains("first_sample_fault"), "{e}");
        assert_eq!(toml_value(StartValue::Boolean(true)), "true");
        assert_eq!(toml_value(StartValue::Integer(-3)), "-3");
        assert_eq!(toml_value(StartValue::Real(2.0)), "2.0");
    }

    #[test]
    fn model_files_are_named_and_deterministic() {
        let exp = load("single-joint-sine.toml");
        let files = model_system_files(&exp).expect("files");
        let names: Vec<&str> = files.iter().map(|f| f.file_name.as_str()).collect();
        assert_eq!(
            names,
            [
                "single-joint-tsm.system.toml",
                "single-joint-pd-cascade.system.toml",
                "single-joint-pd-paper.system.toml"
            ]
        );
        // Loading through another (relative, non-canonical) path gives the same text.
        let other = Experiment::load(&models().join("../models/single-joint-sine.toml"))
            .expect("experiment");
        assert_eq!(model_system_files(&other).expect("files"), files);
        let doc: toml::Table = toml::from_str(&files[0].text).expect("toml");
        assert_eq!(
            doc["instances"]["plant"]["fmu"].as_str(),
            Some("../target/fmu/NsaRobot.fmu")
        );
        assert_eq!(
            real(&doc["simulation"]["output_interval"]),
            10.0 * exp.file.ts
        );
        assert!(files[0].text.contains("--write-systems models/"));
        assert_eq!(
            model_system_file_name("robot-circle", "pd-paper"),
            "robot-circle-pd-paper.system.toml"
        );
    }

    /// The plant file's integrator reaches the plant's start values: nothing for the
    /// compiled-in RK4 (the committed files), `integrator = 1` for the event-locating RK4,
    /// `max_substep` for another RK4 substep, and a typed error for one the FMU cannot run.
    #[test]
    fn the_plant_integrator_becomes_start_values() {
        for file in ["single-joint-sine.toml", "robot-circle.toml"] {
            let exp = load(file);
            let plant = |e: &Experiment| -> toml::Table {
                let text = system_file(e, "tsm", &opts()).expect("system file");
                let doc: toml::Table = toml::from_str(&text).expect("valid TOML");
                doc["instances"]["plant"]["start"]
                    .as_table()
                    .expect("plant start")
                    .clone()
            };
            let start = plant(&exp);
            assert!(!start.contains_key(n::INTEGRATOR), "{file}");
            assert!(!start.contains_key(n::MAX_SUBSTEP), "{file}");

            let mut events = exp.clone();
            events.actual.set_integrator(Integrator::RK4_EVENTS);
            let start = plant(&events);
            assert_eq!(start[n::INTEGRATOR].as_integer(), Some(1), "{file}");
            assert!(!start.contains_key(n::MAX_SUBSTEP), "{file}");

            let mut finer = exp.clone();
            finer
                .actual
                .set_integrator(Integrator::Rk4 { max_substep: 1e-4 });
            let start = plant(&finer);
            assert_eq!(real(&start[n::MAX_SUBSTEP]), 1e-4, "{file}");
            assert!(!start.contains_key(n::INTEGRATOR), "{file}");

            let mut dopri = exp.clone();
            dopri.actual.set_integrator(Integrator::Dopri5 {
                rtol: 1e-8,
                atol: 1e-10,
                max_step: 1e-3,
            });
            let e = system_file(&dopri, "tsm", &opts()).expect_err("Dopri5 accepted");
            assert!(matches!(e, SystemFileError::Integrator { .. }), "{e}");
            assert!(e.to_string().contains("Dopri5"), "{e}");
        }
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let exp = load("single-joint-sine.toml");
        let e = system_file(&exp, "nope", &opts()).expect_err("accepted");
        assert!(matches!(e, SystemFileError::NoController { .. }));
        assert!(e.to_string().contains("nope"), "{e}");

        let mut bad = exp.clone();
        bad.file.inner.bandwidth = f64::NAN;
        let e = system_file(&bad, "tsm", &opts()).expect_err("NaN accepted");
        assert!(e.to_string().contains("controller.inner_bandwidth"), "{e}");

        // An all-zero disturbance is no disturbance: the same text as without one.
        let mut dist = exp.clone();
        dist.file.disturbance = Some(crate::Disturbance {
            bias: vec![0.0],
            amplitude: vec![0.0],
            frequency_hz: vec![1.0],
        });
        let plain = system_file(&exp, "tsm", &opts()).expect("plain");
        assert_eq!(system_file(&dist, "tsm", &opts()).expect("zero"), plain);
        assert!(!plain.contains("sources"));

        let o = SystemFileOptions {
            output_interval: Some(0.0),
            ..opts()
        };
        let e = system_file(&exp, "tsm", &o).expect_err("zero interval accepted");
        assert!(matches!(e, SystemFileError::OutputInterval { .. }));
    }

    #[test]
    fn a_disturbance_becomes_master_sources() {
        let mut exp = load("robot-circle.toml");
        exp.file.disturbance = Some(crate::Disturbance {
            bias: vec![0.1, 0.0, -2.5],
            amplitude: vec![0.05, 0.0, 0.0],
            frequency_hz: vec![0.5, 3.0, 0.0],
        });
        let text = system_file(&exp, "tsm", &opts()).expect("system file");
        let doc: toml::Table = toml::from_str(&text).expect("valid TOML");
        let src = doc["sources"].as_array().expect("sources");
        // Joint 2 has neither bias nor amplitude: no source.
        assert_eq!(src.len(), 2, "{text}");
        assert_eq!(src[0]["to"].as_str(), Some("plant.tau_ext[1]"));
        assert_eq!(src[0]["kind"].as_str(), Some("sine"));
        assert_eq!(real(&src[0]["amplitude"]), 0.05);
        assert_eq!(real(&src[0]["frequency_hz"]), 0.5);
        assert_eq!(real(&src[0]["phase"]), 0.0);
        assert_eq!(real(&src[0]["offset"]), 0.1);
        assert_eq!(src[1]["to"].as_str(), Some("plant.tau_ext[3]"));
        assert_eq!(src[1]["kind"].as_str(), Some("constant"));
        assert_eq!(real(&src[1]["value"]), -2.5);
        assert!(text.contains("\"tau_ext[1]\" = 0.0  # initial value only"));
        assert!(text.contains("\"tau_ext[2]\" = 0.0  # no disturbance"));
        // The rest of the file is what the undisturbed experiment gives.
        let mut plain_exp = exp.clone();
        plain_exp.file.disturbance = None;
        let plain = system_file(&plain_exp, "tsm", &opts()).expect("plain");
        let start = text
            .find("\n# The experiment's disturbance")
            .expect("sources block");
        let end = start + text[start..].find("]\n").expect("end of sources") + 2;
        let rest = format!("{}{}", &text[..start], &text[end..]).replace(
            "initial value only: the source below drives it from t0 on",
            "no disturbance in the experiment",
        );
        assert_eq!(rest, plain);
    }

    #[test]
    fn floats_round_trip() {
        for x in [0.1, 1.0, 1e-3, 12.0, -0.5, 1.0 / 3.0, 1e-7, 1e21, -0.0] {
            let s = num(x).expect("finite");
            let back: f64 = s.parse().expect("parse");
            assert_eq!(back.to_bits(), x.to_bits(), "{s}");
            let doc: toml::Table = toml::from_str(&format!("x = {s}")).expect("TOML float");
            assert_eq!(doc["x"].as_float().map(f64::to_bits), Some(x.to_bits()));
        }
        assert_eq!(num(f64::INFINITY), None);
        assert_eq!(num(f64::NAN), None);
        assert_eq!(key("Ts"), "Ts");
        assert_eq!(key("alpha[1]"), "\"alpha[1]\"");
    }

    #[test]
    fn default_overrides_write_what_system_file_writes() {
        for file in ["single-joint-sine.toml", "robot-circle.toml"] {
            let exp = load(file);
            for entry in &exp.file.controllers {
                let plain = system_file(&exp, &entry.name, &opts()).expect("system file");
                let with =
                    system_file_with(&exp, &entry.name, &opts(), &SystemOverrides::default())
                        .expect("system file");
                assert_eq!(plain, with, "{file} {}", entry.name);
                // Overrides equal to the experiment's own values change only the q0 comment.
                let q0 = exp.reference.sample(exp.file.t0).expect("reference").q;
                let same = SystemOverrides {
                    law: Some(entry.law.clone()),
                    q0: Some(q0[..exp.n_joints()].to_vec()),
                    duration: Some(exp.file.duration),
                    record: None,
                };
                let t = system_file_with(&exp, &entry.name, &opts(), &same).expect("file");
                assert_eq!(
                    t.replace(
                        "set for this run, not the reference at t0",
                        "reference at t0"
                    ),
                    plain
                );
            }
        }
    }

    #[test]
    fn overrides_reach_the_file() {
        let exp = load("single-joint-sine.toml");
        let OuterLawSpec::Tsm { joints, mode, .. } = exp
            .file
            .controllers
            .iter()
            .find(|c| c.name == "tsm")
            .expect("tsm")
            .law
            .clone()
        else {
            panic!("tsm is not a TSM law");
        };
        let mut g = joints[0];
        g.alpha *= 2.0;
        let reaching = ReachingLaw::Power;
        let over = SystemOverrides {
            law: Some(OuterLawSpec::Tsm {
                joints: vec![g],
                mode,
                reaching,
            }),
            q0: Some(vec![-0.1]),
            duration: Some(3.0),
            record: Some(vec!["controller.s[1]".into(), "plant.q_l[1]".into()]),
        };
        let text = system_file_with(&exp, "tsm", &opts(), &over).expect("file");
        let doc: toml::Table = toml::from_str(&text).expect("toml");
        let cs = &doc["instances"]["controller"]["start"];
        assert_eq!(cs["reaching"].as_integer(), Some(1));
        assert_eq!(real(&cs["alpha[1]"]), g.alpha);
        assert_eq!(real(&doc["instances"]["plant"]["start"]["q0[1]"]), -0.1);
        let sim = &doc["simulation"];
        assert_eq!(
            real(&sim["stop"]),
            exp.file.t0 + (3.0 / exp.file.ts).round() * exp.file.ts
        );
        let rec: Vec<&str> = sim["record"]
            .as_array()
            .expect("record")
            .iter()
            .filter_map(toml::Value::as_str)
            .collect();
        assert_eq!(rec, ["controller.s[1]", "plant.q_l[1]"]);
    }

    #[test]
    fn bad_overrides_are_typed_errors() {
        let exp = load("single-joint-sine.toml");
        let run = |o: SystemOverrides| system_file_with(&exp, "tsm", &opts(), &o);
        // A law for the wrong number of joints.
        let robot = load("robot-circle.toml");
        let law = robot.file.controllers[0].law.clone();
        let e = run(SystemOverrides {
            law: Some(law),
            ..Default::default()
        })
        .expect_err("3-joint law accepted for 1 joint");
        assert!(matches!(e, SystemFileError::Law { .. }), "{e}");
        let e = run(SystemOverrides {
            q0: Some(vec![0.0, 0.0]),
            ..Default::default()
        })
        .expect_err("2 values accepted");
        assert!(matches!(e, SystemFileError::InitialPosition { got: 2, .. }));
        let e = run(SystemOverrides {
            q0: Some(vec![f64::NAN]),
            ..Default::default()
        })
        .expect_err("NaN q0 accepted");
        assert!(e.to_string().contains("plant.q0[1]"), "{e}");
        for d in [0.0, -1.0, f64::INFINITY, f64::NAN, 0.2 * exp.file.ts] {
            let e = run(SystemOverrides {
                duration: Some(d),
                ..Default::default()
            })
            .expect_err("bad duration accepted");
            assert!(matches!(e, SystemFileError::Duration { .. }), "{d}: {e}");
        }
        for r in [vec![], vec!["plant.q\"l".to_string()], vec![String::new()]] {
            let e = run(SystemOverrides {
                record: Some(r.clone()),
                ..Default::default()
            })
            .expect_err("bad record accepted");
            assert!(matches!(e, SystemFileError::Record { .. }), "{r:?}: {e}");
        }
    }
}
