//! Checks a system against the FMUs' model descriptions before anything runs, and resolves
//! every name to a value reference. Only `modelDescription.xml` is read here (no binary is
//! loaded). Every error names the system file, the instance and the variable.

// The errors carry the names a user needs (file, instance, variable); they are on the cold path.
#![allow(clippy::result_large_err)]

use crate::system::{
    split_connection, split_ref, Algorithm, Settings, Signal, SourceSpec, StartValue, SystemSpec,
};
use nsa_fmi2::description::{BaseType, Causality, ModelDescription, Variability};
use nsa_fmi2::import::{DescribedFmu, ImportError};
use std::path::PathBuf;
use std::sync::Arc;

/// A resolved `instance.variable`.
#[derive(Debug, Clone, PartialEq)]
pub struct VarRef {
    /// Index into [`CheckedSystem::instances`].
    pub instance: usize,
    /// 0-based index into the instance's ModelVariables.
    pub var_index: usize,
    pub vr: u32,
    pub base: BaseType,
    /// The C type its value is read and written with: [`BaseType::c_type`] for an FMI 2.0
    /// FMU, [`BaseType::c_type3`] for an FMI 3.0 one (whose Enumerations travel as Int64).
    pub ctype: BaseType,
    /// `instance.variable`.
    pub name: String,
}

/// A checked connection `from -> to` (output to input).
#[derive(Debug, Clone, PartialEq)]
pub struct Connection {
    pub from: VarRef,
    pub to: VarRef,
}

/// A checked source: a signal of time driving a Real input (see `system`, "Sources").
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedSource {
    pub to: VarRef,
    pub signal: Signal,
}

/// A start value converted to its variable's C type ([`VarRef::ctype`]).
#[derive(Debug, Clone, PartialEq)]
pub enum TypedValue {
    Real(f64),
    /// FMI 2.0's Integer and Enumeration, FMI 3.0's Int32.
    Integer(i32),
    Boolean(bool),
    String(String),
    /// FMI 3.0's Float32.
    Float32(f32),
    /// FMI 3.0's other integer types (the C type, an Enumeration's being Int64), in range.
    Int(BaseType, i128),
    /// FMI 3.0's Binary.
    Binary(Vec<u8>),
}

/// One instance with its description and typed start values.
#[derive(Debug, Clone)]
pub struct CheckedInstance {
    pub name: String,
    pub fmu: PathBuf,
    /// Parsed once per FMU file and shared by its instances (and by the load).
    pub description: Arc<ModelDescription>,
    /// The description as read, for [`nsa_fmi2::import::Fmu::open_described`].
    pub described: DescribedFmu,
    /// (var index, value).
    pub starts: Vec<(usize, TypedValue)>,
}

/// A system ready to run.
#[derive(Debug, Clone)]
pub struct CheckedSystem {
    pub file: PathBuf,
    pub instances: Vec<CheckedInstance>,
    pub connections: Vec<Connection>,
    /// Time-varying inputs, in file order.
    pub sources: Vec<CheckedSource>,
    pub settings: Settings,
    pub recorded: Vec<VarRef>,
    /// Non-fatal findings (unit mismatches, unconnected inputs, ...), each naming file,
    /// instance and variable.
    pub warnings: Vec<String>,
}

/// Why a system cannot run.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    #[error("{file}: instance '{instance}': {cause}")]
    Fmu {
        file: PathBuf,
        instance: String,
        cause: Box<ImportError>,
    },
    #[error("{file}: instance '{instance}' ({fmu}) does not support FMI 2.0 co-simulation")]
    NotCoSimulation {
        file: PathBuf,
        instance: String,
        fmu: PathBuf,
    },
    #[error("{file}: {context}: '{text}' is not of the form {expected}")]
    Syntax {
        file: PathBuf,
        context: String,
        text: String,
        expected: &'static str,
    },
    #[error("{file}: {context}: no instance named '{instance}'")]
    UnknownInstance {
        file: PathBuf,
        instance: String,
        context: String,
    },
    #[error("{file}: {context}: instance '{instance}' has no variable '{variable}'")]
    UnknownVariable {
        file: PathBuf,
        instance: String,
        variable: String,
        context: String,
    },
    #[error(
        "{file}: {context}: {instance}.{variable} has causality '{found}', expected {expected}"
    )]
    Causality {
        file: PathBuf,
        instance: String,
        variable: String,
        found: &'static str,
        expected: &'static str,
        context: String,
    },
    #[error("{file}: connection {from} -> {to}: type mismatch ({from_type} -> {to_type})")]
    TypeMismatch {
        file: PathBuf,
        from: String,
        to: String,
        from_type: &'static str,
        to_type: &'static str,
    },
    #[error("{file}: input {instance}.{variable} has two sources: {first} and {second}")]
    MultipleSources {
        file: PathBuf,
        instance: String,
        variable: String,
        first: String,
        second: String,
    },
    #[error("{file}: source {index} ({kind}) -> {instance}.{variable}: {message}")]
    Source {
        file: PathBuf,
        /// 1-based position in `sources`.
        index: usize,
        kind: &'static str,
        instance: String,
        variable: String,
        message: String,
    },
    #[error("{file}: start value {instance}.{variable} = {value}: {message}")]
    StartValue {
        file: PathBuf,
        instance: String,
        variable: String,
        value: String,
        message: String,
    },
    #[error("{file}: {}: {message}", settings_section(file))]
    Settings { file: PathBuf, message: String },
    #[error("{file}: instance name '{instance}' must be non-empty and contain no '.'")]
    InstanceName { file: PathBuf, instance: String },
}

/// Where a system's simulation settings are written, in the vocabulary of its file.
fn settings_section(file: &std::path::Path) -> &'static str {
    match file.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("ssp") || e.eq_ignore_ascii_case("ssd") => {
            "the simulation settings (ssd:DefaultExperiment and its annotations)"
        }
        _ => "[simulation]",
    }
}

struct Ctx<'a> {
    file: PathBuf,
    names: Vec<String>,
    descs: Vec<&'a ModelDescription>,
}

impl Ctx<'_> {
    fn resolve(&self, text: &str, context: &str) -> Result<VarRef, CheckError> {
        let (inst, var) = split_ref(text).ok_or_else(|| CheckError::Syntax {
            file: self.file.clone(),
            context: context.to_string(),
            text: text.to_string(),
            expected: "instance.variable",
        })?;
        let i = self.names.iter().position(|n| n == inst).ok_or_else(|| {
            CheckError::UnknownInstance {
                file: self.file.clone(),
                instance: inst.to_string(),
                context: context.to_string(),
            }
        })?;
        let md = self.descs[i];
        let idx = md
            .model_variables
            .iter()
            .position(|v| v.name == var)
            .ok_or_else(|| CheckError::UnknownVariable {
                file: self.file.clone(),
                instance: inst.to_string(),
                variable: var.to_string(),
                context: context.to_string(),
            })?;
        Ok(self.var_ref(i, idx))
    }

    /// The reference to variable `idx` (0-based) of instance `i`.
    fn var_ref(&self, i: usize, idx: usize) -> VarRef {
        let md = self.descs[i];
        let v = &md.model_variables[idx];
        let base = v.kind.base_type();
        VarRef {
            instance: i,
            var_index: idx,
            vr: v.value_reference,
            base,
            ctype: base.c_type_in(md.fmi_version.starts_with("3.")),
            name: format!("{}.{}", self.names[i], v.name),
        }
    }

    fn var(&self, r: &VarRef) -> &nsa_fmi2::description::ScalarVariable {
        &self.descs[r.instance].model_variables[r.var_index]
    }

    fn causality_error(&self, r: &VarRef, expected: &'static str, context: &str) -> CheckError {
        CheckError::Causality {
            file: self.file.clone(),
            instance: self.names[r.instance].clone(),
            variable: self.var(r).name.clone(),
            found: self.var(r).causality.as_str(),
            expected,
            context: context.to_string(),
        }
    }
}

/// `v` as a value of the C type `ctype` (of a variable of base type `base`). An integer type's
/// value must be in its range; a UInt64 above the range of a TOML integer is written as a
/// string of digits, a Binary as a string of hex digits (as FMI 3.0's `<Start>` writes it).
fn typed(base: BaseType, ctype: BaseType, v: &StartValue) -> Result<TypedValue, String> {
    let int = |i: i128| -> Result<TypedValue, String> {
        let (lo, hi) = ctype.int_range().unwrap_or((0, -1));
        if !(lo..=hi).contains(&i) {
            return Err(format!(
                "{i} is outside the range of {} ({lo}..={hi})",
                base.as_str()
            ));
        }
        Ok(match ctype {
            BaseType::Integer => TypedValue::Integer(i as i32),
            t => TypedValue::Int(t, i),
        })
    };
    Ok(match (ctype, v) {
        (BaseType::Real, StartValue::Float(x)) => TypedValue::Real(*x),
        (BaseType::Real, StartValue::Int(i)) => TypedValue::Real(*i as f64),
        (BaseType::Float32, StartValue::Float(x)) => float32(*x)?,
        (BaseType::Float32, StartValue::Int(i)) => float32(*i as f64)?,
        (t, StartValue::Int(i)) if t.int_range().is_some() => int(*i as i128)?,
        (t, StartValue::Str(s)) if t.int_range().is_some() && !s.is_empty() => {
            match s.trim().parse::<i128>() {
                Ok(i) => int(i)?,
                Err(_) => {
                    return Err(format!(
                        "a {} variable cannot take the value {v}",
                        base.as_str()
                    ))
                }
            }
        }
        (BaseType::Boolean, StartValue::Bool(b)) => TypedValue::Boolean(*b),
        (BaseType::Boolean, StartValue::Int(i)) if *i == 0 || *i == 1 => {
            TypedValue::Boolean(*i == 1)
        }
        (BaseType::String, StartValue::Str(s)) => TypedValue::String(s.clone()),
        (BaseType::Binary, StartValue::Str(s)) => TypedValue::Binary(hex(s)?),
        (_, v) => {
            return Err(format!(
                "a {} variable cannot take the value {v}",
                base.as_str()
            ))
        }
    })
}

/// A Float32 start value: the nearest 32-bit float (as FMI 3.0's XML start does), refused
/// when it overflows.
fn float32(x: f64) -> Result<TypedValue, String> {
    let f = x as f32;
    if x.is_finite() && !f.is_finite() {
        return Err(format!("{x:?} is outside the range of Float32"));
    }
    Ok(TypedValue::Float32(f))
}

/// A Binary start value written as hex digits (two per byte).
fn hex(s: &str) -> Result<Vec<u8>, String> {
    let t = s.trim();
    if !t.len().is_multiple_of(2) || !t.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(format!(
            "a Binary value is written as an even number of hex digits, not {s:?}"
        ));
    }
    Ok((0..t.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&t[i..i + 2], 16).unwrap_or(0))
        .collect())
}

/// The most macro steps a system file may ask for, `(stop - start) / step` (and the same for
/// an adaptive run's `min_step`): a larger count (a `step` of 1e-300, say) would never finish,
/// so the check refuses it, naming the file and the setting.
pub const MAX_MACRO_STEPS: f64 = 1e9;

/// Reads every FMU's model description and checks the system, its
/// [`SystemSpec::start_overrides`] (the command line's `--set`, which win over the file)
/// included.
///
/// The steps, in the order their errors are reported: `describe_instances` (names and model
/// descriptions), `check_settings`, `check_connections`, `check_sources`, `check_starts`,
/// then the warnings of `unconnected_inputs` and the list of `recorded_variables`.
pub fn check(spec: &SystemSpec) -> Result<CheckedSystem, CheckError> {
    let file = spec.source.clone();
    let (names, descs_owned) = describe_instances(spec)?;
    let ctx = Ctx {
        file: file.clone(),
        names: names.clone(),
        descs: descs_owned.iter().map(|(_, d)| &*d.description).collect(),
    };
    let mut warnings = Vec::new();
    check_settings(&file, &spec.simulation)?;
    let connections = check_connections(&ctx, &spec.connections, &mut warnings)?;
    let sources = check_sources(&ctx, &spec.sources, &connections)?;
    let all_starts = check_starts(&ctx, spec)?;
    warnings.extend(unconnected_inputs(
        &ctx,
        &connections,
        &sources,
        &all_starts,
    ));
    let recorded = recorded_variables(&ctx, spec.simulation.record.as_deref())?;

    let instances = descs_owned
        .into_iter()
        .zip(names.into_iter().zip(all_starts))
        .map(|((fmu, described), (name, starts))| CheckedInstance {
            name,
            fmu,
            description: described.description.clone(),
            described,
            starts,
        })
        .collect();
    Ok(CheckedSystem {
        file,
        instances,
        connections,
        sources,
        settings: spec.simulation.clone(),
        recorded,
        warnings,
    })
}

/// An instance's FMU file and its description.
type FmuOfInstance = (PathBuf, DescribedFmu);

/// The instances' names (non-empty, without '.') and their FMUs' model descriptions, read
/// once per FMU file however many instances it has; each must support Co-Simulation.
fn describe_instances(spec: &SystemSpec) -> Result<(Vec<String>, Vec<FmuOfInstance>), CheckError> {
    let file = &spec.source;
    let mut descs_owned: Vec<FmuOfInstance> = Vec::new();
    let mut names = Vec::new();
    for (name, inst) in &spec.instances {
        if name.is_empty() || name.contains('.') {
            return Err(CheckError::InstanceName {
                file: file.clone(),
                instance: name.clone(),
            });
        }
        let fmu = spec.fmu_path(inst);
        let described = match descs_owned.iter().find(|(p, _)| *p == fmu) {
            Some((_, d)) => DescribedFmu::clone(d),
            None => nsa_fmi2::import::read_described(&fmu).map_err(|e| CheckError::Fmu {
                file: file.clone(),
                instance: name.clone(),
                cause: Box::new(e),
            })?,
        };
        if described.description.co_simulation.is_none() {
            return Err(CheckError::NotCoSimulation {
                file: file.clone(),
                instance: name.clone(),
                fmu,
            });
        }
        names.push(name.clone());
        descs_owned.push((fmu, described));
    }
    Ok((names, descs_owned))
}

/// The simulation settings: a positive step, start < stop (finite), at most
/// [`MAX_MACRO_STEPS`] steps (also for `min_step`), an output interval that is a whole
/// multiple of a fixed step, positive tolerances.
fn check_settings(file: &std::path::Path, s: &Settings) -> Result<(), CheckError> {
    let settings_err = |m: String| CheckError::Settings {
        file: file.to_path_buf(),
        message: m,
    };
    if !(s.step > 0.0 && s.step.is_finite()) {
        return Err(settings_err(format!("step = {} must be > 0", s.step)));
    }
    if s.stop.partial_cmp(&s.start) != Some(std::cmp::Ordering::Greater)
        || !s.start.is_finite()
        || !s.stop.is_finite()
    {
        return Err(settings_err(format!(
            "stop = {} must be greater than start = {}",
            s.stop, s.start
        )));
    }
    let steps = (s.stop - s.start) / s.step;
    if steps.is_nan() || steps > MAX_MACRO_STEPS {
        return Err(settings_err(format!(
            "step = {:e} gives (stop - start) / step = {steps:e} macro steps, more than the limit of {MAX_MACRO_STEPS:e}: use a larger step or a shorter run",
            s.step
        )));
    }
    if let Some(h_min) = s.min_step {
        let n = (s.stop - s.start) / h_min;
        if h_min.is_nan() || h_min <= 0.0 || n.is_nan() || n > MAX_MACRO_STEPS {
            return Err(settings_err(format!(
                "min_step = {h_min:e} must be > 0 and allow at most {MAX_MACRO_STEPS:e} steps from start to stop"
            )));
        }
    }
    if let Some(oi) = s.output_interval {
        if oi.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(settings_err(format!("output_interval = {oi} must be > 0")));
        }
        if s.algorithm != Algorithm::Adaptive {
            let m = oi / s.step;
            if m < 1.0 - 1e-9 || (m - m.round()).abs() > 1e-9 * m.max(1.0) {
                return Err(settings_err(format!(
                    "output_interval = {oi} must be a whole multiple of step = {}",
                    s.step
                )));
            }
        }
    }
    if !(s.rtol > 0.0 && s.atol > 0.0) {
        return Err(settings_err("rtol and atol must be > 0".into()));
    }
    Ok(())
}

/// Each connection `instance.output -> instance.input`: an output feeding an input of the same
/// C-level type, at most one source per input; differing units give a warning.
fn check_connections(
    ctx: &Ctx<'_>,
    texts: &[String],
    warnings: &mut Vec<String>,
) -> Result<Vec<Connection>, CheckError> {
    let file = &ctx.file;
    let fname = file.display().to_string();
    let mut connections: Vec<Connection> = Vec::new();
    for text in texts {
        let context = format!("connection '{text}'");
        let (a, b) = split_connection(text).ok_or_else(|| CheckError::Syntax {
            file: file.clone(),
            context: "connections".into(),
            text: text.clone(),
            expected: "instance.output -> instance.input",
        })?;
        let from = ctx.resolve(a, &context)?;
        let to = ctx.resolve(b, &context)?;
        if ctx.var(&from).causality != Causality::Output {
            return Err(ctx.causality_error(&from, "'output' (a connection's source)", &context));
        }
        if ctx.var(&to).causality != Causality::Input {
            return Err(ctx.causality_error(&to, "'input' (a connection's target)", &context));
        }
        // FMI 2.0 matches C types (an Enumeration feeds an Integer), FMI 3.0 types by name
        // (Float32 feeds Float32 only); c_type does both, as FMI 3.0's own types are theirs.
        if from.base.c_type() != to.base.c_type() {
            return Err(CheckError::TypeMismatch {
                file: file.clone(),
                from: from.name.clone(),
                to: to.name.clone(),
                from_type: from.base.as_str(),
                to_type: to.base.as_str(),
            });
        }
        if let Some(prev) = connections.iter().find(|c| c.to == to) {
            return Err(CheckError::MultipleSources {
                file: file.clone(),
                instance: ctx.names[to.instance].clone(),
                variable: ctx.var(&to).name.clone(),
                first: prev.from.name.clone(),
                second: from.name.clone(),
            });
        }
        let (fu, tu) = (
            ctx.descs[from.instance].unit_of(ctx.var(&from)),
            ctx.descs[to.instance].unit_of(ctx.var(&to)),
        );
        if let (Some(fu), Some(tu)) = (&fu, &tu) {
            if fu != tu {
                warnings.push(format!(
                    "{fname}: connection {} -> {}: unit '{fu}' feeds unit '{tu}' (no conversion is applied)",
                    from.name, to.name
                ));
            }
        }
        connections.push(Connection { from, to });
    }
    Ok(connections)
}

/// Sources: each drives a Real input that no connection and no other source feeds, with a
/// valid signal.
fn check_sources(
    ctx: &Ctx<'_>,
    specs: &[SourceSpec],
    connections: &[Connection],
) -> Result<Vec<CheckedSource>, CheckError> {
    let file = &ctx.file;
    let names = &ctx.names;
    let mut sources: Vec<CheckedSource> = Vec::new();
    for (k, src) in specs.iter().enumerate() {
        let kind = src.signal.kind();
        let context = format!("source {} ({kind}) -> '{}'", k + 1, src.to);
        let to = ctx.resolve(&src.to, &context)?;
        let var = ctx.var(&to);
        let source_err = |message: String| CheckError::Source {
            file: file.clone(),
            index: k + 1,
            kind,
            instance: names[to.instance].clone(),
            variable: var.name.clone(),
            message,
        };
        if var.causality != Causality::Input {
            return Err(ctx.causality_error(&to, "'input' (a source's target)", &context));
        }
        if to.base.c_type() != BaseType::Real {
            return Err(source_err(format!(
                "the target is of type {}, a source drives Real inputs only",
                to.base.as_str()
            )));
        }
        src.signal.validate().map_err(source_err)?;
        let this = format!("source {} ({kind})", k + 1);
        if let Some(c) = connections.iter().find(|c| c.to == to) {
            return Err(CheckError::MultipleSources {
                file: file.clone(),
                instance: names[to.instance].clone(),
                variable: var.name.clone(),
                first: format!("connection from {}", c.from.name),
                second: this,
            });
        }
        if let Some(j) = sources.iter().position(|s| s.to == to) {
            return Err(CheckError::MultipleSources {
                file: file.clone(),
                instance: names[to.instance].clone(),
                variable: var.name.clone(),
                first: format!("source {} ({})", j + 1, sources[j].signal.kind()),
                second: this,
            });
        }
        sources.push(CheckedSource {
            to,
            signal: src.signal.clone(),
        });
    }
    Ok(sources)
}

/// The start values per instance, (var index, typed value): the file's, then the
/// command-line overrides (a later value for the same variable replaces an earlier one). Only
/// non-constant parameters and inputs can be set.
fn check_starts(
    ctx: &Ctx<'_>,
    spec: &SystemSpec,
) -> Result<Vec<Vec<(usize, TypedValue)>>, CheckError> {
    let mut all_starts: Vec<Vec<(usize, TypedValue)>> = vec![Vec::new(); ctx.names.len()];
    let mut given: Vec<(String, StartValue, String)> = Vec::new();
    // Where a start value was written, in the vocabulary of the file it came from.
    let from_ssp = spec
        .source
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ssp") || e.eq_ignore_ascii_case("ssd"));
    for (name, inst) in &spec.instances {
        for (var, v) in inst.start.iter() {
            given.push((
                format!("{name}.{var}"),
                v.clone(),
                if from_ssp {
                    format!("the ssv:ParameterSet of component '{name}'")
                } else {
                    format!("[instances.{name}.start]")
                },
            ));
        }
    }
    for (r, v) in &spec.start_overrides {
        given.push((r.clone(), v.clone(), format!("--set {r}")));
    }
    for (text, value, context) in &given {
        let r = ctx.resolve(text, context)?;
        let var = ctx.var(&r);
        let start_err = |m: String| CheckError::StartValue {
            file: ctx.file.clone(),
            instance: ctx.names[r.instance].clone(),
            variable: var.name.clone(),
            value: value.to_string(),
            message: m,
        };
        let settable = matches!(var.causality, Causality::Parameter | Causality::Input)
            && var.variability != Variability::Constant;
        if !settable {
            return Err(start_err(format!(
                "only parameters and inputs can be given a value, this is '{}' ({})",
                var.causality.as_str(),
                var.variability.as_str()
            )));
        }
        let tv = typed(r.base, r.ctype, value).map_err(start_err)?;
        let list = &mut all_starts[r.instance];
        list.retain(|(i, _)| *i != r.var_index);
        list.push((r.var_index, tv));
    }
    Ok(all_starts)
}

/// One warning per instance whose inputs have neither a connection, a source nor a start
/// value in the system (the FMU's own start values are used).
fn unconnected_inputs(
    ctx: &Ctx<'_>,
    connections: &[Connection],
    sources: &[CheckedSource],
    all_starts: &[Vec<(usize, TypedValue)>],
) -> Vec<String> {
    let fname = ctx.file.display().to_string();
    let mut warnings = Vec::new();
    for (i, md) in ctx.descs.iter().enumerate() {
        let loose: Vec<&str> = md
            .model_variables
            .iter()
            .enumerate()
            .filter(|(vi, v)| {
                v.causality == Causality::Input
                    && !connections
                        .iter()
                        .any(|c| c.to.instance == i && c.to.var_index == *vi)
                    && !all_starts[i].iter().any(|(x, _)| x == vi)
                    && !sources
                        .iter()
                        .any(|s| s.to.instance == i && s.to.var_index == *vi)
            })
            .map(|(_, v)| v.name.as_str())
            .collect();
        if !loose.is_empty() {
            warnings.push(format!(
                "{fname}: instance '{}': input{} {} not connected and without a start value in the system; the FMU's own start value{} used",
                ctx.names[i],
                if loose.len() > 1 { "s" } else { "" },
                loose.join(", "),
                if loose.len() > 1 { "s are" } else { " is" }
            ));
        }
    }
    warnings
}

/// The recorded variables: the `record` list as written (numbers only), else every output
/// of every instance that is a number (no String, no Binary), an FMI 3.0 `<Alias>` (a
/// variable with the value reference and type of one listed before it) left out.
fn recorded_variables(ctx: &Ctx<'_>, record: Option<&[String]>) -> Result<Vec<VarRef>, CheckError> {
    let number = |b: BaseType| !matches!(b, BaseType::String | BaseType::Binary);
    let mut out = Vec::new();
    match record {
        Some(list) => {
            for text in list {
                let r = ctx.resolve(text, "[simulation] record")?;
                if !number(r.base) {
                    return Err(CheckError::Settings {
                        file: ctx.file.clone(),
                        message: format!(
                            "record: {text} is a {} (only numbers are recorded)",
                            r.base.as_str()
                        ),
                    });
                }
                out.push(r);
            }
        }
        None => {
            for (i, md) in ctx.descs.iter().enumerate() {
                let fmi3 = md.fmi_version.starts_with("3.");
                let mut seen = std::collections::HashSet::new();
                for (vi, v) in md.model_variables.iter().enumerate() {
                    let base = v.kind.base_type();
                    let alias = fmi3 && !seen.insert((v.value_reference, base));
                    if v.causality == Causality::Output && number(base) && !alias {
                        out.push(ctx.var_ref(i, vi));
                    }
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn start_values_of_fmi3_types_are_typed_and_range_checked() {
        use BaseType as B;
        let t = |base: B, v: StartValue| typed(base, base.c_type3(), &v);
        assert_eq!(
            t(B::UInt64, StartValue::Str("18446744073709551615".into())),
            Ok(TypedValue::Int(B::UInt64, u64::MAX as i128))
        );
        assert_eq!(
            t(B::Int8, StartValue::Int(-128)),
            Ok(TypedValue::Int(B::Int8, -128))
        );
        let e = t(B::UInt8, StartValue::Int(256)).expect_err("out of range");
        assert!(e.contains("256 is outside the range of UInt8"), "{e}");
        // An FMI 3.0 Enumeration travels as Int64, an FMI 2.0 one as Integer.
        assert_eq!(
            t(B::Enumeration, StartValue::Int(2)),
            Ok(TypedValue::Int(B::Int64, 2))
        );
        assert_eq!(
            typed(B::Enumeration, B::Enumeration.c_type(), &StartValue::Int(2)),
            Ok(TypedValue::Integer(2))
        );
        assert_eq!(
            t(B::Float32, StartValue::Float(0.1)),
            Ok(TypedValue::Float32(0.1f32))
        );
        assert!(t(B::Float32, StartValue::Float(1e300)).is_err());
        assert_eq!(
            t(B::Binary, StartValue::Str("00fF".into())),
            Ok(TypedValue::Binary(vec![0, 255]))
        );
        assert!(t(B::Binary, StartValue::Str("abc".into())).is_err());
        assert!(t(B::Int16, StartValue::Str("many".into())).is_err());
    }
}
