//! Parses an FMI 2.0 `modelDescription.xml` into [`crate::description::ModelDescription`].
//!
//! Our own small reader on `quick-xml` rather than `fmi-schema` 0.8 (see the crate README for
//! why): the document is first read into a tiny element tree that remembers the line of every
//! element, then walked. Elements and attributes that the data model does not keep (vendor
//! annotations, `<Annotations>` of a variable, `<LogCategories>`, `<SourceFiles>`, ...) are
//! accepted and skipped, as the standard allows arbitrary XML in annotations.
//! Every error names the element and the line it is on.

use crate::description::{
    BaseType, BaseUnit, Causality, CoSimulation, DefaultExperiment, DisplayUnit, EnumerationItem,
    Initial, ModelDescription, ModelExchange, ModelStructure, ScalarVariable, SimpleType, Unit,
    Unknown, Variability, VariableType,
};
pub mod fmi3;

use quick_xml::events::{BytesStart, Event};
use quick_xml::reader::Reader;
use std::str::FromStr;

/// What went wrong while reading a model description; `line` is 1-based.
#[derive(Debug, thiserror::Error)]
pub enum XmlError {
    #[error("modelDescription.xml is not UTF-8: {0}")]
    NotUtf8(String),
    #[error("modelDescription.xml: malformed XML at line {line}: {message}")]
    Malformed { line: usize, message: String },
    #[error("modelDescription.xml: root element is <{found}>, expected <fmiModelDescription>")]
    WrongRoot { found: String },
    #[error(
        "modelDescription.xml line {line}: <{element}> lacks the required attribute '{attribute}'"
    )]
    MissingAttribute {
        line: usize,
        element: String,
        attribute: String,
    },
    #[error("modelDescription.xml line {line}: <{element}> attribute {attribute}=\"{value}\" is invalid: {reason}")]
    InvalidAttribute {
        line: usize,
        element: String,
        attribute: String,
        value: String,
        reason: String,
    },
    #[error("modelDescription.xml line {line}: <{element}>: {message}")]
    Invalid {
        line: usize,
        element: String,
        message: String,
    },
}

/// One element of the parsed tree.
#[derive(Debug)]
struct Elem {
    name: String,
    line: usize,
    attrs: Vec<(String, String)>,
    children: Vec<Elem>,
}

impl Elem {
    fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn required(&self, key: &str) -> Result<&str, XmlError> {
        self.attr(key).ok_or_else(|| XmlError::MissingAttribute {
            line: self.line,
            element: self.name.clone(),
            attribute: key.to_string(),
        })
    }

    fn invalid(&self, key: &str, value: &str, reason: impl Into<String>) -> XmlError {
        XmlError::InvalidAttribute {
            line: self.line,
            element: self.name.clone(),
            attribute: key.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    fn parsed<T: FromStr>(&self, key: &str, what: &str) -> Result<Option<T>, XmlError> {
        match self.attr(key) {
            None => Ok(None),
            Some(v) => v
                .trim()
                .parse::<T>()
                .map(Some)
                .map_err(|_| self.invalid(key, v, format!("expected {what}"))),
        }
    }

    fn real(&self, key: &str) -> Result<Option<f64>, XmlError> {
        match self.attr(key) {
            None => Ok(None),
            Some(v) => parse_real(v).map(Some).ok_or_else(|| {
                self.invalid(
                    key,
                    v,
                    "expected a real number within the range of a double (or INF, -INF, NaN)",
                )
            }),
        }
    }

    fn boolean(&self, key: &str) -> Result<Option<bool>, XmlError> {
        match self.attr(key) {
            None => Ok(None),
            Some(v) => match v.trim() {
                "true" | "1" => Ok(Some(true)),
                "false" | "0" => Ok(Some(false)),
                _ => Err(self.invalid(key, v, "expected true or false")),
            },
        }
    }

    fn child(&self, name: &str) -> Option<&Elem> {
        self.children.iter().find(|c| c.name == name)
    }

    fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Elem> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }
}

/// xs:double as written by tools: also `INF`, `-INF`, `NaN`.
fn parse_real(v: &str) -> Option<f64> {
    match v.trim() {
        "INF" => Some(f64::INFINITY),
        "-INF" => Some(f64::NEG_INFINITY),
        "NaN" => Some(f64::NAN),
        // A numeral beyond the range of a double (`1e999`) is not silently infinity.
        t => t.parse().ok().filter(|x: &f64| x.is_finite()),
    }
}

fn line_of(text: &str, pos: usize) -> usize {
    Lines::default().at(text, pos)
}

/// Line numbers of increasing byte positions in linear time overall: counts the newlines
/// from the last position asked for only (a position before it counts from the start
/// again, which only error paths do).
#[derive(Default)]
struct Lines {
    pos: usize,
    line: usize,
    /// Bytes scanned so far (what the linear-time test counts).
    scanned: usize,
}

impl Lines {
    fn at(&mut self, text: &str, pos: usize) -> usize {
        let end = pos.min(text.len());
        if end < self.pos {
            *self = Lines {
                scanned: self.scanned,
                ..Lines::default()
            };
        }
        let chunk = &text.as_bytes()[self.pos..end];
        self.line += chunk.iter().filter(|&&b| b == b'\n').count();
        self.scanned += chunk.len();
        self.pos = end;
        self.line + 1
    }
}

/// The deepest element nesting a model description may have (an FMI 2.0 description needs
/// fewer than 10 levels); deeper documents are refused with an error instead of a tree whose
/// recursive drop could overflow the stack.
pub const MAX_DEPTH: usize = 256;

fn local<N: AsRef<[u8]> + ?Sized>(name: &N) -> String {
    let s = String::from_utf8_lossy(name.as_ref());
    match s.rsplit_once(':') {
        Some((_, l)) => l.to_string(),
        None => s.into_owned(),
    }
}

fn open(e: &BytesStart, line: usize, text: &str) -> Result<Elem, XmlError> {
    let name = local(e.name().as_ref());
    let mut attrs = Vec::new();
    for a in e.attributes() {
        let a = a.map_err(|err| XmlError::Malformed {
            line,
            message: format!("in <{name}>: {err}"),
        })?;
        let value = a
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map_err(|err| XmlError::Malformed {
                line,
                message: format!("in <{name}>: {err}"),
            })?;
        attrs.push((local(a.key.as_ref()), value.into_owned()));
    }
    let _ = text;
    Ok(Elem {
        name,
        line,
        attrs,
        children: Vec::new(),
    })
}

fn read_tree(text: &str) -> Result<Elem, XmlError> {
    read_tree_counting(text).0
}

/// [`read_tree`], and the number of bytes scanned for line numbers.
fn read_tree_counting(text: &str) -> (Result<Elem, XmlError>, usize) {
    let mut lines = Lines::default();
    let r = read_tree_with(text, &mut lines);
    (r, lines.scanned)
}

fn read_tree_with(text: &str, lines: &mut Lines) -> Result<Elem, XmlError> {
    let mut reader = Reader::from_str(text);
    let mut stack: Vec<Elem> = Vec::new();
    let mut root: Option<Elem> = None;
    loop {
        let before = reader.buffer_position() as usize;
        let ev = reader.read_event().map_err(|e| XmlError::Malformed {
            line: line_of(text, reader.error_position() as usize),
            message: e.to_string(),
        })?;
        // `before` may sit on whitespace preceding the tag; the tag's own line is what matters.
        let tag_pos = text[before.min(text.len())..]
            .find('<')
            .map_or(before, |i| before + i);
        let line = lines.at(text, tag_pos);
        match ev {
            Event::Start(e) => {
                if stack.len() >= MAX_DEPTH {
                    return Err(XmlError::Malformed {
                        line,
                        message: format!(
                            "elements are nested more than {MAX_DEPTH} deep (<{}>)",
                            local(e.name().as_ref())
                        ),
                    });
                }
                stack.push(open(&e, line, text)?)
            }
            Event::Empty(e) => {
                let el = open(&e, line, text)?;
                match stack.last_mut() {
                    Some(parent) => parent.children.push(el),
                    None if root.is_none() => root = Some(el),
                    None => {
                        return Err(XmlError::Malformed {
                            line,
                            message: "more than one root element".into(),
                        })
                    }
                }
            }
            Event::End(_) => {
                let el = stack.pop().ok_or_else(|| XmlError::Malformed {
                    line,
                    message: "closing tag without opening tag".into(),
                })?;
                match stack.last_mut() {
                    Some(parent) => parent.children.push(el),
                    None if root.is_none() => root = Some(el),
                    None => {
                        return Err(XmlError::Malformed {
                            line,
                            message: "more than one root element".into(),
                        })
                    }
                }
            }
            Event::Text(t)
                if stack.is_empty()
                    && !AsRef::<[u8]>::as_ref(&*t)
                        .iter()
                        .all(u8::is_ascii_whitespace) =>
            {
                return Err(XmlError::Malformed {
                    line,
                    message: "text outside the root element".into(),
                });
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if let Some(open) = stack.last() {
        return Err(XmlError::Malformed {
            line: line_of(text, text.len()),
            message: format!(
                "unexpected end of file: <{}> opened at line {} is not closed",
                open.name, open.line
            ),
        });
    }
    root.ok_or_else(|| XmlError::Malformed {
        line: 1,
        message: "no root element".into(),
    })
}

/// Parses the bytes of a `modelDescription.xml`.
pub fn parse_model_description_bytes(bytes: &[u8]) -> Result<ModelDescription, XmlError> {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let text = std::str::from_utf8(bytes).map_err(|e| XmlError::NotUtf8(e.to_string()))?;
    parse_model_description(text)
}

thread_local! {
    static PARSES: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// How many model descriptions [`parse_model_description`] has parsed on the calling thread
/// (a test hook: the master parses each FMU's description once per run, and its tests count).
#[doc(hidden)]
pub fn parses_on_this_thread() -> u64 {
    PARSES.with(|c| c.get())
}

/// Parses the text of a `modelDescription.xml` (FMI 3.0 ones with
/// [`fmi3::parse_model_description3`]).
pub fn parse_model_description(text: &str) -> Result<ModelDescription, XmlError> {
    PARSES.with(|c| c.set(c.get() + 1));
    let root = read_tree(text)?;
    if root.name != "fmiModelDescription" {
        return Err(XmlError::WrongRoot { found: root.name });
    }
    let fmi_version = root.required("fmiVersion")?.to_string();
    if fmi_version.starts_with("3.") {
        return fmi3::parse_model_description3(text);
    }
    if !fmi_version.starts_with("2.") {
        return Err(root.invalid(
            "fmiVersion",
            &fmi_version,
            "this importer reads FMI 2.0 and FMI 3.0 model descriptions",
        ));
    }
    let mut md = read_header(&root, fmi_version, "guid")?;
    md.number_of_event_indicators = root.parsed("numberOfEventIndicators", "an unsigned int")?;
    if let Some(cs) = root.child("CoSimulation") {
        md.co_simulation = Some(read_co_simulation(cs)?);
    }
    if md.co_simulation.is_none() && md.model_exchange.is_none() {
        return Err(XmlError::Invalid {
            line: root.line,
            element: root.name.clone(),
            message: "neither <CoSimulation> nor <ModelExchange> is present".into(),
        });
    }
    if let Some(types) = root.child("TypeDefinitions") {
        for t in types.children_named("SimpleType") {
            md.type_definitions.push(read_simple_type(t)?);
        }
    }
    let vars = root
        .child("ModelVariables")
        .ok_or_else(|| XmlError::Invalid {
            line: root.line,
            element: root.name.clone(),
            message: "required element <ModelVariables> is missing".into(),
        })?;
    for v in vars.children_named("ScalarVariable") {
        let var = read_variable(v)?;
        check_display_unit(&md, &var, v)?;
        md.model_variables.push(var);
    }
    let ms = root
        .child("ModelStructure")
        .ok_or_else(|| XmlError::Invalid {
            line: root.line,
            element: root.name.clone(),
            message: "required element <ModelStructure> is missing".into(),
        })?;
    let n = md.model_variables.len();
    md.model_structure = ModelStructure {
        outputs: read_unknowns(ms, "Outputs", n)?,
        derivatives: read_unknowns(ms, "Derivatives", n)?,
        initial_unknowns: read_unknowns(ms, "InitialUnknowns", n)?,
    };
    check_outputs_listed(&md, ms)?;
    Ok(md)
}

/// What FMI 2.0 and FMI 3.0 write alike: the root's attributes (the GUID in `guid_attr`:
/// FMI 2.0's `guid`, FMI 3.0's `instantiationToken`), `<ModelExchange>`, `<UnitDefinitions>`
/// and `<DefaultExperiment>`.
fn read_header(
    root: &Elem,
    fmi_version: String,
    guid_attr: &str,
) -> Result<ModelDescription, XmlError> {
    let text = |k: &str| root.attr(k).map(str::to_string);
    let mut md = ModelDescription {
        fmi_version,
        model_name: root.required("modelName")?.to_string(),
        guid: root.required(guid_attr)?.to_string(),
        description: text("description"),
        author: text("author"),
        version: text("version"),
        copyright: text("copyright"),
        license: text("license"),
        generation_tool: text("generationTool"),
        generation_date_and_time: text("generationDateAndTime"),
        variable_naming_convention: text("variableNamingConvention"),
        ..Default::default()
    };
    if let Some(me) = root.child("ModelExchange") {
        md.model_exchange = Some(ModelExchange {
            model_identifier: me.required("modelIdentifier")?.to_string(),
        });
    }
    if let Some(units) = root.child("UnitDefinitions") {
        for u in units.children_named("Unit") {
            md.unit_definitions.push(read_unit(u)?);
        }
    }
    if let Some(de) = root.child("DefaultExperiment") {
        md.default_experiment = Some(DefaultExperiment {
            start_time: de.real("startTime")?,
            stop_time: de.real("stopTime")?,
            tolerance: de.real("tolerance")?,
            step_size: de.real("stepSize")?,
        });
    }
    Ok(md)
}

/// An `<Unknown>` (FMI 2.0) or `<Output>`-like element (FMI 3.0) with its `dependenciesKind`,
/// which must have as many entries as `dependencies` when both are given.
fn unknown(u: &Elem, index: usize, dependencies: Option<Vec<usize>>) -> Result<Unknown, XmlError> {
    let dependencies_kind = u
        .attr("dependenciesKind")
        .map(|k| k.split_whitespace().map(str::to_string).collect::<Vec<_>>());
    if let (Some(d), Some(k)) = (&dependencies, &dependencies_kind) {
        if d.len() != k.len() {
            return Err(XmlError::Invalid {
                line: u.line,
                element: u.name.clone(),
                message: format!(
                    "dependencies has {} entries but dependenciesKind has {}",
                    d.len(),
                    k.len()
                ),
            });
        }
    }
    Ok(Unknown {
        index,
        dependencies,
        dependencies_kind,
    })
}

/// FMI 2.0.3 §2.2.8: `<ModelStructure><Outputs>` lists exactly the variables with
/// causality="output" (each once); an empty or missing `<Outputs>` while outputs exist, or a
/// listed variable that is not an output, is refused (the importer takes the output
/// dependencies from there).
fn check_outputs_listed(md: &ModelDescription, ms: &Elem) -> Result<(), XmlError> {
    let line = ms.child("Outputs").map_or(ms.line, |o| o.line);
    let invalid = |message: String| {
        XmlError::Invalid {
        line,
        element: "Outputs".into(),
        message: format!("{message} (FMI 2.0.3 §2.2.8: <Outputs> lists every variable with causality=\"output\", and only those)"),
    }
    };
    let mut listed = vec![false; md.model_variables.len()];
    for u in &md.model_structure.outputs {
        let v = &md.model_variables[u.index - 1];
        if v.causality != Causality::Output {
            return Err(invalid(format!(
                "index {} is variable '{}' with causality=\"{}\"",
                u.index,
                v.name,
                v.causality.as_str()
            )));
        }
        if std::mem::replace(&mut listed[u.index - 1], true) {
            return Err(invalid(format!("variable '{}' is listed twice", v.name)));
        }
    }
    let missing: Vec<&str> = md
        .model_variables
        .iter()
        .zip(&listed)
        .filter(|(v, l)| v.causality == Causality::Output && !**l)
        .map(|(v, _)| v.name.as_str())
        .collect();
    if !missing.is_empty() {
        let names: Vec<String> = missing.iter().map(|m| format!("'{m}'")).collect();
        return Err(invalid(format!(
            "{} with causality=\"output\" not listed: {}",
            if missing.len() > 1 {
                "variables"
            } else {
                "a variable"
            },
            names.join(", ")
        )));
    }
    Ok(())
}

fn read_co_simulation(cs: &Elem) -> Result<CoSimulation, XmlError> {
    let b = |k: &str| cs.boolean(k).map(|v| v.unwrap_or(false));
    Ok(CoSimulation {
        model_identifier: cs.required("modelIdentifier")?.to_string(),
        needs_execution_tool: b("needsExecutionTool")?,
        can_handle_variable_communication_step_size: b("canHandleVariableCommunicationStepSize")?,
        can_interpolate_inputs: b("canInterpolateInputs")?,
        max_output_derivative_order: cs
            .parsed("maxOutputDerivativeOrder", "an unsigned int")?
            .unwrap_or(0),
        can_run_asynchronuously: b("canRunAsynchronuously")?,
        can_be_instantiated_only_once_per_process: b("canBeInstantiatedOnlyOncePerProcess")?,
        can_not_use_memory_management_functions: b("canNotUseMemoryManagementFunctions")?,
        can_get_and_set_fmu_state: b("canGetAndSetFMUstate")?,
        can_serialize_fmu_state: b("canSerializeFMUstate")?,
        provides_directional_derivative: b("providesDirectionalDerivative")?,
    })
}

fn read_unit(u: &Elem) -> Result<Unit, XmlError> {
    let base_unit = match u.child("BaseUnit") {
        None => None,
        Some(b) => {
            let i = |k: &str| b.parsed::<i32>(k, "an int").map(|v| v.unwrap_or(0));
            Some(BaseUnit {
                kg: i("kg")?,
                m: i("m")?,
                s: i("s")?,
                a: i("A")?,
                k: i("K")?,
                mol: i("mol")?,
                cd: i("cd")?,
                rad: i("rad")?,
                factor: b.real("factor")?.unwrap_or(1.0),
                offset: b.real("offset")?.unwrap_or(0.0),
            })
        }
    };
    let mut display_units = Vec::new();
    for d in u.children_named("DisplayUnit") {
        display_units.push(DisplayUnit {
            name: d.required("name")?.to_string(),
            factor: d.real("factor")?.unwrap_or(1.0),
            offset: d.real("offset")?.unwrap_or(0.0),
        });
    }
    Ok(Unit {
        name: u.required("name")?.to_string(),
        base_unit,
        display_units,
    })
}

/// FMI 2.0 §2.2.7: the `displayUnit` of a Real must be one of the `<DisplayUnit>`s that
/// `<UnitDefinitions>` gives its unit (its own `unit`, else its declared type's, §2.2.3); a
/// `displayUnit` without a unit, or naming no DisplayUnit of the unit, is refused with the
/// variable, the unit and the display unit named.
fn check_display_unit(
    md: &ModelDescription,
    var: &ScalarVariable,
    el: &Elem,
) -> Result<(), XmlError> {
    let Some(display) = var.kind.display_unit() else {
        return Ok(());
    };
    let invalid = |message: String| {
        XmlError::Invalid {
        line: el.line,
        element: el.name.clone(),
        message: format!(
            "variable '{}': {message} (FMI 2.0 §2.2.7: a displayUnit names a <DisplayUnit> of the variable's unit in <UnitDefinitions>)",
            var.name
        ),
    }
    };
    let Some(unit) = md.unit_of(var) else {
        return Err(invalid(format!(
            "displayUnit=\"{display}\" is given but the variable has no unit"
        )));
    };
    match md.unit_definition(&unit) {
        None => Err(invalid(format!(
            "displayUnit=\"{display}\": unit '{unit}' has no <Unit> definition"
        ))),
        Some(u) if u.display_unit(display).is_none() => {
            let known: Vec<&str> = u.display_units.iter().map(|d| d.name.as_str()).collect();
            Err(invalid(format!(
                "displayUnit=\"{display}\" is not a display unit of unit '{unit}' (it has {})",
                if known.is_empty() {
                    "none".to_string()
                } else {
                    known.join(", ")
                }
            )))
        }
        Some(_) => Ok(()),
    }
}

const TYPE_ELEMENTS: [(&str, BaseType); 5] = [
    ("Real", BaseType::Real),
    ("Integer", BaseType::Integer),
    ("Boolean", BaseType::Boolean),
    ("String", BaseType::String),
    ("Enumeration", BaseType::Enumeration),
];

fn type_element(parent: &Elem) -> Result<(&Elem, BaseType), XmlError> {
    parent
        .children
        .iter()
        .find_map(|c| {
            TYPE_ELEMENTS
                .iter()
                .find(|(n, _)| *n == c.name)
                .map(|(_, t)| (c, *t))
        })
        .ok_or_else(|| XmlError::Invalid {
            line: parent.line,
            element: parent.name.clone(),
            message: format!(
                "no type element (Real, Integer, Boolean, String or Enumeration){}",
                parent
                    .attr("name")
                    .map(|n| format!(" in '{n}'"))
                    .unwrap_or_default()
            ),
        })
}

/// The `<Item>` children of an enumeration type element (FMI 2.0's `<Enumeration>`, FMI 3.0's
/// `<EnumerationType>`).
fn enumeration_items(el: &Elem) -> Result<Vec<EnumerationItem>, XmlError> {
    el.children_named("Item")
        .map(|i| {
            let v = i.required("value")?;
            Ok(EnumerationItem {
                name: i.required("name")?.to_string(),
                value: v
                    .trim()
                    .parse()
                    .map_err(|_| i.invalid("value", v, "expected an int"))?,
            })
        })
        .collect()
}

fn read_simple_type(t: &Elem) -> Result<SimpleType, XmlError> {
    let (el, base_type) = type_element(t)?;
    let items = if base_type == BaseType::Enumeration {
        enumeration_items(el)?
    } else {
        Vec::new()
    };
    Ok(SimpleType {
        name: t.required("name")?.to_string(),
        base_type,
        unit: el.attr("unit").map(str::to_string),
        items,
    })
}

/// A variable element's attributes that FMI 2.0 and 3.0 share: name, value reference,
/// causality, variability (`default_variability` when absent) and initial.
struct VariableHead {
    name: String,
    value_reference: u32,
    causality: Causality,
    variability: Variability,
    initial: Option<Initial>,
}

fn read_variable_head(
    v: &Elem,
    default_variability: Variability,
) -> Result<VariableHead, XmlError> {
    let name = v.required("name")?.to_string();
    let vr_text = v.required("valueReference")?;
    let value_reference = vr_text
        .trim()
        .parse::<u32>()
        .map_err(|_| v.invalid("valueReference", vr_text, "expected an unsigned int"))?;
    let causality = match v.attr("causality") {
        None => Causality::Local,
        Some(c) => Causality::parse(c).ok_or_else(|| v.invalid("causality", c, "unknown"))?,
    };
    let variability = match v.attr("variability") {
        None => default_variability,
        Some(c) => Variability::parse(c).ok_or_else(|| v.invalid("variability", c, "unknown"))?,
    };
    let initial = match v.attr("initial") {
        None => None,
        Some(c) => Some(Initial::parse(c).ok_or_else(|| v.invalid("initial", c, "unknown"))?),
    };
    Ok(VariableHead {
        name,
        value_reference,
        causality,
        variability,
        initial,
    })
}

/// The variable of element `v` from its shared attributes and its type's `kind`, once the
/// combination of initial and start is checked.
fn finish_variable(
    v: &Elem,
    h: VariableHead,
    kind: VariableType,
) -> Result<ScalarVariable, XmlError> {
    check_initial_and_start(v, &h.name, h.causality, h.variability, h.initial, &kind)?;
    Ok(ScalarVariable {
        name: h.name,
        value_reference: h.value_reference,
        description: v.attr("description").map(str::to_string),
        causality: h.causality,
        variability: h.variability,
        initial: h.initial,
        can_handle_multiple_set_per_time_instant: v
            .boolean("canHandleMultipleSetPerTimeInstant")?,
        kind,
    })
}

fn read_variable(v: &Elem) -> Result<ScalarVariable, XmlError> {
    let head = read_variable_head(v, Variability::Continuous)?;
    let (el, base) = type_element(v)?;
    let string_start = el.attr("start").map(str::to_string);
    let kind = read_kind(el, base, string_start)?;
    finish_variable(v, head, kind)
}

/// An integer attribute of the integer type `ty`, checked against its range.
fn int_attr(el: &Elem, key: &str, ty: BaseType) -> Result<Option<i128>, XmlError> {
    let Some(v) = el.attr(key) else {
        return Ok(None);
    };
    let (lo, hi) = ty.int_range().unwrap_or((i128::MIN, i128::MAX));
    match v.trim().parse::<i128>() {
        Ok(x) if (lo..=hi).contains(&x) => Ok(Some(x)),
        _ => Err(el.invalid(
            key,
            v,
            format!("expected an integer of type {} ({lo}..={hi})", ty.as_str()),
        )),
    }
}

/// A hex-encoded byte string (FMI 3.0's Binary start, `xs:hexBinary`).
fn hex_bytes(el: &Elem, text: &str) -> Result<Vec<u8>, XmlError> {
    let t = text.trim();
    let bad = || el.invalid("value", text, "expected an even number of hex digits");
    if !t.len().is_multiple_of(2) || !t.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(bad());
    }
    (0..t.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&t[i..i + 2], 16).map_err(|_| bad()))
        .collect()
}

/// The type attributes of a variable: on FMI 2.0's type element (`<Real .../>`), on FMI 3.0's
/// variable element itself (the same attribute names); a String's (or Binary's) start is
/// given, as the two versions write it differently (FMI 3.0: a `<Start value="..."/>` child,
/// hex digits for a Binary).
fn read_kind(
    el: &Elem,
    base: BaseType,
    string_start: Option<String>,
) -> Result<VariableType, XmlError> {
    let declared_type = el.attr("declaredType").map(str::to_string);
    Ok(match base {
        BaseType::Float32 => VariableType::Float32 {
            declared_type,
            quantity: el.attr("quantity").map(str::to_string),
            unit: el.attr("unit").map(str::to_string),
            display_unit: el.attr("displayUnit").map(str::to_string),
            min: el.real("min")?,
            max: el.real("max")?,
            nominal: el.real("nominal")?,
            start: match el.attr("start") {
                None => None,
                Some(v) => Some(v.trim().parse::<f32>().map_err(|_| {
                    el.invalid("start", v, "expected a 32-bit floating-point number")
                })?),
            },
        },
        ty @ (BaseType::Int8
        | BaseType::UInt8
        | BaseType::Int16
        | BaseType::UInt16
        | BaseType::UInt32
        | BaseType::Int64
        | BaseType::UInt64) => VariableType::Int {
            ty,
            declared_type,
            quantity: el.attr("quantity").map(str::to_string),
            min: int_attr(el, "min", ty)?,
            max: int_attr(el, "max", ty)?,
            start: int_attr(el, "start", ty)?,
        },
        BaseType::Binary => VariableType::Binary {
            declared_type,
            mime_type: el.attr("mimeType").map(str::to_string),
            max_size: el.parsed("maxSize", "an unsigned int")?,
            start: string_start.map(|t| hex_bytes(el, &t)).transpose()?,
        },
        BaseType::Real => VariableType::Real {
            declared_type,
            quantity: el.attr("quantity").map(str::to_string),
            unit: el.attr("unit").map(str::to_string),
            display_unit: el.attr("displayUnit").map(str::to_string),
            relative_quantity: el.boolean("relativeQuantity")?,
            min: el.real("min")?,
            max: el.real("max")?,
            nominal: el.real("nominal")?,
            unbounded: el.boolean("unbounded")?,
            start: el.real("start")?,
            derivative: el.parsed("derivative", "an unsigned int")?,
            reinit: el.boolean("reinit")?,
        },
        BaseType::Integer => VariableType::Integer {
            declared_type,
            quantity: el.attr("quantity").map(str::to_string),
            min: el.parsed("min", "an int")?,
            max: el.parsed("max", "an int")?,
            start: el.parsed("start", "an int")?,
        },
        BaseType::Boolean => VariableType::Boolean {
            declared_type,
            start: el.boolean("start")?,
        },
        BaseType::String => VariableType::String {
            declared_type,
            start: string_start,
        },
        BaseType::Enumeration => VariableType::Enumeration {
            declared_type: el.required("declaredType")?.to_string(),
            quantity: el.attr("quantity").map(str::to_string),
            min: el.parsed("min", "an int")?,
            max: el.parsed("max", "an int")?,
            start: el.parsed("start", "an int")?,
        },
    })
}

/// The rules of FMI 2.0.3 §2.2.7 on `initial` and `start` that an importer relies on:
/// `initial` must be one the causality/variability combination allows (a `parameter` is
/// always `exact`; `calculated` is for `calculatedParameter`, `local` and `output`), and a
/// variable whose (explicit or default) `initial` is `exact` or `approx`, and every `input`,
/// must have a `start` value. A Real `start` must be finite.
fn check_initial_and_start(
    v: &Elem,
    name: &str,
    causality: Causality,
    variability: Variability,
    initial: Option<Initial>,
    kind: &VariableType,
) -> Result<(), XmlError> {
    use Causality as C;
    use Initial as I;
    use Variability as V;
    let fixed = matches!(variability, V::Fixed | V::Tunable);
    // (allowed values, the default) per FMI 2.0.3 §2.2.7 (the table of `initial`).
    let (allowed, default): (&[Initial], Option<Initial>) = match causality {
        C::Parameter => (&[I::Exact], Some(I::Exact)),
        C::CalculatedParameter => (&[I::Calculated, I::Approx], Some(I::Calculated)),
        C::Local | C::Output if variability == V::Constant => (&[I::Exact], Some(I::Exact)),
        C::Local if fixed => (&[I::Calculated, I::Approx], Some(I::Calculated)),
        C::Local | C::Output => (&[I::Calculated, I::Exact, I::Approx], Some(I::Calculated)),
        // Inputs and the independent variable have no `initial` (an input's start is required).
        C::Input | C::Independent => (&[], None),
    };
    let invalid = |message: String| XmlError::Invalid {
        line: v.line,
        element: v.name.clone(),
        message: format!("variable '{name}': {message} (FMI 2.0.3 §2.2.7)"),
    };
    if let Some(i) = initial {
        if !allowed.is_empty() && !allowed.contains(&i) {
            let list: Vec<&str> = allowed.iter().map(|a| a.as_str()).collect();
            return Err(invalid(format!(
                "initial=\"{}\" is not allowed for causality=\"{}\" with variability=\"{}\" (allowed: {})",
                i.as_str(),
                causality.as_str(),
                variability.as_str(),
                list.join(", ")
            )));
        }
    }
    let effective = initial.or(default);
    let needs_start =
        causality == C::Input || matches!(effective, Some(I::Exact) | Some(I::Approx));
    let start_real = match kind {
        VariableType::Real { start, .. } => Some(*start),
        _ => None,
    };
    let has_start = kind.has_start();
    if needs_start && !has_start {
        return Err(invalid(format!(
            "causality=\"{}\"{} requires a start value, and there is none",
            causality.as_str(),
            effective
                .map(|i| format!(" with initial=\"{}\"", i.as_str()))
                .unwrap_or_default()
        )));
    }
    if let Some(Some(x)) = start_real {
        if !x.is_finite() {
            return Err(invalid(format!("start = {x} is not a finite number")));
        }
    }
    Ok(())
}

fn index_list(el: &Elem, key: &str, n: usize) -> Result<Option<Vec<usize>>, XmlError> {
    let Some(text) = el.attr(key) else {
        return Ok(None);
    };
    let mut out = Vec::new();
    for tok in text.split_whitespace() {
        let i: usize = tok
            .parse()
            .map_err(|_| el.invalid(key, text, format!("'{tok}' is not an index")))?;
        if i == 0 || i > n {
            return Err(el.invalid(
                key,
                text,
                format!("index {i} is outside 1..={n} (ModelVariables)"),
            ));
        }
        out.push(i);
    }
    Ok(Some(out))
}

fn read_unknowns(ms: &Elem, section: &str, n: usize) -> Result<Vec<Unknown>, XmlError> {
    let Some(sec) = ms.child(section) else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for u in sec.children_named("Unknown") {
        let text = u.required("index")?;
        let index: usize = text
            .trim()
            .parse()
            .map_err(|_| u.invalid("index", text, "expected an unsigned int"))?;
        if index == 0 || index > n {
            return Err(u.invalid("index", text, format!("outside 1..={n} (ModelVariables)")));
        }
        let dependencies = index_list(u, "dependencies", n)?;
        out.push(unknown(u, index, dependencies)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const FULL: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{abc}" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="M"/>
  <CoSimulation modelIdentifier="M" canGetAndSetFMUstate="true" canHandleVariableCommunicationStepSize="true">
    <SourceFiles><File name="m.c"/></SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="rad"><BaseUnit rad="1"/><DisplayUnit name="deg" factor="57.29577951308232"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Angle"><Real quantity="Angle" unit="rad"/></SimpleType>
    <SimpleType name="Mode"><Enumeration><Item name="a" value="1"/><Item name="b" value="2"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <LogCategories><Category name="logAll"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="1e-3"/>
  <VendorAnnotations>
    <Tool name="X"><anything deep="1"><inner>text &amp; more</inner></anything></Tool>
  </VendorAnnotations>
  <ModelVariables>
    <ScalarVariable name="q" valueReference="0" causality="output" canHandleMultipleSetPerTimeInstant="false">
      <Real declaredType="Angle" start="0.5"/>
      <Annotations><Tool name="Y"><z/></Tool></Annotations>
    </ScalarVariable>
    <ScalarVariable name="tau" valueReference="1" causality="input"><Real unit="N.m" start="0"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="2" causality="parameter" variability="fixed"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
    <ScalarVariable name="on" valueReference="3" causality="parameter" variability="tunable"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="4" causality="parameter" variability="fixed"><String start="x&lt;y"/></ScalarVariable>
    <ScalarVariable name="big" valueReference="5"><Real max="INF"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1" dependencies="" /></Outputs>
    <Derivatives/>
    <InitialUnknowns/>
  </ModelStructure>
</fmiModelDescription>
"#;

    /// FULL with one replacement, which must be present.
    fn variant(from: &str, to: &str) -> String {
        assert!(FULL.contains(from), "{from}");
        FULL.replacen(from, to, 1)
    }

    fn refused(text: &str) -> String {
        match parse_model_description(text) {
            Ok(_) => panic!("accepted"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn refuses_what_fmi_2_forbids_for_initial_and_start() {
        // A parameter is always initial="exact" (FMI 2.0.3 §2.2.7).
        let t = refused(&variant(
            r#"name="mode" valueReference="2" causality="parameter" variability="fixed""#,
            r#"name="mode" valueReference="2" causality="parameter" variability="fixed" initial="calculated""#,
        ));
        assert!(
            t.contains("'mode'")
                && t.contains(r#"initial="calculated" is not allowed"#)
                && t.contains("line 26"),
            "{t}"
        );
        // A parameter (initial exact) and an input need a start value.
        let t = refused(&variant(r#"<Boolean start="true"/>"#, "<Boolean/>"));
        assert!(
            t.contains("'on'") && t.contains("requires a start value"),
            "{t}"
        );
        let t = refused(&variant(
            r#"<Real unit="N.m" start="0"/>"#,
            r#"<Real unit="N.m"/>"#,
        ));
        assert!(
            t.contains("'tau'") && t.contains("causality=\"input\""),
            "{t}"
        );
        // A numeral beyond the range of a double, and a non-finite start.
        let t = refused(&variant(r#"start="0.5""#, r#"start="1e999""#));
        assert!(
            t.contains("1e999") && t.contains("range of a double"),
            "{t}"
        );
        let t = refused(&variant(r#"start="0.5""#, r#"start="INF""#));
        assert!(
            t.contains("'q'") && t.contains("not a finite number"),
            "{t}"
        );
        // Explicit INF stays allowed where it means "unbounded".
        assert!(parse_model_description(FULL).is_ok());
    }

    #[test]
    fn refuses_outputs_that_model_structure_does_not_list() {
        let t = refused(&variant(
            r#"<Outputs><Unknown index="1" dependencies="" /></Outputs>"#,
            "<Outputs/>",
        ));
        assert!(
            t.contains("'q'") && t.contains("not listed") && t.contains("§2.2.8"),
            "{t}"
        );
        let t = refused(&variant(
            r#"<Outputs><Unknown index="1" dependencies="" /></Outputs>"#,
            "",
        ));
        assert!(t.contains("'q'") && t.contains("not listed"), "{t}");
        let t = refused(&variant(
            r#"<Unknown index="1" dependencies="" />"#,
            r#"<Unknown index="1" dependencies="" /><Unknown index="2"/>"#,
        ));
        assert!(
            t.contains("'tau'") && t.contains("causality=\"input\""),
            "{t}"
        );
    }

    #[test]
    fn reads_display_units_and_a_display_unit_of_the_declared_types_unit() {
        let md = parse_model_description(FULL).expect("valid");
        let rad = md.unit_definition("rad").expect("rad");
        assert_eq!(
            rad.display_units,
            [DisplayUnit {
                name: "deg".into(),
                factor: 57.29577951308232,
                offset: 0.0
            }]
        );
        assert!(md
            .unit_definition("N.m")
            .expect("N.m")
            .display_units
            .is_empty());
        // q's unit comes from its declared type Angle (rad), which has deg.
        let text = variant(
            r#"<Real declaredType="Angle" start="0.5"/>"#,
            r#"<Real declaredType="Angle" displayUnit="deg" start="0.5"/>"#,
        );
        let md = parse_model_description(&text).expect("deg is a display unit of rad");
        let q = md.variable("q").expect("q");
        assert_eq!(q.kind.display_unit(), Some("deg"));
        let shown = md
            .unit_definition("rad")
            .and_then(|u| u.display_unit("deg"))
            .map(|d| d.display(std::f64::consts::FRAC_PI_2));
        assert_eq!(shown, Some(90.0));
    }

    #[test]
    fn a_display_unit_the_unit_does_not_define_is_refused_naming_variable_and_unit() {
        let e = refused(&variant(
            r#"<Real declaredType="Angle" start="0.5"/>"#,
            r#"<Real declaredType="Angle" displayUnit="grad" start="0.5"/>"#,
        ));
        assert!(
            e.contains("variable 'q'")
                && e.contains(
                    r#"displayUnit="grad" is not a display unit of unit 'rad' (it has deg)"#
                )
                && e.contains("§2.2.7"),
            "{e}"
        );
        let e = refused(&variant(
            r#"<Real unit="N.m" start="0"/>"#,
            r#"<Real unit="N.m" displayUnit="deg" start="0"/>"#,
        ));
        assert!(
            e.contains("variable 'tau'")
                && e.contains(
                    r#"displayUnit="deg" is not a display unit of unit 'N.m' (it has none)"#
                ),
            "{e}"
        );
        let e = refused(&variant(
            r#"<Real max="INF"/>"#,
            r#"<Real displayUnit="deg" max="INF"/>"#,
        ));
        assert!(
            e.contains("variable 'big'") && e.contains("the variable has no unit"),
            "{e}"
        );
        let e = refused(&variant(
            r#"<Real unit="N.m" start="0"/>"#,
            r#"<Real unit="mm" displayUnit="um" start="0"/>"#,
        ));
        assert!(
            e.contains("variable 'tau'") && e.contains("unit 'mm' has no <Unit> definition"),
            "{e}"
        );
    }

    #[test]
    fn accepts_annotations_optional_attributes_and_empty_sections() {
        let md = parse_model_description(FULL).expect("valid FMI 2.0 description");
        assert_eq!(md.guid, "{abc}");
        assert!(md.model_exchange.is_some());
        let cs = md.co_simulation.as_ref().expect("CS");
        assert!(cs.can_get_and_set_fmu_state && cs.can_handle_variable_communication_step_size);
        assert!(!cs.can_serialize_fmu_state);
        assert_eq!(md.model_variables.len(), 6);
        let q = md.variable("q").expect("q");
        assert_eq!(q.can_handle_multiple_set_per_time_instant, Some(false));
        assert_eq!(md.unit_of(q).as_deref(), Some("rad"));
        assert_eq!(md.model_structure.outputs[0].dependencies, Some(vec![]));
        assert!(md.model_structure.derivatives.is_empty());
        assert_eq!(md.unit_definitions[1].base_unit.map(|b| b.s), Some(-2));
        assert_eq!(md.type_definitions[1].base_type, BaseType::Enumeration);
        let items: Vec<_> = md.type_definitions[1]
            .items
            .iter()
            .map(|i| (i.name.as_str(), i.value))
            .collect();
        assert_eq!(items, [("a", 1), ("b", 2)]);
        assert!(md.type_definitions[0].items.is_empty());
        match &md.variable("label").expect("label").kind {
            VariableType::String { start, .. } => assert_eq!(start.as_deref(), Some("x<y")),
            k => panic!("wrong kind {k:?}"),
        }
        match &md.variable("big").expect("big").kind {
            VariableType::Real { max, .. } => assert_eq!(*max, Some(f64::INFINITY)),
            k => panic!("wrong kind {k:?}"),
        }
        assert_eq!(md.default_experiment.and_then(|d| d.step_size), Some(1e-3));
    }

    #[test]
    fn enumeration_items_survive_a_write_and_read() {
        let md = parse_model_description(FULL).expect("valid FMI 2.0 description");
        let text = crate::xml_write::write_model_description(&md, &[]).expect("writes");
        let back = parse_model_description(&text).expect("reads back");
        assert_eq!(back.type_definitions, md.type_definitions);
    }

    #[test]
    fn model_exchange_only_is_accepted() {
        let text = r#"<fmiModelDescription fmiVersion="2.0" modelName="M" guid="g">
<ModelExchange modelIdentifier="M"/><ModelVariables/><ModelStructure/></fmiModelDescription>"#;
        let md = parse_model_description(text).expect("ME only");
        assert!(md.co_simulation.is_none());
    }

    #[test]
    fn missing_required_attribute_names_element_and_line() {
        let text = FULL.replace(r#"name="tau" valueReference="1""#, r#"name="tau""#);
        let err = parse_model_description(&text).expect_err("must fail");
        match &err {
            XmlError::MissingAttribute {
                line,
                element,
                attribute,
            } => {
                assert_eq!(element, "ScalarVariable");
                assert_eq!(attribute, "valueReference");
                let expected = FULL
                    .lines()
                    .position(|l| l.contains(r#"name="tau""#))
                    .expect("line")
                    + 1;
                assert_eq!(*line, expected);
            }
            e => panic!("wrong error {e}"),
        }
        assert!(err.to_string().contains("valueReference"));
    }

    #[test]
    fn malformed_xml_is_a_typed_error_with_line() {
        let text = FULL.replace("</ModelVariables>", "</ModelVariable>");
        match parse_model_description(&text) {
            Err(XmlError::Malformed { line, .. }) => assert!(line > 20),
            other => panic!("expected Malformed, got {other:?}"),
        }
        let truncated = &FULL[..FULL.len() / 2];
        assert!(matches!(
            parse_model_description(truncated),
            Err(XmlError::Malformed { .. })
        ));
        assert!(matches!(
            parse_model_description("not xml at all"),
            Err(XmlError::Malformed { .. })
        ));
    }

    #[test]
    fn bad_values_and_indices_are_rejected() {
        let t = FULL.replace(r#"start="0.5""#, r#"start="half""#);
        assert!(matches!(
            parse_model_description(&t),
            Err(XmlError::InvalidAttribute { ref attribute, .. }) if attribute == "start"
        ));
        let t = FULL.replace(r#"<Unknown index="1""#, r#"<Unknown index="9""#);
        assert!(matches!(
            parse_model_description(&t),
            Err(XmlError::InvalidAttribute { ref attribute, .. }) if attribute == "index"
        ));
        let t = FULL.replace(r#"causality="input""#, r#"causality="sideways""#);
        assert!(parse_model_description(&t).is_err());
    }

    /// A description with `n` Real variables, one per line, the last without valueReference.
    fn many_variables(n: usize) -> String {
        let mut t = String::from(
            "<?xml version=\"1.0\"?>\n<fmiModelDescription fmiVersion=\"2.0\" modelName=\"M\" guid=\"{g}\">\n<CoSimulation modelIdentifier=\"M\"/>\n<ModelVariables>\n",
        );
        for i in 0..n {
            let vr = if i + 1 == n {
                String::new()
            } else {
                format!(" valueReference=\"{i}\"")
            };
            t.push_str(&format!(
                "<ScalarVariable name=\"x{i}\"{vr}><Real start=\"{i}\"/></ScalarVariable>\n"
            ));
        }
        t.push_str("</ModelVariables>\n<ModelStructure/>\n</fmiModelDescription>\n");
        t
    }

    #[test]
    fn line_numbers_are_counted_in_one_pass() {
        // 16 000 variables took 114 s when every event counted the lines from byte 0; the
        // count of bytes scanned for line numbers must not exceed the document's length.
        let n = 16_000;
        let text = many_variables(n);
        let (tree, scanned) = read_tree_counting(&text);
        let root = tree.expect("well-formed");
        assert!(scanned <= text.len(), "{scanned} > {}", text.len());
        let vars = root.child("ModelVariables").expect("ModelVariables");
        assert_eq!(vars.children.len(), n);
        // The last variable is on line 4 + n and its line is reported correctly.
        match parse_model_description(&text) {
            Err(XmlError::MissingAttribute {
                line, attribute, ..
            }) => {
                assert_eq!((line, attribute.as_str()), (4 + n, "valueReference"));
            }
            other => panic!("expected the missing valueReference, got {other:?}"),
        }
        let fixed = text.replace(
            &format!("name=\"x{}\">", n - 1),
            &format!("name=\"x{}\" valueReference=\"{}\">", n - 1, n - 1),
        );
        assert_eq!(
            parse_model_description(&fixed)
                .expect("valid")
                .model_variables
                .len(),
            n
        );
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_stack_overflow() {
        let depth = 200_000;
        let mut t = String::from("<fmiModelDescription fmiVersion=\"2.0\">\n");
        t.push_str(&"<a>".repeat(depth));
        t.push_str(&"</a>".repeat(depth));
        t.push_str("\n</fmiModelDescription>\n");
        match parse_model_description(&t) {
            Err(XmlError::Malformed { line, message }) => {
                assert_eq!(line, 2);
                assert!(message.contains("nested more than 256 deep"), "{message}");
            }
            other => panic!("expected a depth error, got {other:?}"),
        }
        // 256 levels are fine (the root counts as one).
        let ok = format!(
            "<fmiModelDescription>{}{}</fmiModelDescription>",
            "<a>".repeat(MAX_DEPTH - 1),
            "</a>".repeat(MAX_DEPTH - 1)
        );
        assert!(read_tree(&ok).is_ok());
    }
}
