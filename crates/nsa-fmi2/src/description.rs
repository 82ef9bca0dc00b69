//! The in-memory FMI 2.0 model description (`modelDescription.xml`), shared by both sides:
//! the export side builds one from an FMU's variable table and writes it as XML, the import
//! side parses any FMU's XML into it. Field names follow the XSD attributes in
//! `shared/schemas/fmi2/` (snake case); optional XSD attributes are `Option`s so that a parsed
//! description says exactly what the file said.

/// `causality` of a ScalarVariable (fmi2ScalarVariable.xsd).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    #[default]
    Local,
    Independent,
}

impl Causality {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Parameter => "parameter",
            Self::CalculatedParameter => "calculatedParameter",
            Self::Input => "input",
            Self::Output => "output",
            Self::Local => "local",
            Self::Independent => "independent",
        }
    }
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "parameter" => Self::Parameter,
            "calculatedParameter" => Self::CalculatedParameter,
            "input" => Self::Input,
            "output" => Self::Output,
            "local" => Self::Local,
            "independent" => Self::Independent,
            _ => return None,
        })
    }
}

/// `variability` of a ScalarVariable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    #[default]
    Continuous,
}

impl Variability {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Constant => "constant",
            Self::Fixed => "fixed",
            Self::Tunable => "tunable",
            Self::Discrete => "discrete",
            Self::Continuous => "continuous",
        }
    }
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "constant" => Self::Constant,
            "fixed" => Self::Fixed,
            "tunable" => Self::Tunable,
            "discrete" => Self::Discrete,
            "continuous" => Self::Continuous,
            _ => return None,
        })
    }
}

/// `initial` of a ScalarVariable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

impl Initial {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::Approx => "approx",
            Self::Calculated => "calculated",
        }
    }
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "exact" => Self::Exact,
            "approx" => Self::Approx,
            "calculated" => Self::Calculated,
            _ => return None,
        })
    }
}

/// The base type of a variable: FMI 2.0's five (Real is FMI 3.0's Float64, Integer its Int32),
/// then the types only FMI 3.0 has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BaseType {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
    /// FMI 3.0 only.
    Float32,
    /// FMI 3.0 only.
    Int8,
    /// FMI 3.0 only.
    UInt8,
    /// FMI 3.0 only.
    Int16,
    /// FMI 3.0 only.
    UInt16,
    /// FMI 3.0 only.
    UInt32,
    /// FMI 3.0 only (and the C type of an FMI 3.0 Enumeration, [`BaseType::c_type3`]).
    Int64,
    /// FMI 3.0 only.
    UInt64,
    /// FMI 3.0 only: a byte string.
    Binary,
}

impl BaseType {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Real => "Real",
            Self::Integer => "Integer",
            Self::Boolean => "Boolean",
            Self::String => "String",
            Self::Enumeration => "Enumeration",
            Self::Float32 => "Float32",
            Self::Int8 => "Int8",
            Self::UInt8 => "UInt8",
            Self::Int16 => "Int16",
            Self::UInt16 => "UInt16",
            Self::UInt32 => "UInt32",
            Self::Int64 => "Int64",
            Self::UInt64 => "UInt64",
            Self::Binary => "Binary",
        }
    }

    /// The C type that carries a value of this type through the FMI 2.0 API: an Enumeration
    /// is read and written with `fmi2GetInteger`/`fmi2SetInteger` (FMI 2.0 §2.2.7, §2.1.7),
    /// every other base type is its own C type. Connections match on it.
    pub fn c_type(self) -> BaseType {
        match self {
            Self::Enumeration => Self::Integer,
            t => t,
        }
    }

    /// The C type that carries a value of this type through the FMI 3.0 API: an Enumeration
    /// is read and written with `fmi3GetInt64`/`fmi3SetInt64` (FMI 3.0 §2.4.7.5), every other
    /// base type with the functions of its own name (Real: Float64, Integer: Int32).
    pub fn c_type3(self) -> BaseType {
        match self {
            Self::Enumeration => Self::Int64,
            t => t,
        }
    }

    /// [`Self::c_type3`] for an FMI 3.0 FMU, else [`Self::c_type`].
    pub fn c_type_in(self, fmi3: bool) -> BaseType {
        if fmi3 {
            self.c_type3()
        } else {
            self.c_type()
        }
    }

    /// The range of an integer type (`None` for the others): Integer is 32-bit.
    pub fn int_range(self) -> Option<(i128, i128)> {
        Some(match self {
            Self::Integer | Self::Enumeration => (i32::MIN as i128, i32::MAX as i128),
            Self::Int8 => (i8::MIN as i128, i8::MAX as i128),
            Self::UInt8 => (0, u8::MAX as i128),
            Self::Int16 => (i16::MIN as i128, i16::MAX as i128),
            Self::UInt16 => (0, u16::MAX as i128),
            Self::UInt32 => (0, u32::MAX as i128),
            Self::Int64 => (i64::MIN as i128, i64::MAX as i128),
            Self::UInt64 => (0, u64::MAX as i128),
            _ => return None,
        })
    }
}

/// The type element of a ScalarVariable with its attributes.
#[derive(Debug, Clone, PartialEq)]
pub enum VariableType {
    Real {
        declared_type: Option<String>,
        quantity: Option<String>,
        unit: Option<String>,
        display_unit: Option<String>,
        relative_quantity: Option<bool>,
        min: Option<f64>,
        max: Option<f64>,
        nominal: Option<f64>,
        unbounded: Option<bool>,
        start: Option<f64>,
        /// 1-based index of the state this variable is the derivative of.
        derivative: Option<u32>,
        reinit: Option<bool>,
    },
    Integer {
        declared_type: Option<String>,
        quantity: Option<String>,
        min: Option<i32>,
        max: Option<i32>,
        start: Option<i32>,
    },
    Boolean {
        declared_type: Option<String>,
        start: Option<bool>,
    },
    String {
        declared_type: Option<String>,
        start: Option<String>,
    },
    Enumeration {
        declared_type: String,
        quantity: Option<String>,
        min: Option<i32>,
        max: Option<i32>,
        start: Option<i32>,
    },
    /// FMI 3.0's `<Float32>` (the attributes of a Real; `start` is a 32-bit float).
    Float32 {
        declared_type: Option<String>,
        quantity: Option<String>,
        unit: Option<String>,
        display_unit: Option<String>,
        min: Option<f64>,
        max: Option<f64>,
        nominal: Option<f64>,
        start: Option<f32>,
    },
    /// FMI 3.0's integer types other than Int32 (`ty`: Int8, UInt8, Int16, UInt16, UInt32,
    /// Int64 or UInt64), their values widened to `i128`, which holds every one exactly.
    Int {
        ty: BaseType,
        declared_type: Option<String>,
        quantity: Option<String>,
        min: Option<i128>,
        max: Option<i128>,
        start: Option<i128>,
    },
    /// FMI 3.0's `<Binary>`: a byte string (start written in hex, FMI 3.0 §2.4.7.7).
    Binary {
        declared_type: Option<String>,
        mime_type: Option<String>,
        max_size: Option<u64>,
        start: Option<Vec<u8>>,
    },
}

impl VariableType {
    pub fn base_type(&self) -> BaseType {
        match self {
            Self::Real { .. } => BaseType::Real,
            Self::Integer { .. } => BaseType::Integer,
            Self::Boolean { .. } => BaseType::Boolean,
            Self::String { .. } => BaseType::String,
            Self::Enumeration { .. } => BaseType::Enumeration,
            Self::Float32 { .. } => BaseType::Float32,
            Self::Int { ty, .. } => *ty,
            Self::Binary { .. } => BaseType::Binary,
        }
    }

    /// Whether the variable has a `start` value.
    pub fn has_start(&self) -> bool {
        match self {
            Self::Real { start, .. } => start.is_some(),
            Self::Integer { start, .. } | Self::Enumeration { start, .. } => start.is_some(),
            Self::Boolean { start, .. } => start.is_some(),
            Self::String { start, .. } => start.is_some(),
            Self::Float32 { start, .. } => start.is_some(),
            Self::Int { start, .. } => start.is_some(),
            Self::Binary { start, .. } => start.is_some(),
        }
    }

    /// The unit of a Real or Float32 (its own, not the declared type's).
    pub fn unit(&self) -> Option<&str> {
        match self {
            Self::Real { unit, .. } | Self::Float32 { unit, .. } => unit.as_deref(),
            _ => None,
        }
    }

    /// The `displayUnit` attribute of a Real or Float32 (FMI 2.0 §2.2.7).
    pub fn display_unit(&self) -> Option<&str> {
        match self {
            Self::Real { display_unit, .. } | Self::Float32 { display_unit, .. } => {
                display_unit.as_deref()
            }
            _ => None,
        }
    }
}

/// One `<ScalarVariable>`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    pub name: String,
    pub value_reference: u32,
    pub description: Option<String>,
    pub causality: Causality,
    pub variability: Variability,
    pub initial: Option<Initial>,
    pub can_handle_multiple_set_per_time_instant: Option<bool>,
    pub kind: VariableType,
}

/// One `<Unknown>` of the ModelStructure: `index` is 1-based into ModelVariables.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Unknown {
    pub index: usize,
    /// `None`: the attribute is absent (depends on everything); `Some(vec![])`: on nothing.
    pub dependencies: Option<Vec<usize>>,
    pub dependencies_kind: Option<Vec<String>>,
}

/// `<ModelStructure>`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ModelStructure {
    pub outputs: Vec<Unknown>,
    pub derivatives: Vec<Unknown>,
    pub initial_unknowns: Vec<Unknown>,
}

/// `<CoSimulation>` capability flags (fmi2ModelDescription.xsd). Absent booleans are false.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CoSimulation {
    pub model_identifier: String,
    pub needs_execution_tool: bool,
    pub can_handle_variable_communication_step_size: bool,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
    pub can_run_asynchronuously: bool,
    pub can_be_instantiated_only_once_per_process: bool,
    pub can_not_use_memory_management_functions: bool,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
    pub provides_directional_derivative: bool,
}

/// `<ModelExchange>`: the importer only needs to know it is there.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelExchange {
    pub model_identifier: String,
}

/// `<BaseUnit>`: exponents of the SI base units, factor and offset.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BaseUnit {
    pub kg: i32,
    pub m: i32,
    pub s: i32,
    pub a: i32,
    pub k: i32,
    pub mol: i32,
    pub cd: i32,
    pub rad: i32,
    pub factor: f64,
    pub offset: f64,
}

impl BaseUnit {
    /// The SI exponents by their attribute names, in the XSD's order (kg, m, s, A, K, mol, cd,
    /// rad): what the writers of `<BaseUnit>` (and of SSP's `ssc:BaseUnit`) iterate over.
    pub fn exponents(&self) -> [(&'static str, i32); 8] {
        [
            ("kg", self.kg),
            ("m", self.m),
            ("s", self.s),
            ("A", self.a),
            ("K", self.k),
            ("mol", self.mol),
            ("cd", self.cd),
            ("rad", self.rad),
        ]
    }
}

/// `<DisplayUnit>` of a `<Unit>` (FMI 2.0 §2.2.2): a value shown in this unit is
/// `factor * value_unit + offset`; the FMI API always carries the value in the unit itself
/// (display units are for display only). The XSD defaults are factor 1, offset 0.
#[derive(Debug, Clone, PartialEq)]
pub struct DisplayUnit {
    pub name: String,
    pub factor: f64,
    pub offset: f64,
}

impl DisplayUnit {
    /// The value `x` (in the unit) as shown in this display unit (FMI 2.0 §2.2.2).
    pub fn display(&self, x: f64) -> f64 {
        self.factor * x + self.offset
    }
}

/// `<Unit>` of `<UnitDefinitions>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    pub name: String,
    pub base_unit: Option<BaseUnit>,
    /// Its `<DisplayUnit>`s, in file order.
    pub display_units: Vec<DisplayUnit>,
}

impl Unit {
    /// The display unit of this unit with this name, if any.
    pub fn display_unit(&self, name: &str) -> Option<&DisplayUnit> {
        self.display_units.iter().find(|d| d.name == name)
    }
}

/// `<Item>` of an Enumeration `<SimpleType>` (FMI 2.0 section 2.2.3: name and value).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnumerationItem {
    pub name: String,
    pub value: i32,
}

/// `<SimpleType>` of `<TypeDefinitions>` (only what an importer needs: name, base type, unit,
/// and the items of an Enumeration).
#[derive(Debug, Clone, PartialEq)]
pub struct SimpleType {
    pub name: String,
    pub base_type: BaseType,
    pub unit: Option<String>,
    /// The `<Item>`s of an Enumeration type, in file order (empty for the other types).
    pub items: Vec<EnumerationItem>,
}

/// `<DefaultExperiment>`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DefaultExperiment {
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
    pub step_size: Option<f64>,
}

/// `<fmiModelDescription>`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelDescription {
    pub fmi_version: String,
    pub model_name: String,
    pub guid: String,
    pub description: Option<String>,
    pub author: Option<String>,
    pub version: Option<String>,
    pub copyright: Option<String>,
    pub license: Option<String>,
    pub generation_tool: Option<String>,
    pub generation_date_and_time: Option<String>,
    pub variable_naming_convention: Option<String>,
    pub number_of_event_indicators: Option<u32>,
    pub co_simulation: Option<CoSimulation>,
    pub model_exchange: Option<ModelExchange>,
    pub unit_definitions: Vec<Unit>,
    pub type_definitions: Vec<SimpleType>,
    pub default_experiment: Option<DefaultExperiment>,
    pub model_variables: Vec<ScalarVariable>,
    pub model_structure: ModelStructure,
}

impl ModelDescription {
    /// The variable with this name, if any.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.model_variables.iter().find(|v| v.name == name)
    }

    /// The 1-based ModelVariables index of the variable with this name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.model_variables
            .iter()
            .position(|v| v.name == name)
            .map(|i| i + 1)
    }

    /// The type definition with this name, if any.
    pub fn simple_type(&self, name: &str) -> Option<&SimpleType> {
        self.type_definitions.iter().find(|t| t.name == name)
    }

    /// The unit definition with this name, if any.
    pub fn unit_definition(&self, name: &str) -> Option<&Unit> {
        self.unit_definitions.iter().find(|u| u.name == name)
    }

    /// The unit of a Real variable: its own `unit`, else that of its declared type.
    pub fn unit_of(&self, var: &ScalarVariable) -> Option<String> {
        if let Some(u) = var.kind.unit() {
            return Some(u.to_string());
        }
        let declared = match &var.kind {
            VariableType::Real { declared_type, .. }
            | VariableType::Float32 { declared_type, .. } => declared_type.as_deref()?,
            _ => return None,
        };
        self.type_definitions
            .iter()
            .find(|t| t.name == declared)
            .and_then(|t| t.unit.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::BaseType;

    #[test]
    fn an_enumeration_travels_as_an_integer_and_every_other_type_as_itself() {
        use BaseType::*;
        let all = [Real, Integer, Boolean, String, Enumeration];
        let c: Vec<BaseType> = all.iter().map(|b| b.c_type()).collect();
        assert_eq!(c, vec![Real, Integer, Boolean, String, Integer]);
    }
}
