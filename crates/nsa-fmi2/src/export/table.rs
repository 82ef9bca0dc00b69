//! The variable table: one table per FMU produces both its `modelDescription.xml` (through
//! [`crate::description`] and [`crate::xml_write`]) and its value-reference dispatch, so the
//! two can never disagree.
//!
//! A variable is one declaration: `t.real("Ts", "…").parameter().unit("s").min(1e-6)
//! .access(get, set)`, or for an array `t.real_array("alpha", 3, "…")…access(|m, j| …,
//! |m, j, v| …)`, which declares `alpha[1]` .. `alpha[3]` with accessors that take the element
//! index (closures, so no helper per element). Name, description, unit, bounds and causality
//! go into one record (`Spec`) that both the XML and the dispatch read: a declared unit or
//! bound cannot be left out of the modelDescription.xml. A strict bound (`min_excluded`,
//! `max_excluded`: 0 < ρ < 1) is declared as the inclusive FMI `min`/`max` (FMI 2.0 §2.2.7),
//! said in the description, and refused at set time with an error naming the variable.
//!
//! Value references are the positions in the table (0, 1, 2, ...), unique across all base
//! types. Start values in the XML are read from the model's `Default` value through the same
//! getter that `fmi2GetXXX` uses, so the XML start values are exactly what a fresh instance
//! holds.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::ffi::CString;
use std::sync::OnceLock;

use sha2::{Digest, Sha256};

use crate::description::{
    BaseType, Causality, CoSimulation, DefaultExperiment, DisplayUnit, Initial, ModelDescription,
    ModelStructure, ScalarVariable, Unit, Unknown, Variability, VariableType,
};
use crate::export::log::declared_categories;
use crate::export::units::{base_unit_of, display_unit_of};
use crate::xml_write::{write_model_description, write_model_description3, XmlWriteError};

/// The value returned by a setter that rejects a value (the message names the reason).
pub type SetResult = Result<(), String>;

/// A getter of one variable: a closure, so that one declaration can cover an array
/// (`alpha[1..n]`, each element's getter capturing its index) without a helper per element.
pub type Getter<M, T> = Box<dyn Fn(&M) -> T + Send + Sync>;
/// A setter of one variable, see [`Getter`].
pub type Setter<M, T> = Box<dyn Fn(&mut M, T) -> SetResult + Send + Sync>;

/// How the layer reads and writes one variable of a model `M`.
pub enum Accessor<M> {
    Real {
        get: Getter<M, f64>,
        set: Option<Setter<M, f64>>,
    },
    Integer {
        get: Getter<M, i32>,
        set: Option<Setter<M, i32>>,
    },
    Boolean {
        get: Getter<M, bool>,
        set: Option<Setter<M, bool>>,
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
pub trait Scalar: Copy + Send + Sync + 'static {
    const BASE: BaseType;
    fn accessor<M>(get: Getter<M, Self>, set: Option<Setter<M, Self>>) -> Accessor<M>;
    fn to_f64(self) -> f64;
}

impl Scalar for f64 {
    const BASE: BaseType = BaseType::Real;
    fn accessor<M>(get: Getter<M, f64>, set: Option<Setter<M, f64>>) -> Accessor<M> {
        Accessor::Real { get, set }
    }
    fn to_f64(self) -> f64 {
        self
    }
}
impl Scalar for i32 {
    const BASE: BaseType = BaseType::Integer;
    fn accessor<M>(get: Getter<M, i32>, set: Option<Setter<M, i32>>) -> Accessor<M> {
        Accessor::Integer { get, set }
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}
impl Scalar for bool {
    const BASE: BaseType = BaseType::Boolean;
    fn accessor<M>(get: Getter<M, bool>, set: Option<Setter<M, bool>>) -> Accessor<M> {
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
    /// The `displayUnit` (FMI 2.0 §2.2.7), one of the unit's
    /// [`crate::export::units::KNOWN_DISPLAY_UNITS`]; for display only, the FMI API carries
    /// the value in `unit`.
    pub display_unit: Option<String>,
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
    #[error("variable '{name}': displayUnit '{display_unit}' is not a known display unit of unit '{unit}'")]
    UnknownDisplayUnit {
        name: String,
        unit: String,
        display_unit: String,
    },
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

/// What one declaration says about its variable(s) besides the name and the accessor: the
/// one record that both the XML ([`describe`]) and the dispatch (the bounds checked by
/// `fmi2SetXXX`, the setter wrapper refusing excluded endpoints) read, so a declared unit,
/// bound or description cannot be lost between them.
struct Spec<T> {
    description: String,
    causality: Causality,
    variability: Option<Variability>,
    unit: Option<String>,
    display_unit: Option<String>,
    min: Option<T>,
    max: Option<T>,
    /// `min` itself is refused (a strict bound `x > min`, declared as the inclusive FMI
    /// `min` plus a refusal at set time).
    min_excluded: bool,
    /// `max` itself is refused, see `min_excluded`.
    max_excluded: bool,
    depends_on: Vec<String>,
}

impl<T> Spec<T> {
    fn new(description: &str) -> Self {
        Spec {
            description: description.to_string(),
            causality: Causality::Local,
            variability: None,
            unit: None,
            display_unit: None,
            min: None,
            max: None,
            min_excluded: false,
            max_excluded: false,
            depends_on: Vec::new(),
        }
    }
}

/// The pending spec of one variable; finished by [`VarBuilder::get`] (read-only) or
/// [`VarBuilder::access`] (read-write).
pub struct VarBuilder<'a, M, T: Scalar> {
    table: &'a mut TableBuilder<M>,
    name: String,
    spec: Spec<T>,
}

/// The pending spec of an array `name[1..n]` (one declaration, n variables in the table, in
/// index order); finished by [`ArrayBuilder::get`] or [`ArrayBuilder::access`], whose
/// accessors take the 0-based element index.
pub struct ArrayBuilder<'a, M, T: Scalar> {
    table: &'a mut TableBuilder<M>,
    name: String,
    n: usize,
    spec: Spec<T>,
    /// Per-element units (e.g. rad for the revolute joints, m for the prismatic one).
    units: Option<Vec<String>>,
    /// Per-element display units (deg for the revolute joints, mm for the prismatic one).
    display_units: Option<Vec<String>>,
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
            spec: Spec::new(description),
        }
    }

    /// A Real array `name[1]` .. `name[n]`: one declaration, one accessor taking the element
    /// index (0-based), n variables in the table.
    pub fn real_array(
        &mut self,
        name: &str,
        n: usize,
        description: &str,
    ) -> ArrayBuilder<'_, M, f64> {
        self.array(name, n, description)
    }
    /// An Integer array, see [`Self::real_array`].
    pub fn integer_array(
        &mut self,
        name: &str,
        n: usize,
        description: &str,
    ) -> ArrayBuilder<'_, M, i32> {
        self.array(name, n, description)
    }

    fn array<T: Scalar>(
        &mut self,
        name: &str,
        n: usize,
        description: &str,
    ) -> ArrayBuilder<'_, M, T> {
        ArrayBuilder {
            table: self,
            name: name.to_string(),
            n,
            spec: Spec::new(description),
            units: None,
            display_units: None,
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
        Ok(VariableTable {
            info: self.info,
            vars: self.vars,
            by_name,
            guid_c: CString::new(guid.clone()).unwrap_or_default(),
            guid,
            description,
            documentation: self.documentation,
            documents: OnceLock::new(),
        })
    }
}

/// What only packaging reads: the FMI 2.0 and FMI 3.0 `modelDescription.xml` and the
/// documentation page, written from the table's (eagerly built and checked)
/// [`ModelDescription`] on first use. `fmi2Instantiate` needs only the dispatch and the GUID,
/// so an importer never pays for writing them (about 7 million instructions per FMU).
struct Documents {
    xml: String,
    xml_c: CString,
    xml3: String,
    xml3_c: CString,
    html_c: CString,
}

impl Documents {
    /// Writes the three documents; `time_vr` is FMI 3.0's `time` (see
    /// [`VariableTable::fmi3_time_vr`]), `documentation` the model's part of the page.
    fn write(
        description: &ModelDescription,
        time_vr: u32,
        documentation: &str,
    ) -> Result<Self, TableError> {
        let nul = || TableError::Invalid {
            name: "<model description>".into(),
            reason: "contains a NUL byte".into(),
        };
        let xml = write_model_description(description, &declared_categories())?;
        let xml_c = CString::new(xml.clone()).map_err(|_| nul())?;
        // The same categories, described with FMI 3.0's status names.
        let categories3: Vec<(String, String)> = declared_categories()
            .into_iter()
            .map(|(n, d)| (n, d.replace("fmi2", "fmi3")))
            .collect();
        let xml3 = write_model_description3(description, time_vr, &categories3)?;
        let xml3_c = CString::new(xml3.clone()).map_err(|_| nul())?;
        let html = crate::export::doc::documentation_html(description, documentation);
        let html_c = CString::new(html).unwrap_or_default();
        Ok(Documents {
            xml,
            xml_c,
            xml3,
            xml3_c,
            html_c,
        })
    }
}

/// The modifiers shared by [`VarBuilder`] and [`ArrayBuilder`] (they write the [`Spec`]).
macro_rules! spec_modifiers {
    () => {
        /// `causality="parameter" variability="fixed"` (set before initialization only).
        pub fn parameter(mut self) -> Self {
            self.spec.causality = Causality::Parameter;
            self.spec.variability = Some(Variability::Fixed);
            self
        }
        /// `causality="parameter" variability="tunable"` (may also be set between steps).
        pub fn tunable(mut self) -> Self {
            self.spec.causality = Causality::Parameter;
            self.spec.variability = Some(Variability::Tunable);
            self
        }
        /// `causality="input"`.
        pub fn input(mut self) -> Self {
            self.spec.causality = Causality::Input;
            self
        }
        /// `causality="output"`.
        pub fn output(mut self) -> Self {
            self.spec.causality = Causality::Output;
            self
        }
        /// `causality="local"` (the default).
        pub fn local(mut self) -> Self {
            self.spec.causality = Causality::Local;
            self
        }
        /// `variability="discrete"` (e.g. a sampled output that changes only at sample
        /// instants).
        pub fn discrete(mut self) -> Self {
            self.spec.variability = Some(Variability::Discrete);
            self
        }
        /// The unit (must be one of [`crate::export::units::KNOWN_UNITS`]; `"1"` is a
        /// dimensionless quantity and is written as such).
        pub fn unit(mut self, unit: &str) -> Self {
            self.spec.unit = Some(unit.to_string());
            self
        }
        /// The display unit (FMI 2.0 §2.2.7 `displayUnit`; written with its `<DisplayUnit>`
        /// under the unit's `<Unit>`, §2.2.2). It must be one of the unit's
        /// [`crate::export::units::KNOWN_DISPLAY_UNITS`], else the table fails to build. For
        /// display only: `fmi2GetReal`/`fmi2SetReal` carry the value in the unit.
        pub fn display_unit(mut self, display_unit: &str) -> Self {
            self.spec.display_unit = Some(display_unit.to_string());
            self
        }
        /// The inclusive lower bound (FMI 2.0 §2.2.7 `min`), checked by `fmi2SetXXX`.
        pub fn min(mut self, v: T) -> Self {
            self.spec.min = Some(v);
            self.spec.min_excluded = false;
            self
        }
        /// The inclusive upper bound, see [`Self::min`].
        pub fn max(mut self, v: T) -> Self {
            self.spec.max = Some(v);
            self.spec.max_excluded = false;
            self
        }
        /// The inputs this output depends on directly (ModelStructure `dependencies`). An
        /// output that declares none depends on no input directly.
        pub fn depends_on(mut self, inputs: &[&str]) -> Self {
            self.spec.depends_on = inputs.iter().map(|s| s.to_string()).collect();
            self
        }
    };
}

/// The strict bounds, Real only (a theory bound such as 0 < rho < 1).
macro_rules! strict_modifiers {
    () => {
        /// A strict lower bound `x > v`. FMI 2.0 `min` is inclusive (§2.2.7), so `min = v` is
        /// declared, the description says that `v` itself is refused, and the setter refuses
        /// it with an error naming the variable.
        pub fn min_excluded(mut self, v: f64) -> Self {
            self.spec.min = Some(v);
            self.spec.min_excluded = true;
            self
        }
        /// A strict upper bound `x < v`, see [`Self::min_excluded`].
        pub fn max_excluded(mut self, v: f64) -> Self {
            self.spec.max = Some(v);
            self.spec.max_excluded = true;
            self
        }
    };
}

impl<'a, M: 'static, T: Scalar> VarBuilder<'a, M, T> {
    spec_modifiers!();

    /// Finishes a read-only variable.
    pub fn get(self, get: impl Fn(&M) -> T + Send + Sync + 'static) {
        let Self { table, name, spec } = self;
        table.push(name, spec, Box::new(get), None);
    }
    /// Finishes a read-write variable.
    pub fn access(
        self,
        get: impl Fn(&M) -> T + Send + Sync + 'static,
        set: impl Fn(&mut M, T) -> SetResult + Send + Sync + 'static,
    ) {
        let Self { table, name, spec } = self;
        table.push(name, spec, Box::new(get), Some(Box::new(set)));
    }
}

impl<'a, M: 'static> VarBuilder<'a, M, f64> {
    strict_modifiers!();
}

impl<'a, M: 'static, T: Scalar> ArrayBuilder<'a, M, T> {
    spec_modifiers!();

    /// One unit per element (`units.len()` must be the array's length), for arrays whose
    /// elements differ in kind (the prismatic joint 3 of the robot: m where the revolute
    /// joints have rad).
    pub fn units(mut self, units: &[&str]) -> Self {
        self.units = Some(units.iter().map(|s| s.to_string()).collect());
        self
    }

    /// One display unit per element, for arrays declared with [`Self::units`] (deg, deg, mm
    /// for rad, rad, m); `displays.len()` must be the array's length.
    pub fn display_units(mut self, displays: &[&str]) -> Self {
        self.display_units = Some(displays.iter().map(|s| s.to_string()).collect());
        self
    }

    /// Finishes a read-only array; `get(m, j)` reads element j (0-based).
    pub fn get(self, get: impl Fn(&M, usize) -> T + Send + Sync + 'static) {
        let get = std::sync::Arc::new(get);
        self.finish_each(|j| {
            let g = get.clone();
            (Box::new(move |m: &M| g(m, j)), None)
        });
    }
    /// Finishes a read-write array; `get(m, j)` / `set(m, j, v)` for element j (0-based).
    pub fn access(
        self,
        get: impl Fn(&M, usize) -> T + Send + Sync + 'static,
        set: impl Fn(&mut M, usize, T) -> SetResult + Send + Sync + 'static,
    ) {
        let get = std::sync::Arc::new(get);
        let set = std::sync::Arc::new(set);
        self.finish_each(|j| {
            let (g, s) = (get.clone(), set.clone());
            (
                Box::new(move |m: &M| g(m, j)),
                Some(Box::new(move |m: &mut M, v: T| s(m, j, v))),
            )
        });
    }

    #[allow(clippy::type_complexity)]
    fn finish_each(self, each: impl Fn(usize) -> (Getter<M, T>, Option<Setter<M, T>>)) {
        let Self {
            table,
            name,
            n,
            spec,
            units,
            display_units,
        } = self;
        for (what, list) in [("units", &units), ("display units", &display_units)] {
            if let Some(u) = list {
                if u.len() != n {
                    table.fail(TableError::Invalid {
                        name,
                        reason: format!("{} {what} given for an array of {n}", u.len()),
                    });
                    return;
                }
            }
        }
        for j in 0..n {
            let (g, s) = each(j);
            let spec = Spec {
                description: spec.description.clone(),
                causality: spec.causality,
                variability: spec.variability,
                unit: units
                    .as_ref()
                    .map_or_else(|| spec.unit.clone(), |u| Some(u[j].clone())),
                display_unit: display_units
                    .as_ref()
                    .map_or_else(|| spec.display_unit.clone(), |d| Some(d[j].clone())),
                min: spec.min,
                max: spec.max,
                min_excluded: spec.min_excluded,
                max_excluded: spec.max_excluded,
                depends_on: spec.depends_on.clone(),
            };
            table.push(format!("{name}[{}]", j + 1), spec, g, s);
        }
    }
}

impl<'a, M: 'static> ArrayBuilder<'a, M, f64> {
    strict_modifiers!();
}

impl<M: 'static> TableBuilder<M> {
    fn push<T: Scalar>(
        &mut self,
        name: String,
        spec: Spec<T>,
        get: Getter<M, T>,
        set: Option<Setter<M, T>>,
    ) {
        let Spec {
            mut description,
            causality,
            variability,
            unit,
            display_unit,
            min,
            max,
            min_excluded,
            max_excluded,
            depends_on,
        } = spec;
        let table = self;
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
        if let Some(d) = &display_unit {
            let known = unit.as_deref().and_then(|u| display_unit_of(u, d));
            if known.is_none() {
                table.fail(TableError::UnknownDisplayUnit {
                    name: name.clone(),
                    unit: unit.clone().unwrap_or_default(),
                    display_unit: d.clone(),
                });
                return;
            }
        }
        let settable = set.is_some();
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
        // Strict bounds: the description says so (FMI min/max are inclusive), the setter
        // refuses the endpoint with the variable's name (fmi2SetReal, and a restored state).
        let lo = min.filter(|_| min_excluded);
        let hi = max.filter(|_| max_excluded);
        let set = match (lo, hi, set) {
            (None, None, s) => s,
            (_, _, None) => None,
            (lo, hi, Some(s)) => {
                let refused: Vec<String> =
                    lo.iter().chain(hi.iter()).map(|x| format!("{x}")).collect();
                let said = format!(
                    "{} refused (FMI min/max are inclusive)",
                    if refused.len() == 1 {
                        format!("the bound {} itself is", refused[0])
                    } else {
                        format!("the bounds {} themselves are", refused.join(" and "))
                    }
                );
                description = if description.is_empty() {
                    said
                } else {
                    format!("{description}; {said}")
                };
                let var = name.clone();
                let wrapped: Setter<M, T> = Box::new(move |m: &mut M, v: T| {
                    let x = v.to_f64();
                    if lo.is_some_and(|l| x <= l) || hi.is_some_and(|h| x >= h) {
                        let rel = match (lo, hi) {
                            (Some(l), Some(h)) => format!("{l} < {var} < {h}"),
                            (Some(l), None) => format!("{var} > {l}"),
                            (None, h) => format!("{var} < {}", h.unwrap_or(f64::INFINITY)),
                        };
                        return Err(format!("{var} = {x} is refused: needs {rel}"));
                    }
                    s(m, v)
                });
                Some(wrapped)
            }
        };
        let accessor = T::accessor(get, set);
        let vr = table.vars.len() as u32;
        table.vars.push(Variable {
            name,
            value_reference: vr,
            description,
            causality,
            variability,
            initial,
            unit,
            display_unit,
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
    /// The model's part of the documentation page ([`TableBuilder::documentation`]).
    documentation: String,
    /// Written on first use ([`Documents`]).
    documents: OnceLock<Result<Documents, TableError>>,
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
    /// The documents, written on the first call (see [`Documents`]).
    fn documents(&self) -> Result<&Documents, &TableError> {
        self.documents
            .get_or_init(|| {
                Documents::write(&self.description, self.fmi3_time_vr(), &self.documentation)
            })
            .as_ref()
    }
    /// The FMI 2.0 `modelDescription.xml` (written on first use, like [`Self::xml3`] and
    /// [`Self::html_c`]; an error is one of writing it).
    pub fn xml(&self) -> Result<&str, &TableError> {
        self.documents().map(|d| d.xml.as_str())
    }
    /// The XML as a NUL-terminated C string (what `nsa_fmu_model_description` returns).
    pub fn xml_c(&self) -> Result<&CString, &TableError> {
        self.documents().map(|d| &d.xml_c)
    }
    /// The FMI 3.0 `modelDescription.xml` of the same interface (see
    /// [`crate::xml_write::write_model_description3`]).
    pub fn xml3(&self) -> Result<&str, &TableError> {
        self.documents().map(|d| d.xml3.as_str())
    }
    /// [`Self::xml3`] as a C string (what `nsa_fmu_model_description3` returns).
    pub fn xml3_c(&self) -> Result<&CString, &TableError> {
        self.documents().map(|d| &d.xml3_c)
    }
    /// The value reference of FMI 3.0's independent variable `time`: the one after the
    /// table's last variable (the table's own value references are `0..n`, the same in both
    /// versions).
    pub fn fmi3_time_vr(&self) -> u32 {
        self.vars.len() as u32
    }
    /// The documentation page as a NUL-terminated C string.
    pub fn html_c(&self) -> Result<&CString, &TableError> {
        self.documents().map(|d| &d.html_c)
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
    let model_variables = scalar_variables(vars, reference)?;
    let (outputs, initial_unknowns) = output_dependencies(vars, by_name);
    let unit_definitions = unit_definitions(vars);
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

/// The `ScalarVariable`s of the table, with the start values `reference` (the model with its
/// defaults) holds; a start value that is not finite or lies outside `[min, max]` is an error.
fn scalar_variables<M>(
    vars: &[Variable<M>],
    reference: &M,
) -> Result<Vec<ScalarVariable>, TableError> {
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
                    display_unit: v.display_unit.clone(),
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
    Ok(model_variables)
}

/// The `Outputs` and `InitialUnknowns` of the model structure: each output with the inputs it
/// depends on directly, and in Initialization Mode on the parameters as well.
fn output_dependencies<M>(
    vars: &[Variable<M>],
    by_name: &HashMap<String, usize>,
) -> (Vec<Unknown>, Vec<Unknown>) {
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
    (outputs, initial_unknowns)
}

/// The `UnitDefinitions`: every unit the variables use, with their display units.
fn unit_definitions<M>(vars: &[Variable<M>]) -> Vec<Unit> {
    // Every unit used, with the display units its variables use (FMI 2.0 §2.2.2), sorted by
    // name so that the XML does not depend on the declaration order.
    let mut units: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    for v in vars {
        if let Some(u) = v.unit.as_deref() {
            let shown = units.entry(u).or_default();
            if let Some(d) = v.display_unit.as_deref() {
                shown.insert(d);
            }
        }
    }
    units
        .into_iter()
        .map(|(u, shown)| Unit {
            name: u.to_string(),
            base_unit: base_unit_of(u),
            display_units: shown
                .into_iter()
                .filter_map(|d| display_unit_of(u, d))
                .collect::<Vec<DisplayUnit>>(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Default)]
    struct M {
        gain: [f64; 3],
        y: [f64; 3],
    }

    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "T".into(),
            model_identifier: "T".into(),
            description: "table test".into(),
            author: "a".into(),
            version: "0".into(),
            license: "MIT".into(),
            default_experiment: DefaultExperiment {
                start_time: Some(0.0),
                stop_time: Some(1.0),
                tolerance: None,
                step_size: Some(1e-3),
            },
            variable_step: true,
        }
    }

    fn table(units: &[&str]) -> Result<VariableTable<M>, TableError> {
        let mut t = TableBuilder::<M>::new(info());
        t.real_array("rho", 3, "a gain, 0 < rho < 1")
            .parameter()
            .units(units)
            .min_excluded(0.0)
            .max_excluded(1.0)
            .access(
                |m, j| m.gain[j],
                |m, j, v| {
                    m.gain[j] = v;
                    Ok(())
                },
            );
        t.real_array("y", 3, "an output")
            .output()
            .unit("m")
            .get(|m, j| m.y[j]);
        let reference = M {
            gain: [0.5, 0.25, 0.125],
            y: [0.0; 3],
        };
        t.finish(&reference)
    }

    /// The documents are written on first use, from the description `finish` built and
    /// checked: the XML, the FMI 3.0 XML and the page are byte for byte those an eager write
    /// of that description gives (with the model's own part of the page), written once (every
    /// call returns the same text), and a table whose documents were never asked for still
    /// dispatches. Mutant that fails it: `documentation: String::new()` in `finish` (the
    /// page loses the model's own text).
    #[test]
    fn documents_are_written_on_first_use_as_an_eager_write_gives_them() {
        let own = "<p>The model's own page.</p>";
        let lazy = |doc: bool| {
            let mut t = TableBuilder::<M>::new(info());
            if doc {
                t.documentation(own);
            }
            t.real("y", "an output").output().unit("m").get(|m| m.y[0]);
            t.finish(&M::default()).expect("table")
        };
        let never = lazy(true);
        assert!(never.documents.get().is_none(), "nothing written at finish");
        assert_eq!(never.vr("y"), Some(0));
        let t = lazy(true);
        let md = t.model_description();
        let xml = write_model_description(md, &declared_categories()).expect("eager");
        assert_eq!(t.xml().expect("lazy"), xml);
        let xml3 = t.xml3().expect("lazy").to_string();
        assert!(xml3.contains("fmiVersion=\"3.0\""), "{xml3}");
        let html = crate::export::doc::documentation_html(md, own);
        assert_eq!(t.html_c().expect("lazy").to_str().expect("UTF-8"), html);
        assert!(html.contains(own));
        assert_eq!(t.xml_c().expect("lazy").to_str().expect("UTF-8"), xml);
        assert_eq!(t.xml3_c().expect("lazy").to_str().expect("UTF-8"), xml3);
        assert!(
            std::ptr::eq(t.xml().expect("again"), t.xml().expect("again")),
            "one write"
        );
        assert_ne!(
            lazy(false).html_c().expect("lazy").to_str().expect("UTF-8"),
            html
        );
    }

    #[test]
    fn one_array_declaration_gives_every_element_its_accessor_unit_and_bounds() {
        let t = table(&["1", "1", "s"]).expect("table");
        let names: Vec<&str> = t.variables().iter().map(|v| v.name.as_str()).collect();
        assert_eq!(
            names,
            ["rho[1]", "rho[2]", "rho[3]", "y[1]", "y[2]", "y[3]"]
        );
        assert!(t.xml().expect("xml").contains(r#"name="rho[3]""#));
        let rho3 = t.by_name("rho[3]").expect("rho[3]");
        assert_eq!(rho3.unit.as_deref(), Some("s"));
        assert_eq!((rho3.min, rho3.max), (Some(0.0), Some(1.0)));
        assert!(
            rho3.description.ends_with(
                "; the bounds 0 and 1 themselves are refused (FMI min/max are inclusive)"
            ),
            "{}",
            rho3.description
        );
        let mut m = M::default();
        let Accessor::Real {
            get,
            set: Some(set),
        } = &rho3.accessor
        else {
            panic!("rho[3] is not a settable Real")
        };
        set(&mut m, 0.75).expect("inside");
        assert_eq!((m.gain, get(&m)), ([0.0, 0.0, 0.75], 0.75));
        for bad in [0.0, 1.0] {
            let e = set(&mut m, bad).expect_err("endpoint");
            assert_eq!(
                e,
                format!("rho[3] = {bad} is refused: needs 0 < rho[3] < 1")
            );
        }
        assert_eq!(m.gain[2], 0.75, "a refused value is not stored");
        // The start values are the reference model's, element by element.
        assert!(t.xml().expect("xml").contains(r#"start="0.125""#));
    }

    /// A table with display units: a scalar `.display_unit` and per-element
    /// `.display_units` for an array of mixed units (rad, rad, m).
    fn shown(angle: &str, lengths: &[&str]) -> Result<VariableTable<M>, TableError> {
        let mut t = TableBuilder::<M>::new(info());
        t.real("angle", "an angle")
            .parameter()
            .unit("rad")
            .display_unit(angle)
            .access(
                |m| m.gain[0],
                |m, v| {
                    m.gain[0] = v;
                    Ok(())
                },
            );
        t.real_array("y", 3, "joint positions")
            .output()
            .units(&["rad", "rad", "m"])
            .display_units(lengths)
            .get(|m, j| m.y[j]);
        t.finish(&M::default())
    }

    #[test]
    fn the_fmi3_description_reads_back_as_the_fmi2_one_plus_time() {
        let t = shown("deg", &["deg", "deg", "mm"]).expect("table");
        let md2 = t.model_description();
        let md3 = crate::xml_read::fmi3::parse_model_description3(t.xml3().expect("xml3"))
            .expect("reads back");
        assert_eq!(md3.fmi_version, "3.0");
        assert_eq!(md3.guid, md2.guid);
        let (time, vars) = md3.model_variables.split_first().expect("time first");
        assert_eq!(
            (time.name.as_str(), time.value_reference, time.causality),
            ("time", t.fmi3_time_vr(), Causality::Independent)
        );
        assert_eq!(vars, &md2.model_variables[..]);
        // Indices shift by one (time is first in FMI 3.0's list): the same variables.
        let names = |md: &ModelDescription,
                     list: &[crate::description::Unknown]|
         -> Vec<(String, Vec<String>)> {
            list.iter()
                .map(|u| {
                    let n = |i: usize| md.model_variables[i - 1].name.clone();
                    (
                        n(u.index),
                        u.dependencies.iter().flatten().map(|&i| n(i)).collect(),
                    )
                })
                .collect()
        };
        let ms2 = &md2.model_structure;
        let ms3 = &md3.model_structure;
        assert_eq!(names(&md3, &ms3.outputs), names(md2, &ms2.outputs));
        assert_eq!(
            names(&md3, &ms3.initial_unknowns),
            names(md2, &ms2.initial_unknowns)
        );
        assert_eq!(
            md3.unit_definitions.len(),
            md2.unit_definitions.len() + 1,
            "plus s"
        );
        let cs = md3.co_simulation.as_ref().expect("CoSimulation");
        assert!(cs.can_get_and_set_fmu_state && cs.can_serialize_fmu_state);
        // A second variable on time's value reference is refused.
        let clash = t.xml3().expect("xml3").replacen(
            r#"name="angle" valueReference="0""#,
            &format!(r#"name="angle" valueReference="{}""#, t.fmi3_time_vr()),
            1,
        );
        let e = crate::xml_read::fmi3::parse_model_description3(&clash).expect_err("clash");
        assert!(e.to_string().contains("used by another variable"), "{e}");
    }

    #[test]
    fn a_declared_display_unit_reaches_the_xml_and_reads_back() {
        let t = shown("deg", &["deg", "deg", "mm"]).expect("table");
        let xml = t.xml().expect("xml");
        assert!(
            xml.contains(
                "<Unit name=\"rad\">\n      <BaseUnit rad=\"1\"/>\n      <DisplayUnit name=\"deg\" factor=\"57.29577951308232\"/>\n    </Unit>"
            ),
            "{xml}"
        );
        assert!(
            xml.contains(
                "<Unit name=\"m\">\n      <BaseUnit m=\"1\"/>\n      <DisplayUnit name=\"mm\" factor=\"1000.0\"/>\n    </Unit>"
            ),
            "{xml}"
        );
        assert!(xml.contains(r#"unit="m" displayUnit="mm""#), "{xml}");
        let y3 = t.by_name("y[3]").expect("y[3]");
        assert_eq!(
            (y3.unit.as_deref(), y3.display_unit.as_deref()),
            (Some("m"), Some("mm"))
        );
        // The round trip write -> read keeps every display unit and its factor.
        let back = crate::xml_read::parse_model_description(xml).expect("reads back");
        assert_eq!(&back, t.model_description());
        let rad = back.unit_definition("rad").expect("rad");
        assert_eq!(rad.display_units.len(), 1, "deg once, though four use it");
        assert_eq!(
            back.variable("angle").and_then(|v| v.kind.display_unit()),
            Some("deg")
        );
    }

    #[test]
    fn a_display_unit_the_unit_does_not_have_fails_the_table() {
        let e = shown("mm", &["deg", "deg", "mm"]).err().expect("refused");
        assert_eq!(
            e,
            TableError::UnknownDisplayUnit {
                name: "angle".into(),
                unit: "rad".into(),
                display_unit: "mm".into()
            }
        );
        assert_eq!(
            e.to_string(),
            "variable 'angle': displayUnit 'mm' is not a known display unit of unit 'rad'"
        );
        let e = shown("deg", &["deg", "deg", "deg"]).err().expect("refused");
        assert_eq!(
            e,
            TableError::UnknownDisplayUnit {
                name: "y[3]".into(),
                unit: "m".into(),
                display_unit: "deg".into()
            }
        );
        let e = shown("deg", &["deg", "mm"]).err().expect("refused");
        assert_eq!(
            e,
            TableError::Invalid {
                name: "y".into(),
                reason: "2 display units given for an array of 3".into()
            }
        );
        // A display unit without a unit.
        let mut t = TableBuilder::<M>::new(info());
        t.real("x", "no unit")
            .output()
            .display_unit("deg")
            .get(|m| m.y[0]);
        let e = t.finish(&M::default()).err().expect("refused");
        assert_eq!(
            e,
            TableError::UnknownDisplayUnit {
                name: "x".into(),
                unit: String::new(),
                display_unit: "deg".into()
            }
        );
    }

    #[test]
    fn an_array_with_the_wrong_number_of_units_is_an_error_naming_it() {
        let e = table(&["1", "s"]).err().expect("refused");
        assert_eq!(
            e,
            TableError::Invalid {
                name: "rho".into(),
                reason: "2 units given for an array of 3".into()
            }
        );
    }
}
