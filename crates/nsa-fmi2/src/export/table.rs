//! The variable table: one table per FMU produces both its `modelDescription.xml` (through
//! [`crate::description`] and [`crate::xml_write`]) and its value-reference dispatch, so the
//! two can never disagree.
//!
//! Value references are the positions in the table (0, 1, 2, ...), unique across all base
//! types. Start values in the XML are read from the model's `Default` value through the same
//! getter that `fmi2GetXXX` uses, so the XML start values are exactly what a fresh instance
//! holds.

use std::collections::{BTreeSet, HashMap};
use std::ffi::CString;

use sha2::{Digest, Sha256};

use crate::description::{
    BaseType, Causality, CoSimulation, DefaultExperiment, Initial, ModelDescription,
    ModelStructure, ScalarVariable, Unit, Unknown, Variability, VariableType,
};
use crate::export::log::declared_categories;
use crate::export::units::base_unit_of;
use crate::xml_write::{write_model_description, XmlWriteError};

/// The value returned by a setter that rejects a value (the message names the reason).
pub type SetResult = Result<(), String>;

/// How the layer reads and writes one variable of a model `M`.
pub enum Accessor<M> {
    Real {
        get: fn(&M) -> f64,
        set: Option<fn(&mut M, f64) -> SetResult>,
    },
    Integer {
        get: fn(&M) -> i32,
        set: Option<fn(&mut M, i32) -> SetResult>,
    },
    Boolean {
        get: fn(&M) -> bool,
        set: Option<fn(&mut M, bool) -> SetResult>,
    },
}

impl<M> Accessor<M> {
    pub fn base_type(&self) -> BaseType {
        match self {
            Self::Real { .. } => BaseType::Real,
            Self::Integer { .. } => BaseType::Integer,
            Self::Boolean { .. } => BaseType::Boolean,
        }
    }
    pub fn is_settable(&self) -> bool {
        match self {
            Self::Real { set, .. } => set.is_some(),
            Self::Integer { set, .. } => set.is_some(),
            Self::Boolean { set, .. } => set.is_some(),
        }
    }
}

/// A scalar type the table can hold: `f64` (Real), `i32` (Integer), `bool` (Boolean).
pub trait Scalar: Copy + 'static {
    const BASE: BaseType;
    fn accessor<M>(get: fn(&M) -> Self, set: Option<fn(&mut M, Self) -> SetResult>) -> Accessor<M>;
    fn to_f64(self) -> f64;
}

impl Scalar for f64 {
    const BASE: BaseType = BaseType::Real;
    fn accessor<M>(get: fn(&M) -> f64, set: Option<fn(&mut M, f64) -> SetResult>) -> Accessor<M> {
        Accessor::Real { get, set }
    }
    fn to_f64(self) -> f64 {
        self
    }
}
impl Scalar for i32 {
    const BASE: BaseType = BaseType::Integer;
    fn accessor<M>(get: fn(&M) -> i32, set: Option<fn(&mut M, i32) -> SetResult>) -> Accessor<M> {
        Accessor::Integer { get, set }
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}
impl Scalar for bool {
    const BASE: BaseType = BaseType::Boolean;
    fn accessor<M>(get: fn(&M) -> bool, set: Option<fn(&mut M, bool) -> SetResult>) -> Accessor<M> {
        Accessor::Boolean { get, set }
    }
    fn to_f64(self) -> f64 {
        if self {
            1.0
        } else {
            0.0
        }
    }
}

/// One variable of the table, with its value reference.
pub struct Variable<M> {
    pub name: String,
    pub value_reference: u32,
    pub description: String,
    pub causality: Causality,
    pub variability: Variability,
    /// The effective `initial` (the XSD default made explicit), `None` for inputs.
    pub initial: Option<Initial>,
    pub unit: Option<String>,
    /// Bounds as f64 (exact for i32); checked by `fmi2SetXXX` before the setter is called.
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// Names of the inputs an output depends on directly (Eq.-free: declared by the model).
    pub depends_on: Vec<String>,
    pub accessor: Accessor<M>,
}

impl<M> Variable<M> {
    /// May `fmi2SetXXX` write this variable in `state`? (FMI 2.0.3, section 4.2.4.)
    ///
    /// Instantiated: non-constant variables with initial exact/approx, and inputs (FMI 2.0
    /// lists only the former; we also accept inputs here, as FMI 3.0 does, because importers
    /// set input start values before initialization). Initialization mode: initial exact, or
    /// inputs. Step complete: inputs and tunable parameters.
    pub fn settable_in(&self, state: super::state::FmiState) -> Result<(), String> {
        use super::state::FmiState as S;
        if !self.accessor.is_settable() || self.variability == Variability::Constant {
            return Err(format!(
                "variable '{}' (vr {}, causality {}) cannot be set",
                self.name,
                self.value_reference,
                self.causality.as_str()
            ));
        }
        let input = self.causality == Causality::Input;
        let ok = match state {
            S::Instantiated => {
                input || matches!(self.initial, Some(Initial::Exact) | Some(Initial::Approx))
            }
            S::InitializationMode => input || self.initial == Some(Initial::Exact),
            S::StepComplete => {
                input
                    || (self.causality == Causality::Parameter
                        && self.variability == Variability::Tunable)
            }
            _ => false,
        };
        if ok {
            Ok(())
        } else {
            Err(format!(
                "variable '{}' (vr {}, causality {}, variability {}) cannot be set in state {}",
                self.name,
                self.value_reference,
                self.causality.as_str(),
                self.variability.as_str(),
                state.name()
            ))
        }
    }
}

/// Model-level metadata of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    pub model_name: String,
    pub model_identifier: String,
    pub description: String,
    pub author: String,
    pub version: String,
    pub license: String,
    pub default_experiment: DefaultExperiment,
    /// `canHandleVariableCommunicationStepSize`.
    pub variable_step: bool,
}

/// What is wrong with a table (found when it is built, i.e. at the first instantiation or
/// when the XML is asked for; the tests of every FMU build it).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableError {
    #[error("variable name '{0}' is used twice")]
    DuplicateName(String),
    #[error("variable '{name}': {reason}")]
    Invalid { name: String, reason: String },
    #[error("variable '{name}' depends on '{dep}', which is not an input of the table")]
    BadDependency { name: String, dep: String },
    #[error("variable '{name}' uses unit '{unit}', which has no base-unit definition")]
    UnknownUnit { name: String, unit: String },
    #[error("model identifier '{0}' is not a valid C identifier")]
    BadIdentifier(String),
    #[error("writing the XML: {0}")]
    Xml(#[from] XmlWriteError),
}

/// Builds a [`VariableTable`] one variable at a time.
pub struct TableBuilder<M> {
    info: ModelInfo,
    vars: Vec<Variable<M>>,
    error: Option<TableError>,
    documentation: String,
}

/// The pending spec of one variable; finished by [`VarBuilder::get`] (read-only) or
/// [`VarBuilder::access`] (read-write).
pub struct VarBuilder<'a, M, T: Scalar> {
    table: &'a mut TableBuilder<M>,
    name: String,
    description: String,
    causality: Causality,
    variability: Option<Variability>,
    unit: Option<String>,
    min: Option<T>,
    max: Option<T>,
    depends_on: Vec<String>,
}

impl<M> TableBuilder<M> {
    pub fn new(info: ModelInfo) -> Self {
        Self {
            info,
            vars: Vec::new(),
            error: None,
            documentation: String::new(),
        }
    }

    /// HTML (a fragment: sections, paragraphs, lists) for the FMU's
    /// `documentation/index.html`, placed between the model's description and the variable
    /// table: what the FMU implements, how to couple it, an example.
    pub fn documentation(&mut self, html: &str) {
        self.documentation.push_str(html);
    }

    /// A Real variable (local until a causality method says otherwise).
    pub fn real(&mut self, name: &str, description: &str) -> VarBuilder<'_, M, f64> {
        self.var(name, description)
    }
    /// An Integer variable.
    pub fn integer(&mut self, name: &str, description: &str) -> VarBuilder<'_, M, i32> {
        self.var(name, description)
    }
    /// A Boolean variable.
    pub fn boolean(&mut self, name: &str, description: &str) -> VarBuilder<'_, M, bool> {
        self.var(name, description)
    }

    fn var<T: Scalar>(&mut self, name: &str, description: &str) -> VarBuilder<'_, M, T> {
        VarBuilder {
            table: self,
            name: name.to_string(),
            description: description.to_string(),
            causality: Causality::Local,
            variability: None,
            unit: None,
            min: None,
            max: None,
            depends_on: Vec::new(),
        }
    }

    fn fail(&mut self, e: TableError) {
        if self.error.is_none() {
            self.error = Some(e);
        }
    }

    /// Checks the table and derives the model description and the GUID. `reference` is the
    /// model's default value, from which the start values are read.
    pub fn finish(self, reference: &M) -> Result<VariableTable<M>, TableError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        let id = &self.info.model_identifier;
        let valid_id = id
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !valid_id {
            return Err(TableError::BadIdentifier(id.clone()));
        }
        let mut by_name = HashMap::new();
        for (i, v) in self.vars.iter().enumerate() {
            if by_name.insert(v.name.clone(), i).is_some() {
                return Err(TableError::DuplicateName(v.name.clone()));
            }
        }
        for v in &self.vars {
            for d in &v.depends_on {
                let ok = by_name
                    .get(d)
                    .is_some_and(|&j| self.vars[j].causality == Causality::Input);
                if !ok {
                    return Err(TableError::BadDependency {
                        name: v.name.clone(),
                        dep: d.clone(),
                    });
                }
            }
            if !v.depends_on.is_empty() && v.causality != Causality::Output {
                return Err(TableError::Invalid {
                    name: v.name.clone(),
                    reason: "only outputs declare direct dependencies".into(),
                });
            }
        }
        let guid = interface_guid(&self.info.model_identifier, &self.vars);
        let description = describe(&self.info, &self.vars, &by_name, &guid, reference)?;
        let problems = crate::export::check::check_model_description(&description);
        if !problems.is_empty() {
            return Err(TableError::Invalid {
                name: "<model description>".into(),
                reason: problems.join("; "),
            });
        }
        let xml = write_model_description(&description, &declared_categories())?;
        let xml_c = CString::new(xml.clone()).map_err(|_| TableError::Invalid {
            name: "<model description>".into(),
            reason: "contains a NUL byte".into(),
        })?;
        let html = crate::export::doc::documentation_html(&description, &self.documentation);
        let html_c = CString::new(html).unwrap_or_default();
        Ok(VariableTable {
            info: self.info,
            vars: self.vars,
            by_name,
            guid: guid.clone(),
            guid_c: CString::new(guid).unwrap_or_default(),
            description,
            xml,
            xml_c,
            html_c,
        })
    }
}

impl<'a, M, T: Scalar> VarBuilder<'a, M, T> {
    /// `causality="parameter" variability="fixed"` (set before initialization only).
    pub fn parameter(mut self) -> Self {
        self.causality = Causality::Parameter;
        self.variability = Some(Variability::Fixed);
        self
    }
    /// `causality="parameter" variability="tunable"` (may also be set between steps).
    pub fn tunable(mut self) -> Self {
        self.causality = Causality::Parameter;
        self.variability = Some(Variability::Tunable);
        self
    }
    /// `causality="input"`.
    pub fn input(mut self) -> Self {
        self.causality = Causality::Input;
        self
    }
    /// `causality="output"`.
    pub fn output(mut self) -> Self {
        self.causality = Causality::Output;
        self
    }
    /// `causality="local"` (the default).
    pub fn local(mut self) -> Self {
        self.causality = Causality::Local;
        self
    }
    /// `variability="discrete"` (e.g. a sampled output that changes only at sample instants).
    pub fn discrete(mut self) -> Self {
        self.variability = Some(Variability::Discrete);
        self
    }
    /// The unit (must be one of [`crate::export::units::KNOWN_UNITS`]).
    pub fn unit(mut self, unit: &str) -> Self {
        self.unit = Some(unit.to_string());
        self
    }
    pub fn min(mut self, v: T) -> Self {
        self.min = Some(v);
        self
    }
    pub fn max(mut self, v: T) -> Self {
        self.max = Some(v);
        self
    }
    /// The inputs this output depends on directly (ModelStructure `dependencies`). An output
    /// that declares none depends on no input directly.
    pub fn depends_on(mut self, inputs: &[&str]) -> Self {
        self.depends_on = inputs.iter().map(|s| s.to_string()).collect();
        self
    }

    /// Finishes a read-only variable.
    pub fn get(self, get: fn(&M) -> T) {
        self.push(T::accessor(get, None));
    }
    /// Finishes a read-write variable.
    pub fn access(self, get: fn(&M) -> T, set: fn(&mut M, T) -> SetResult) {
        self.push(T::accessor(get, Some(set)));
    }

    fn push(self, accessor: Accessor<M>) {
        let Self {
            table,
            name,
            description,
            causality,
            variability,
            unit,
            min,
            max,
            depends_on,
        } = self;
        let discrete_only = T::BASE != BaseType::Real;
        let variability = variability.unwrap_or(if discrete_only {
            Variability::Discrete
        } else {
            Variability::Continuous
        });
        let invalid = |reason: &str| TableError::Invalid {
            name: name.clone(),
            reason: reason.to_string(),
        };
        if name.is_empty() {
            table.fail(invalid("empty name"));
            return;
        }
        if discrete_only && variability == Variability::Continuous {
            table.fail(invalid("only Real variables can be continuous"));
            return;
        }
        if unit.is_some() && T::BASE != BaseType::Real {
            table.fail(invalid("only Real variables have units"));
            return;
        }
        if let Some(u) = &unit {
            if base_unit_of(u).is_none() {
                table.fail(TableError::UnknownUnit {
                    name: name.clone(),
                    unit: u.clone(),
                });
                return;
            }
        }
        let settable = accessor.is_settable();
        let (initial, must_set) = match causality {
            Causality::Parameter => (Some(Initial::Exact), true),
            Causality::Input => (None, true),
            _ => (Some(Initial::Calculated), false),
        };
        if must_set != settable {
            table.fail(invalid(if must_set {
                "parameters and inputs need a setter (use .access)"
            } else {
                "outputs and locals are read-only (use .get)"
            }));
            return;
        }
        let (min, max) = (min.map(T::to_f64), max.map(T::to_f64));
        if let (Some(a), Some(b)) = (min, max) {
            if a > b {
                table.fail(invalid("min > max"));
                return;
            }
        }
        let vr = table.vars.len() as u32;
        table.vars.push(Variable {
            name,
            value_reference: vr,
            description,
            causality,
            variability,
            initial,
            unit,
            min,
            max,
            depends_on,
            accessor,
        });
    }
}

/// The finished table of one FMU: variables by value reference, the model description, its
/// XML and the GUID.
pub struct VariableTable<M> {
    pub info: ModelInfo,
    vars: Vec<Variable<M>>,
    by_name: HashMap<String, usize>,
    guid: String,
    guid_c: CString,
    description: ModelDescription,
    xml: String,
    xml_c: CString,
    html_c: CString,
}

impl<M> VariableTable<M> {
    /// The variable with this value reference.
    pub fn by_vr(&self, vr: u32) -> Option<&Variable<M>> {
        self.vars.get(vr as usize)
    }
    /// The variable with this name.
    pub fn by_name(&self, name: &str) -> Option<&Variable<M>> {
        self.by_name.get(name).map(|&i| &self.vars[i])
    }
    /// The value reference of a variable, by name.
    pub fn vr(&self, name: &str) -> Option<u32> {
        self.by_name(name).map(|v| v.value_reference)
    }
    pub fn variables(&self) -> &[Variable<M>] {
        &self.vars
    }

    /// Writes the value of every settable variable (parameters and inputs), in table order,
    /// through the same getters as `fmi2Get*`: the part of an FMU state that the importer can
    /// change. [`Self::read_settable`] reads it back.
    pub fn write_settable(&self, model: &M, w: &mut crate::export::serialize::StateWriter) {
        for v in &self.vars {
            match &v.accessor {
                Accessor::Real { get, set: Some(_) } => w.f64(get(model)),
                Accessor::Integer { get, set: Some(_) } => w.i32(get(model)),
                Accessor::Boolean { get, set: Some(_) } => w.bool(get(model)),
                _ => {}
            }
        }
    }

    /// Reads what [`Self::write_settable`] wrote, through the same setters as `fmi2Set*`; a
    /// value a setter refuses is an error naming the variable and the byte offset.
    pub fn read_settable(
        &self,
        model: &mut M,
        r: &mut crate::export::serialize::StateReader<'_>,
    ) -> Result<(), crate::export::serialize::StateError> {
        use crate::export::serialize::StateError;
        for v in &self.vars {
            let at = r.position();
            let bad = |m: String| StateError::Invalid {
                offset: at,
                what: format!("{}: {m}", v.name),
            };
            // The checks fmi2SetReal/fmi2SetInteger make before the setter (finite, within the
            // declared min/max): a crafted state passes the checksum, which is no security
            // measure (FMI 2.0 §2.1.8 leaves the state's content to the FMU).
            let range = |x: f64| -> Result<(), String> {
                if !x.is_finite() {
                    return Err(format!("value {x} is not finite"));
                }
                if v.min.is_some_and(|m| x < m) || v.max.is_some_and(|m| x > m) {
                    return Err(format!(
                        "value {x} is outside [{}, {}]",
                        v.min.map_or("-inf".into(), |m| m.to_string()),
                        v.max.map_or("inf".into(), |m| m.to_string())
                    ));
                }
                Ok(())
            };
            match &v.accessor {
                Accessor::Real { set: Some(s), .. } => {
                    let x = r.f64()?;
                    range(x).map_err(bad)?;
                    s(model, x).map_err(bad)?
                }
                Accessor::Integer { set: Some(s), .. } => {
                    let x = r.i32()?;
                    range(f64::from(x)).map_err(bad)?;
                    s(model, x).map_err(bad)?
                }
                Accessor::Boolean { set: Some(s), .. } => s(model, r.bool()?).map_err(bad)?,
                _ => {}
            }
        }
        Ok(())
    }
    pub fn guid(&self) -> &str {
        &self.guid
    }
    pub fn guid_c(&self) -> &CString {
        &self.guid_c
    }
    pub fn model_description(&self) -> &ModelDescription {
        &self.description
    }
    pub fn xml(&self) -> &str {
        &self.xml
    }
    /// The XML as a NUL-terminated C string (what `nsa_fmu_model_description` returns).
    pub fn xml_c(&self) -> &CString {
        &self.xml_c
    }
    /// The documentation page as a NUL-terminated C string.
    pub fn html_c(&self) -> &CString {
        &self.html_c
    }
}

/// The GUID: the first 128 bits of SHA-256 over the interface (model identifier and every
/// variable's name, value reference, type, causality, variability and unit), formatted
/// `{xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx}`. Any interface change gives a new GUID.
fn interface_guid<M>(model_identifier: &str, vars: &[Variable<M>]) -> String {
    let mut h = Sha256::new();
    h.update(model_identifier.as_bytes());
    h.update(b"\n");
    for v in vars {
        h.update(
            format!(
                "{}|{}|{}|{}|{}|{}\n",
                v.name,
                v.value_reference,
                v.accessor.base_type().as_str(),
                v.causality.as_str(),
                v.variability.as_str(),
                v.unit.as_deref().unwrap_or("")
            )
            .as_bytes(),
        );
    }
    let d = h.finalize();
    let x: String = d[..16].iter().map(|b| format!("{b:02x}")).collect();
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &x[0..8],
        &x[8..12],
        &x[12..16],
        &x[16..20],
        &x[20..32]
    )
}

fn describe<M>(
    info: &ModelInfo,
    vars: &[Variable<M>],
    by_name: &HashMap<String, usize>,
    guid: &str,
    reference: &M,
) -> Result<ModelDescription, TableError> {
    let mut model_variables = Vec::with_capacity(vars.len());
    for v in vars {
        let has_start = v.causality == Causality::Input || v.initial != Some(Initial::Calculated);
        let kind = match &v.accessor {
            Accessor::Real { get, .. } => {
                let start = get(reference);
                if has_start && !start.is_finite() {
                    return Err(TableError::Invalid {
                        name: v.name.clone(),
                        reason: format!("start value {start} is not finite"),
                    });
                }
                VariableType::Real {
                    declared_type: None,
                    quantity: None,
                    unit: v.unit.clone(),
                    display_unit: None,
                    relative_quantity: None,
                    min: v.min,
                    max: v.max,
                    nominal: None,
                    unbounded: None,
                    start: has_start.then_some(start),
                    derivative: None,
                    reinit: None,
                }
            }
            Accessor::Integer { get, .. } => VariableType::Integer {
                declared_type: None,
                quantity: None,
                min: v.min.map(|x| x as i32),
                max: v.max.map(|x| x as i32),
                start: has_start.then(|| get(reference)),
            },
            Accessor::Boolean { get, .. } => VariableType::Boolean {
                declared_type: None,
                start: has_start.then(|| get(reference)),
            },
        };
        if has_start {
            let s = match &kind {
                VariableType::Real { start, .. } => start.unwrap_or(0.0),
                VariableType::Integer { start, .. } => f64::from(start.unwrap_or(0)),
                _ => 0.0,
            };
            if v.min.is_some_and(|m| s < m) || v.max.is_some_and(|m| s > m) {
                return Err(TableError::Invalid {
                    name: v.name.clone(),
                    reason: format!("start value {s} is outside [min, max]"),
                });
            }
        }
        model_variables.push(ScalarVariable {
            name: v.name.clone(),
            value_reference: v.value_reference,
            description: (!v.description.is_empty()).then(|| v.description.clone()),
            causality: v.causality,
            variability: v.variability,
            initial: v.initial,
            can_handle_multiple_set_per_time_instant: None,
            kind,
        });
    }
    let index = |name: &str| by_name.get(name).map(|&i| i + 1).unwrap_or(0);
    // The knowns of Initialization Mode that an output may depend on besides its direct
    // inputs: every parameter (FMI 2.0.3, 2.2.8: in Initialization Mode the knowns are the
    // variables with initial = "exact", the inputs and the independent variable).
    let parameters: Vec<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Parameter)
        .map(|(i, _)| i + 1)
        .collect();
    let mut outputs = Vec::new();
    let mut initial_unknowns = Vec::new();
    for (i, v) in vars.iter().enumerate() {
        if v.causality != Causality::Output {
            continue;
        }
        let mut deps: Vec<usize> = v.depends_on.iter().map(|d| index(d)).collect();
        deps.sort_unstable();
        deps.dedup();
        // InitialUnknowns (FMI 2.0.3, 2.2.8): outputs with initial approx/calculated. In
        // Initialization Mode they depend on the parameters and on the same inputs as at a
        // communication point, no others. Leaving the list out would mean "depends on every
        // known", inputs included, and importers would see an algebraic loop through every
        // output-to-input connection at initialisation.
        if v.initial != Some(Initial::Exact) {
            let mut init: Vec<usize> = parameters
                .iter()
                .copied()
                .chain(deps.iter().copied())
                .collect();
            init.sort_unstable();
            init.dedup();
            initial_unknowns.push(Unknown {
                index: i + 1,
                dependencies: Some(init),
                dependencies_kind: None,
            });
        }
        outputs.push(Unknown {
            index: i + 1,
            dependencies: Some(deps),
            dependencies_kind: None,
        });
    }
    let units: BTreeSet<&str> = vars.iter().filter_map(|v| v.unit.as_deref()).collect();
    let unit_definitions = units
        .into_iter()
        .map(|u| Unit {
            name: u.to_string(),
            base_unit: base_unit_of(u),
        })
        .collect();
    Ok(ModelDescription {
        fmi_version: "2.0".into(),
        model_name: info.model_name.clone(),
        guid: guid.to_string(),
        description: Some(info.description.clone()),
        author: Some(info.author.clone()),
        version: Some(info.version.clone()),
        copyright: None,
        license: Some(info.license.clone()),
        generation_tool: Some(format!("nsa-fmi2 {}", env!("CARGO_PKG_VERSION"))),
        generation_date_and_time: None,
        variable_naming_convention: Some("structured".into()),
        number_of_event_indicators: Some(0),
        co_simulation: Some(CoSimulation {
            model_identifier: info.model_identifier.clone(),
            needs_execution_tool: false,
            can_handle_variable_communication_step_size: info.variable_step,
            can_interpolate_inputs: false,
            max_output_derivative_order: 0,
            can_run_asynchronuously: false,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            provides_directional_derivative: false,
        }),
        model_exchange: None,
        unit_definitions,
        type_definitions: Vec::new(),
        default_experiment: Some(info.default_experiment),
        model_variables,
        model_structure: ModelStructure {
            outputs,
            derivatives: Vec::new(),
            initial_unknowns,
        },
    })
}
