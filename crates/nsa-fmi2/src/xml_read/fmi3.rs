//! An FMI 3.0 `modelDescription.xml` read into the same data model as FMI 2.0's
//! ([`ModelDescription`], `fmi_version` "3.0", the instantiation token as `guid`): what the
//! packager checks its own FMI 3.0 output with, and the first piece of FMI 3.0 import.
//!
//! Every FMI 3.0 scalar type but Clock is held: `Float64` is FMI 2.0's Real, `Int32` its
//! Integer, Boolean, String and Enumeration stay, and `Float32`, the 8-, 16- and 64-bit and
//! unsigned integers and `Binary` have their own [`VariableType`]s. A Clock variable and arrays
//! (`<Dimension>`) are refused with the variable and the reason. An `<Alias>` becomes a
//! variable of its own name with the value reference, type and causality of the variable it
//! aliases (its own description and display unit), listed after all the others.
//! ModelStructure's value references become FMI 2.0's 1-based indices; the independent
//! variable is kept (causality `independent`).

use super::*;

/// FMI 3.0's variable (and `<...Type>`) element names the data model holds.
const TYPES3: [(&str, BaseType); 14] = [
    ("Float64", BaseType::Real),
    ("Float32", BaseType::Float32),
    ("Int8", BaseType::Int8),
    ("UInt8", BaseType::UInt8),
    ("Int16", BaseType::Int16),
    ("UInt16", BaseType::UInt16),
    ("Int32", BaseType::Integer),
    ("UInt32", BaseType::UInt32),
    ("Int64", BaseType::Int64),
    ("UInt64", BaseType::UInt64),
    ("Boolean", BaseType::Boolean),
    ("String", BaseType::String),
    ("Binary", BaseType::Binary),
    ("Enumeration", BaseType::Enumeration),
];

/// The FMI 3.0 variable element the data model does not hold (refused with the variable).
const CLOCK: &str = "Clock";

fn base3(name: &str) -> Option<BaseType> {
    TYPES3.iter().find(|(n, _)| *n == name).map(|(_, b)| *b)
}

fn read_co_simulation3(cs: &Elem) -> Result<CoSimulation, XmlError> {
    let b = |k: &str| cs.boolean(k).map(|v| v.unwrap_or(false));
    Ok(CoSimulation {
        model_identifier: cs.required("modelIdentifier")?.to_string(),
        needs_execution_tool: b("needsExecutionTool")?,
        can_handle_variable_communication_step_size: b("canHandleVariableCommunicationStepSize")?,
        can_interpolate_inputs: false,
        max_output_derivative_order: cs
            .parsed("maxOutputDerivativeOrder", "an unsigned int")?
            .unwrap_or(0),
        can_run_asynchronuously: false,
        can_be_instantiated_only_once_per_process: b("canBeInstantiatedOnlyOncePerProcess")?,
        can_not_use_memory_management_functions: true,
        can_get_and_set_fmu_state: b("canGetAndSetFMUState")?,
        can_serialize_fmu_state: b("canSerializeFMUState")?,
        provides_directional_derivative: b("providesDirectionalDerivatives")?,
    })
}

fn read_type3(t: &Elem) -> Result<Option<SimpleType>, XmlError> {
    let Some(kind) = t.name.strip_suffix("Type") else {
        return Ok(None);
    };
    if kind == CLOCK {
        // Not held; a variable of this type is refused by name (read_variable3).
        return Ok(None);
    }
    let Some(base_type) = base3(kind) else {
        return Err(XmlError::Invalid {
            line: t.line,
            element: t.name.clone(),
            message: format!(
                "type '{}': {kind} is not an FMI 3.0 type",
                t.attr("name").unwrap_or("?")
            ),
        });
    };
    let items = enumeration_items(t)?;
    Ok(Some(SimpleType {
        name: t.required("name")?.to_string(),
        base_type,
        unit: t.attr("unit").map(str::to_string),
        items,
    }))
}

/// One FMI 3.0 variable element (attributes on the element itself, FMI 2.0's type element
/// folded in).
fn read_variable3(v: &Elem) -> Result<ScalarVariable, XmlError> {
    let name = v.required("name")?.to_string();
    let refuse = |why: String| XmlError::Invalid {
        line: v.line,
        element: v.name.clone(),
        message: format!("variable '{name}': {why}"),
    };
    let base = base3(&v.name).ok_or_else(|| {
        refuse(format!(
            "{} variables are not supported (clocks need event mode and scheduled execution, which this importer does not provide)",
            v.name
        ))
    })?;
    if v.child("Dimension").is_some() {
        return Err(refuse("arrays (<Dimension>) are not supported".into()));
    }
    let default_variability = if base == BaseType::Real {
        Variability::Continuous
    } else {
        Variability::Discrete
    };
    let head = read_variable_head(v, default_variability)?;
    // FMI 3.0: a Float64's `derivative` is a value reference (mapped to FMI 2.0's index by
    // the caller); a String's or Binary's start is a <Start value="..."/> child.
    let string_start = v
        .child("Start")
        .and_then(|s| s.attr("value"))
        .map(str::to_string);
    let kind = read_kind(v, base, string_start)?;
    finish_variable(v, head, kind)
}

/// The variable an `<Alias>` of `of` names: `of` with the alias's name, description and
/// display unit (FMI 3.0 §2.4.7.1).
fn alias(of: &ScalarVariable, a: &Elem) -> Result<ScalarVariable, XmlError> {
    let mut var = of.clone();
    var.name = a.required("name")?.to_string();
    var.description = a.attr("description").map(str::to_string);
    let du = a.attr("displayUnit").map(str::to_string);
    match &mut var.kind {
        VariableType::Real { display_unit, .. } | VariableType::Float32 { display_unit, .. } => {
            *display_unit = du
        }
        _ if du.is_some() => {
            return Err(a.invalid(
                "displayUnit",
                du.as_deref().unwrap_or_default(),
                format!("alias of '{}', which is not a float", of.name),
            ))
        }
        _ => {}
    }
    Ok(var)
}

/// `<Output>`, `<ContinuousStateDerivative>` or `<InitialUnknown>` entries, value references
/// mapped to 1-based indices through `index`.
fn read_unknowns3(
    ms: &Elem,
    tag: &str,
    index: &std::collections::HashMap<u32, usize>,
) -> Result<Vec<Unknown>, XmlError> {
    let lookup = |u: &Elem, key: &str, text: &str, tok: &str| -> Result<usize, XmlError> {
        tok.parse::<u32>()
            .ok()
            .and_then(|vr| index.get(&vr).copied())
            .ok_or_else(|| {
                u.invalid(
                    key,
                    text,
                    format!("'{tok}' is not the value reference of a variable"),
                )
            })
    };
    let mut out = Vec::new();
    for u in ms.children_named(tag) {
        let text = u.required("valueReference")?;
        let at = lookup(u, "valueReference", text, text.trim())?;
        let dependencies = match u.attr("dependencies") {
            None => None,
            Some(d) => Some(
                d.split_whitespace()
                    .map(|tok| lookup(u, "dependencies", d, tok))
                    .collect::<Result<Vec<_>, _>>()?,
            ),
        };
        out.push(unknown(u, at, dependencies)?);
    }
    Ok(out)
}

/// Parses the text of an FMI 3.0 `modelDescription.xml` (see the module documentation).
pub fn parse_model_description3(text: &str) -> Result<ModelDescription, XmlError> {
    let root = read_tree(text)?;
    if root.name != "fmiModelDescription" {
        return Err(XmlError::WrongRoot { found: root.name });
    }
    let fmi_version = root.required("fmiVersion")?.to_string();
    if !fmi_version.starts_with("3.") {
        return Err(root.invalid(
            "fmiVersion",
            &fmi_version,
            "this reader reads FMI 3.0 model descriptions",
        ));
    }
    let mut md = read_header(&root, fmi_version, "instantiationToken")?;
    if let Some(cs) = root.child("CoSimulation") {
        md.co_simulation = Some(read_co_simulation3(cs)?);
    }
    if let Some(types) = root.child("TypeDefinitions") {
        for t in &types.children {
            if let Some(st) = read_type3(t)? {
                md.type_definitions.push(st);
            }
        }
    }
    let missing = |what: &str| XmlError::Invalid {
        line: root.line,
        element: root.name.clone(),
        message: format!("required element <{what}> is missing"),
    };
    let vars = root
        .child("ModelVariables")
        .ok_or_else(|| missing("ModelVariables"))?;
    let mut index = std::collections::HashMap::new();
    let mut aliases = Vec::new();
    for v in &vars.children {
        if base3(&v.name).is_none() && v.name != CLOCK {
            continue; // annotations and the like
        }
        let var = read_variable3(v)?;
        for a in v.children_named("Alias") {
            aliases.push((a, alias(&var, a)?));
        }
        check_display_unit(&md, &var, v)?;
        if index
            .insert(var.value_reference, md.model_variables.len() + 1)
            .is_some()
        {
            return Err(v.invalid(
                "valueReference",
                &var.value_reference.to_string(),
                "used by another variable (FMI 3.0 value references are unique)",
            ));
        }
        md.model_variables.push(var);
    }
    for (a, var) in aliases {
        check_display_unit(&md, &var, a)?;
        md.model_variables.push(var);
    }
    for var in &mut md.model_variables {
        if let VariableType::Real {
            derivative: Some(d),
            ..
        } = &mut var.kind
        {
            *d = index.get(d).map_or(0, |&i| i as u32);
        }
    }
    let ms = root
        .child("ModelStructure")
        .ok_or_else(|| missing("ModelStructure"))?;
    md.model_structure = ModelStructure {
        outputs: read_unknowns3(ms, "Output", &index)?,
        derivatives: read_unknowns3(ms, "ContinuousStateDerivative", &index)?,
        initial_unknowns: read_unknowns3(ms, "InitialUnknown", &index)?,
    };
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="T" instantiationToken="{t}">
  <CoSimulation modelIdentifier="T"/>
  <TypeDefinitions>
    <EnumerationType name="E"><Item name="a" value="1"/></EnumerationType>
    <ClockType name="C"/>
  </TypeDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float32 name="f" valueReference="1" causality="input" start="0.1"/>
    <Int8 name="i8" valueReference="2" causality="input" start="-128"/>
    <UInt64 name="u64" valueReference="3" causality="input" start="18446744073709551615"/>
    <Binary name="b" valueReference="4" causality="input"><Start value="666f6F"/></Binary>
    <Enumeration name="e" valueReference="5" causality="input" declaredType="E" start="1"/>
    <Float64 name="h" valueReference="6" causality="output">
      <Alias name="h_alias" description="the same"/>
    </Float64>
  </ModelVariables>
  <ModelStructure><Output valueReference="6"/></ModelStructure>
</fmiModelDescription>
"#;

    #[test]
    fn every_scalar_type_but_clock_is_read_with_its_start_value_and_aliases_become_variables() {
        let md = parse_model_description3(MD).expect("parses");
        let kind = |n: &str| md.variable(n).expect(n).kind.clone();
        assert!(matches!(kind("f"), VariableType::Float32 { start: Some(x), .. } if x == 0.1f32));
        assert!(matches!(
            kind("i8"),
            VariableType::Int {
                ty: BaseType::Int8,
                start: Some(-128),
                ..
            }
        ));
        assert!(matches!(
            kind("u64"),
            VariableType::Int { ty: BaseType::UInt64, start: Some(s), .. } if s == u64::MAX as i128
        ));
        assert!(matches!(kind("b"), VariableType::Binary { start: Some(s), .. } if s == b"foo"));
        assert_eq!(kind("e").base_type().c_type3(), BaseType::Int64);
        let alias = md.variable("h_alias").expect("alias");
        assert_eq!(alias.value_reference, 6);
        assert_eq!(alias.causality, Causality::Output);
        assert_eq!(alias.description.as_deref(), Some("the same"));
        // The alias comes after the variables; ModelStructure points at `h`.
        assert_eq!(
            md.model_variables.last().map(|v| v.name.as_str()),
            Some("h_alias")
        );
        assert_eq!(
            md.model_structure.outputs[0].index,
            md.index_of("h").expect("h")
        );
    }

    #[test]
    fn a_clock_an_out_of_range_start_and_a_bad_hex_are_refused_naming_the_variable() {
        let clock = MD.replace(
            r#"<Float64 name="h""#,
            r#"<Clock name="tick" valueReference="7" causality="input" declaredType="C" intervalVariability="constant"/>
    <Float64 name="h""#,
        );
        let e = parse_model_description3(&clock)
            .expect_err("a clock")
            .to_string();
        assert!(e.contains("variable 'tick'") && e.contains("Clock"), "{e}");
        let wide = MD.replace(r#"start="-128""#, r#"start="-129""#);
        let e = parse_model_description3(&wide)
            .expect_err("out of range")
            .to_string();
        assert!(e.contains("-129") && e.contains("Int8"), "{e}");
        let hex = MD.replace("666f6F", "666f6");
        let e = parse_model_description3(&hex)
            .expect_err("odd hex")
            .to_string();
        assert!(e.contains("hex"), "{e}");
    }
}
