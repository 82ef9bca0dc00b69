//! [`ModelDescription`] -> `modelDescription.xml` (FMI 2.0, `fmi2ModelDescription.xsd`).
//!
//! Attribute values are escaped by quick-xml; `None` attributes are omitted; reals are written
//! with Rust's shortest round-trip formatting (`{:?}`), so parsing the XML gives back the
//! same `f64` bit for bit (infinities as the XSD's `INF`/`-INF`).

use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use quick_xml::Writer;

use crate::description::{BaseType, ModelDescription, Unknown, VariableType};

/// Writing failed (only possible for a description the XSD cannot express).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum XmlWriteError {
    #[error("XML writer: {0}")]
    Io(String),
    #[error("{what}: {reason}")]
    Invalid { what: String, reason: String },
}

/// An `f64` as `xs:double`, round-trip exact.
pub fn xml_f64(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x == f64::INFINITY {
        "INF".into()
    } else if x == f64::NEG_INFINITY {
        "-INF".into()
    } else {
        format!("{x:?}")
    }
}

fn b(x: bool) -> &'static str {
    if x {
        "true"
    } else {
        "false"
    }
}

struct W {
    w: Writer<Vec<u8>>,
}

impl W {
    fn ev(&mut self, e: Event<'_>) -> Result<(), XmlWriteError> {
        self.w
            .write_event(e)
            .map_err(|e| XmlWriteError::Io(e.to_string()))
    }
    fn start(&mut self, e: BytesStart<'_>) -> Result<(), XmlWriteError> {
        self.ev(Event::Start(e))
    }
    fn empty(&mut self, e: BytesStart<'_>) -> Result<(), XmlWriteError> {
        self.ev(Event::Empty(e))
    }
    fn end(&mut self, name: &str) -> Result<(), XmlWriteError> {
        self.ev(Event::End(BytesEnd::new(name)))
    }
}

fn opt(e: &mut BytesStart<'_>, k: &str, v: &Option<String>) {
    if let Some(v) = v {
        e.push_attribute((k, v.as_str()));
    }
}
fn optf(e: &mut BytesStart<'_>, k: &str, v: Option<f64>) {
    if let Some(v) = v {
        e.push_attribute((k, xml_f64(v).as_str()));
    }
}
fn opti(e: &mut BytesStart<'_>, k: &str, v: Option<i32>) {
    if let Some(v) = v {
        e.push_attribute((k, v.to_string().as_str()));
    }
}
fn optb(e: &mut BytesStart<'_>, k: &str, v: Option<bool>) {
    if let Some(v) = v {
        e.push_attribute((k, b(v)));
    }
}

fn unknowns(w: &mut W, tag: &str, list: &[Unknown]) -> Result<(), XmlWriteError> {
    if list.is_empty() {
        return Ok(());
    }
    w.start(BytesStart::new(tag))?;
    for u in list {
        let mut e = BytesStart::new("Unknown");
        e.push_attribute(("index", u.index.to_string().as_str()));
        if let Some(d) = &u.dependencies {
            let s: Vec<String> = d.iter().map(|i| i.to_string()).collect();
            e.push_attribute(("dependencies", s.join(" ").as_str()));
        }
        if let Some(k) = &u.dependencies_kind {
            e.push_attribute(("dependenciesKind", k.join(" ").as_str()));
        }
        w.empty(e)?;
    }
    w.end(tag)
}

/// The root element with the description's attributes: FMI 2.0's (`fmiVersion` as the
/// description says, `guid`, `numberOfEventIndicators`) or, with `fmi3`, FMI 3.0's
/// (`fmiVersion="3.0"`, the GUID as `instantiationToken`).
fn root_element(md: &ModelDescription, fmi3: bool) -> BytesStart<'_> {
    let mut root = BytesStart::new("fmiModelDescription");
    if fmi3 {
        root.push_attribute(("fmiVersion", "3.0"));
        root.push_attribute(("modelName", md.model_name.as_str()));
        root.push_attribute(("instantiationToken", md.guid.as_str()));
    } else {
        root.push_attribute(("fmiVersion", md.fmi_version.as_str()));
        root.push_attribute(("modelName", md.model_name.as_str()));
        root.push_attribute(("guid", md.guid.as_str()));
    }
    opt(&mut root, "description", &md.description);
    opt(&mut root, "author", &md.author);
    opt(&mut root, "version", &md.version);
    opt(&mut root, "copyright", &md.copyright);
    opt(&mut root, "license", &md.license);
    opt(&mut root, "generationTool", &md.generation_tool);
    opt(
        &mut root,
        "generationDateAndTime",
        &md.generation_date_and_time,
    );
    opt(
        &mut root,
        "variableNamingConvention",
        &md.variable_naming_convention,
    );
    if let (false, Some(n)) = (fmi3, md.number_of_event_indicators) {
        root.push_attribute(("numberOfEventIndicators", n.to_string().as_str()));
    }
    root
}

/// The `<ModelExchange>` and `<CoSimulation>` elements the description has.
fn write_kinds(w: &mut W, md: &ModelDescription) -> Result<(), XmlWriteError> {
    if let Some(me) = &md.model_exchange {
        let mut e = BytesStart::new("ModelExchange");
        e.push_attribute(("modelIdentifier", me.model_identifier.as_str()));
        w.empty(e)?;
    }
    if let Some(cs) = &md.co_simulation {
        let mut e = BytesStart::new("CoSimulation");
        e.push_attribute(("modelIdentifier", cs.model_identifier.as_str()));
        e.push_attribute(("needsExecutionTool", b(cs.needs_execution_tool)));
        e.push_attribute((
            "canHandleVariableCommunicationStepSize",
            b(cs.can_handle_variable_communication_step_size),
        ));
        e.push_attribute(("canInterpolateInputs", b(cs.can_interpolate_inputs)));
        e.push_attribute((
            "maxOutputDerivativeOrder",
            cs.max_output_derivative_order.to_string().as_str(),
        ));
        e.push_attribute(("canRunAsynchronuously", b(cs.can_run_asynchronuously)));
        e.push_attribute((
            "canBeInstantiatedOnlyOncePerProcess",
            b(cs.can_be_instantiated_only_once_per_process),
        ));
        e.push_attribute((
            "canNotUseMemoryManagementFunctions",
            b(cs.can_not_use_memory_management_functions),
        ));
        e.push_attribute(("canGetAndSetFMUstate", b(cs.can_get_and_set_fmu_state)));
        e.push_attribute(("canSerializeFMUstate", b(cs.can_serialize_fmu_state)));
        e.push_attribute((
            "providesDirectionalDerivative",
            b(cs.provides_directional_derivative),
        ));
        w.empty(e)?;
    }
    Ok(())
}

/// `<UnitDefinitions>`: each unit with its `<BaseUnit>` and `<DisplayUnit>`s.
fn write_units(w: &mut W, md: &ModelDescription) -> Result<(), XmlWriteError> {
    if !md.unit_definitions.is_empty() {
        w.start(BytesStart::new("UnitDefinitions"))?;
        for u in &md.unit_definitions {
            let mut e = BytesStart::new("Unit");
            e.push_attribute(("name", u.name.as_str()));
            if u.base_unit.is_none() && u.display_units.is_empty() {
                w.empty(e)?;
                continue;
            }
            w.start(e)?;
            if let Some(bu) = &u.base_unit {
                let mut be = BytesStart::new("BaseUnit");
                for (k, v) in bu.exponents() {
                    if v != 0 {
                        be.push_attribute((k, v.to_string().as_str()));
                    }
                }
                if bu.factor != 1.0 {
                    be.push_attribute(("factor", xml_f64(bu.factor).as_str()));
                }
                if bu.offset != 0.0 {
                    be.push_attribute(("offset", xml_f64(bu.offset).as_str()));
                }
                w.empty(be)?;
            }
            // FMI 2.0 §2.2.2: <DisplayUnit name factor offset> follow the <BaseUnit>.
            for d in &u.display_units {
                let mut de = BytesStart::new("DisplayUnit");
                de.push_attribute(("name", d.name.as_str()));
                if d.factor != 1.0 {
                    de.push_attribute(("factor", xml_f64(d.factor).as_str()));
                }
                if d.offset != 0.0 {
                    de.push_attribute(("offset", xml_f64(d.offset).as_str()));
                }
                w.empty(de)?;
            }
            w.end("Unit")?;
        }
        w.end("UnitDefinitions")?;
    }
    Ok(())
}

/// `<TypeDefinitions>`: each simple type, an Enumeration with its items.
fn write_types(w: &mut W, md: &ModelDescription) -> Result<(), XmlWriteError> {
    if !md.type_definitions.is_empty() {
        w.start(BytesStart::new("TypeDefinitions"))?;
        for t in &md.type_definitions {
            let mut e = BytesStart::new("SimpleType");
            e.push_attribute(("name", t.name.as_str()));
            w.start(e)?;
            let mut te = BytesStart::new(t.base_type.as_str());
            opt(&mut te, "unit", &t.unit);
            if t.base_type == BaseType::Enumeration {
                if t.items.is_empty() {
                    return Err(XmlWriteError::Invalid {
                        what: format!("SimpleType '{}'", t.name),
                        reason: "an Enumeration type needs at least one Item".into(),
                    });
                }
                w.start(te)?;
                for i in &t.items {
                    let mut ie = BytesStart::new("Item");
                    ie.push_attribute(("name", i.name.as_str()));
                    ie.push_attribute(("value", i.value.to_string().as_str()));
                    w.empty(ie)?;
                }
                w.end("Enumeration")?;
            } else {
                w.empty(te)?;
            }
            w.end("SimpleType")?;
        }
        w.end("TypeDefinitions")?;
    }
    Ok(())
}

/// `<LogCategories>` and `<DefaultExperiment>`.
fn write_log_categories_and_experiment(
    w: &mut W,
    md: &ModelDescription,
    log_categories: &[(String, String)],
) -> Result<(), XmlWriteError> {
    if !log_categories.is_empty() {
        w.start(BytesStart::new("LogCategories"))?;
        for (name, desc) in log_categories {
            let mut e = BytesStart::new("Category");
            e.push_attribute(("name", name.as_str()));
            e.push_attribute(("description", desc.as_str()));
            w.empty(e)?;
        }
        w.end("LogCategories")?;
    }
    if let Some(de) = &md.default_experiment {
        let mut e = BytesStart::new("DefaultExperiment");
        optf(&mut e, "startTime", de.start_time);
        optf(&mut e, "stopTime", de.stop_time);
        optf(&mut e, "tolerance", de.tolerance);
        optf(&mut e, "stepSize", de.step_size);
        w.empty(e)?;
    }

    Ok(())
}

/// `<ModelVariables>`: one `<ScalarVariable>` per variable, with its index as a comment.
fn write_variables(w: &mut W, md: &ModelDescription) -> Result<(), XmlWriteError> {
    w.start(BytesStart::new("ModelVariables"))?;
    for (i, v) in md.model_variables.iter().enumerate() {
        w.ev(Event::Comment(quick_xml::events::BytesText::new(&format!(
            " index {} ",
            i + 1
        ))))?;
        let b = v.kind.base_type();
        if fmi3_only(b) {
            return Err(XmlWriteError::Invalid {
                what: format!("variable '{}'", v.name),
                reason: format!("{} is an FMI 3.0 type, which FMI 2.0 has not", b.as_str()),
            });
        }
        let mut e = BytesStart::new("ScalarVariable");
        e.push_attribute(("name", v.name.as_str()));
        e.push_attribute(("valueReference", v.value_reference.to_string().as_str()));
        opt(&mut e, "description", &v.description);
        e.push_attribute(("causality", v.causality.as_str()));
        e.push_attribute(("variability", v.variability.as_str()));
        if let Some(init) = v.initial {
            e.push_attribute(("initial", init.as_str()));
        }
        optb(
            &mut e,
            "canHandleMultipleSetPerTimeInstant",
            v.can_handle_multiple_set_per_time_instant,
        );
        w.start(e)?;
        let te = type_element(&v.kind);
        w.empty(te)?;
        w.end("ScalarVariable")?;
    }
    w.end("ModelVariables")?;

    Ok(())
}

/// The type element (`<Real .../>`, ...) of a variable of kind `kind`.
fn type_element(kind: &VariableType) -> BytesStart<'static> {
    let mut te = BytesStart::new(kind.base_type().as_str());
    let derivative = match kind {
        VariableType::Real { derivative, .. } => derivative.map(|d| d.to_string()),
        _ => None,
    };
    type_attributes(&mut te, kind, derivative, true);
    te
}

/// The attributes of a variable's type, in the order both standards list them: on FMI 2.0's
/// type element (`<Real .../>`) or on FMI 3.0's variable element (`<Float64 .../>`).
/// `derivative` is the Real's `derivative` attribute as the version spells it (FMI 2.0: the
/// state's 1-based index; FMI 3.0: its value reference). A String's start is an attribute only
/// when `string_start_attribute` (FMI 3.0 writes it as a `<Start>` child).
fn type_attributes(
    e: &mut BytesStart<'static>,
    kind: &VariableType,
    derivative: Option<String>,
    string_start_attribute: bool,
) {
    match kind {
        VariableType::Real {
            declared_type,
            quantity,
            unit,
            display_unit,
            relative_quantity,
            min,
            max,
            nominal,
            unbounded,
            start,
            derivative: _,
            reinit,
        } => {
            opt(e, "declaredType", declared_type);
            opt(e, "quantity", quantity);
            opt(e, "unit", unit);
            opt(e, "displayUnit", display_unit);
            optb(e, "relativeQuantity", *relative_quantity);
            optf(e, "min", *min);
            optf(e, "max", *max);
            optf(e, "nominal", *nominal);
            optb(e, "unbounded", *unbounded);
            optf(e, "start", *start);
            if let Some(d) = derivative {
                e.push_attribute(("derivative", d.as_str()));
            }
            optb(e, "reinit", *reinit);
        }
        VariableType::Integer {
            declared_type,
            quantity,
            min,
            max,
            start,
        } => {
            opt(e, "declaredType", declared_type);
            opt(e, "quantity", quantity);
            opti(e, "min", *min);
            opti(e, "max", *max);
            opti(e, "start", *start);
        }
        VariableType::Boolean {
            declared_type,
            start,
        } => {
            opt(e, "declaredType", declared_type);
            optb(e, "start", *start);
        }
        VariableType::String {
            declared_type,
            start,
        } => {
            opt(e, "declaredType", declared_type);
            if string_start_attribute {
                opt(e, "start", start);
            }
        }
        VariableType::Enumeration {
            declared_type,
            quantity,
            min,
            max,
            start,
        } => {
            e.push_attribute(("declaredType", declared_type.as_str()));
            opt(e, "quantity", quantity);
            opti(e, "min", *min);
            opti(e, "max", *max);
            opti(e, "start", *start);
        }
        VariableType::Float32 {
            declared_type,
            quantity,
            unit,
            display_unit,
            min,
            max,
            nominal,
            start,
        } => {
            opt(e, "declaredType", declared_type);
            opt(e, "quantity", quantity);
            opt(e, "unit", unit);
            opt(e, "displayUnit", display_unit);
            optf(e, "min", *min);
            optf(e, "max", *max);
            optf(e, "nominal", *nominal);
            if let Some(x) = start {
                e.push_attribute(("start", format!("{x:?}").as_str()));
            }
        }
        VariableType::Int {
            declared_type,
            quantity,
            min,
            max,
            start,
            ..
        } => {
            opt(e, "declaredType", declared_type);
            opt(e, "quantity", quantity);
            for (k, v) in [("min", min), ("max", max), ("start", start)] {
                if let Some(v) = v {
                    e.push_attribute((k, v.to_string().as_str()));
                }
            }
        }
        VariableType::Binary {
            declared_type,
            mime_type,
            max_size,
            ..
        } => {
            opt(e, "declaredType", declared_type);
            opt(e, "mimeType", mime_type);
            if let Some(m) = max_size {
                e.push_attribute(("maxSize", m.to_string().as_str()));
            }
        }
    }
}

/// Whether `b` exists in FMI 3.0 only (Float32, the integers other than Int32, Binary).
fn fmi3_only(b: BaseType) -> bool {
    !matches!(
        b,
        BaseType::Real
            | BaseType::Integer
            | BaseType::Boolean
            | BaseType::String
            | BaseType::Enumeration
    )
}

/// Writes `md` as `modelDescription.xml`. `log_categories` are the `(name, description)` pairs
/// of `<LogCategories>` (not part of [`ModelDescription`], which only the export side needs).
pub fn write_model_description(
    md: &ModelDescription,
    log_categories: &[(String, String)],
) -> Result<String, XmlWriteError> {
    let mut w = W {
        w: Writer::new_with_indent(Vec::new(), b' ', 2),
    };
    w.ev(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    w.start(root_element(md, false))?;
    write_kinds(&mut w, md)?;
    write_units(&mut w, md)?;
    write_types(&mut w, md)?;
    write_log_categories_and_experiment(&mut w, md, log_categories)?;
    write_variables(&mut w, md)?;
    w.start(BytesStart::new("ModelStructure"))?;
    unknowns(&mut w, "Outputs", &md.model_structure.outputs)?;
    unknowns(&mut w, "Derivatives", &md.model_structure.derivatives)?;
    unknowns(
        &mut w,
        "InitialUnknowns",
        &md.model_structure.initial_unknowns,
    )?;
    w.end("ModelStructure")?;
    w.end("fmiModelDescription")?;
    let mut out =
        String::from_utf8(w.w.into_inner()).map_err(|e| XmlWriteError::Io(e.to_string()))?;
    out.push('\n');
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// FMI 3.0 (`fmi3ModelDescription.xsd`): the same data model written in FMI 3.0's form.
// ---------------------------------------------------------------------------------------------

/// The FMI 3.0 element name of a variable or type of base type `b`: Float64 and Int32 for FMI
/// 2.0's Real and Integer, every other type its own name.
pub fn fmi3_type_name(b: BaseType) -> &'static str {
    match b {
        BaseType::Real => "Float64",
        BaseType::Integer => "Int32",
        b => b.as_str(),
    }
}

/// `<CoSimulation>` of FMI 3.0 (fmi3InterfaceType.xsd) from FMI 2.0's flags: no event mode, no
/// intermediate update, no early return on request.
fn write_co_simulation3(w: &mut W, md: &ModelDescription) -> Result<(), XmlWriteError> {
    let Some(cs) = &md.co_simulation else {
        return Err(XmlWriteError::Invalid {
            what: "fmiModelDescription".into(),
            reason: "an FMI 3.0 description of this layer needs <CoSimulation>".into(),
        });
    };
    let mut e = BytesStart::new("CoSimulation");
    e.push_attribute(("modelIdentifier", cs.model_identifier.as_str()));
    e.push_attribute(("needsExecutionTool", b(cs.needs_execution_tool)));
    e.push_attribute((
        "canBeInstantiatedOnlyOncePerProcess",
        b(cs.can_be_instantiated_only_once_per_process),
    ));
    e.push_attribute(("canGetAndSetFMUState", b(cs.can_get_and_set_fmu_state)));
    e.push_attribute(("canSerializeFMUState", b(cs.can_serialize_fmu_state)));
    e.push_attribute((
        "providesDirectionalDerivatives",
        b(cs.provides_directional_derivative),
    ));
    e.push_attribute(("providesAdjointDerivatives", "false"));
    e.push_attribute(("providesPerElementDependencies", "false"));
    e.push_attribute((
        "canHandleVariableCommunicationStepSize",
        b(cs.can_handle_variable_communication_step_size),
    ));
    e.push_attribute((
        "maxOutputDerivativeOrder",
        cs.max_output_derivative_order.to_string().as_str(),
    ));
    e.push_attribute(("providesIntermediateUpdate", "false"));
    e.push_attribute(("mightReturnEarlyFromDoStep", "false"));
    e.push_attribute(("canReturnEarlyAfterIntermediateUpdate", "false"));
    e.push_attribute(("hasEventMode", "false"));
    e.push_attribute(("providesEvaluateDiscreteStates", "false"));
    w.empty(e)
}

/// `<TypeDefinitions>` of FMI 3.0: `<Float64Type>`, `<Int32Type>`, `<EnumerationType>` with its
/// items, ... (no `<SimpleType>` wrapper).
fn write_types3(w: &mut W, md: &ModelDescription) -> Result<(), XmlWriteError> {
    if md.type_definitions.is_empty() {
        return Ok(());
    }
    w.start(BytesStart::new("TypeDefinitions"))?;
    for t in &md.type_definitions {
        let tag = format!("{}Type", fmi3_type_name(t.base_type));
        let mut e = BytesStart::new(tag.as_str());
        e.push_attribute(("name", t.name.as_str()));
        if t.base_type == BaseType::Real {
            opt(&mut e, "unit", &t.unit);
        }
        if t.base_type != BaseType::Enumeration {
            w.empty(e)?;
            continue;
        }
        if t.items.is_empty() {
            return Err(XmlWriteError::Invalid {
                what: format!("EnumerationType '{}'", t.name),
                reason: "an Enumeration type needs at least one Item".into(),
            });
        }
        w.start(e)?;
        for i in &t.items {
            let mut ie = BytesStart::new("Item");
            ie.push_attribute(("name", i.name.as_str()));
            ie.push_attribute(("value", i.value.to_string().as_str()));
            w.empty(ie)?;
        }
        w.end(tag.as_str())?;
    }
    w.end("TypeDefinitions")
}

/// The FMI 3.0 variable element of `v` (`<Float64 name=... start=.../>`, ...); FMI 2.0's type
/// element attributes become attributes of the variable itself.
fn variable3(
    md: &ModelDescription,
    v: &crate::description::ScalarVariable,
) -> (BytesStart<'static>, Option<String>) {
    let tag = fmi3_type_name(v.kind.base_type());
    let mut e = BytesStart::new(tag);
    e.push_attribute(("name", v.name.as_str()));
    e.push_attribute(("valueReference", v.value_reference.to_string().as_str()));
    opt(&mut e, "description", &v.description);
    e.push_attribute(("causality", v.causality.as_str()));
    e.push_attribute(("variability", v.variability.as_str()));
    if let Some(init) = v.initial {
        e.push_attribute(("initial", init.as_str()));
    }
    optb(
        &mut e,
        "canHandleMultipleSetPerTimeInstant",
        v.can_handle_multiple_set_per_time_instant,
    );
    // FMI 2.0's 1-based index of the state becomes its value reference.
    let derivative = match &v.kind {
        VariableType::Real {
            derivative: Some(d),
            ..
        } => md
            .model_variables
            .get((*d as usize).wrapping_sub(1))
            .map(|state| state.value_reference.to_string()),
        _ => None,
    };
    type_attributes(&mut e, &v.kind, derivative, false);
    let string_start = match &v.kind {
        VariableType::String { start, .. } => start.clone(),
        VariableType::Binary {
            start: Some(bytes), ..
        } => Some(bytes.iter().map(|b| format!("{b:02x}")).collect()),
        _ => None,
    };
    (e, string_start)
}

/// `<ModelVariables>` of FMI 3.0: the independent variable `time` first (value reference
/// `time_vr`), then every variable in table order.
fn write_variables3(w: &mut W, md: &ModelDescription, time_vr: u32) -> Result<(), XmlWriteError> {
    w.start(BytesStart::new("ModelVariables"))?;
    let mut t = BytesStart::new("Float64");
    t.push_attribute(("name", "time"));
    t.push_attribute(("valueReference", time_vr.to_string().as_str()));
    t.push_attribute(("description", "Simulation time"));
    t.push_attribute(("causality", "independent"));
    t.push_attribute(("variability", "continuous"));
    t.push_attribute(("unit", "s"));
    w.empty(t)?;
    for v in &md.model_variables {
        if v.value_reference == time_vr {
            return Err(XmlWriteError::Invalid {
                what: format!("variable '{}'", v.name),
                reason: format!("value reference {time_vr} is the one of 'time'"),
            });
        }
        let (e, string_start) = variable3(md, v);
        match string_start {
            None => w.empty(e)?,
            Some(s) => {
                let tag = "String";
                w.start(e)?;
                let mut se = BytesStart::new("Start");
                se.push_attribute(("value", s.as_str()));
                w.empty(se)?;
                w.end(tag)?;
            }
        }
    }
    w.end("ModelVariables")
}

/// `<Output>`/`<InitialUnknown>` of FMI 3.0: FMI 2.0's 1-based indices become value references.
fn unknowns3(
    w: &mut W,
    md: &ModelDescription,
    tag: &str,
    list: &[Unknown],
) -> Result<(), XmlWriteError> {
    let vr = |i: usize| -> Result<u32, XmlWriteError> {
        md.model_variables
            .get(i.wrapping_sub(1))
            .map(|v| v.value_reference)
            .ok_or_else(|| XmlWriteError::Invalid {
                what: format!("ModelStructure <{tag}>"),
                reason: format!("index {i} is not a variable"),
            })
    };
    for u in list {
        let mut e = BytesStart::new(tag);
        e.push_attribute(("valueReference", vr(u.index)?.to_string().as_str()));
        if let Some(d) = &u.dependencies {
            let s: Result<Vec<String>, _> =
                d.iter().map(|&i| vr(i).map(|r| r.to_string())).collect();
            e.push_attribute(("dependencies", s?.join(" ").as_str()));
        }
        if let Some(k) = &u.dependencies_kind {
            e.push_attribute(("dependenciesKind", k.join(" ").as_str()));
        }
        w.empty(e)?;
    }
    Ok(())
}

/// Writes `md` as an FMI 3.0 `modelDescription.xml` (`fmiVersion="3.0"`, the GUID as
/// `instantiationToken`, typed variables, value references in the model structure) with the
/// independent variable `time` at value reference `time_vr` (FMI 3.0 requires exactly one
/// independent variable; FMI 2.0's description has none). Variables, units, display units,
/// default experiment and log categories are those of the FMI 2.0 description, so the two
/// files describe one interface.
pub fn write_model_description3(
    md: &ModelDescription,
    time_vr: u32,
    log_categories: &[(String, String)],
) -> Result<String, XmlWriteError> {
    let mut w = W {
        w: Writer::new_with_indent(Vec::new(), b' ', 2),
    };
    w.ev(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    w.start(root_element(md, true))?;
    write_co_simulation3(&mut w, md)?;
    // `time` has unit "s": declare it when no variable does.
    let mut md_units = md.clone();
    if md_units.unit_definition("s").is_none() {
        md_units.unit_definitions.push(crate::description::Unit {
            name: "s".into(),
            base_unit: Some(crate::description::BaseUnit {
                s: 1,
                factor: 1.0,
                ..Default::default()
            }),
            display_units: Vec::new(),
        });
        md_units
            .unit_definitions
            .sort_by(|a, b| a.name.cmp(&b.name));
    }
    write_units(&mut w, &md_units)?;
    write_types3(&mut w, md)?;
    write_log_categories_and_experiment(&mut w, md, log_categories)?;
    write_variables3(&mut w, md, time_vr)?;
    w.start(BytesStart::new("ModelStructure"))?;
    unknowns3(&mut w, md, "Output", &md.model_structure.outputs)?;
    unknowns3(
        &mut w,
        md,
        "ContinuousStateDerivative",
        &md.model_structure.derivatives,
    )?;
    unknowns3(
        &mut w,
        md,
        "InitialUnknown",
        &md.model_structure.initial_unknowns,
    )?;
    w.end("ModelStructure")?;
    w.end("fmiModelDescription")?;
    let mut out =
        String::from_utf8(w.w.into_inner()).map_err(|e| XmlWriteError::Io(e.to_string()))?;
    out.push('\n');
    Ok(out)
}
