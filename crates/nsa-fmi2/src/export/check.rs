//! Structural invariants of a model description, checked on every table the export layer
//! builds (and usable on any parsed `modelDescription.xml`): the XSD cannot express these.

use std::collections::HashSet;

use crate::description::{Causality, Initial, ModelDescription, Variability, VariableType};

fn is_guid(g: &str) -> bool {
    let b = g.as_bytes();
    b.len() == 38
        && b[0] == b'{'
        && b[37] == b'}'
        && g[1..37].char_indices().all(|(i, c)| {
            if [8, 13, 18, 23].contains(&i) {
                c == '-'
            } else {
                c.is_ascii_hexdigit()
            }
        })
}

/// Every violated invariant, as a message naming the variable or element.
///
/// Checked: FMI version, GUID format `{8-4-4-4-12}`, unique names and value references,
/// valid causality/variability/initial combinations (FMI 2.0.3 Table 2.4.7), start values
/// present exactly where required or allowed, `<Outputs>` listing every output exactly once
/// in order, all ModelStructure indices and dependencies in range (outputs depending on
/// inputs only), units declared in `<UnitDefinitions>`, and a CoSimulation model identifier.
pub fn check_model_description(md: &ModelDescription) -> Vec<String> {
    let mut errs = Vec::new();
    if md.fmi_version != "2.0" {
        errs.push(format!("fmiVersion is '{}', not '2.0'", md.fmi_version));
    }
    if !is_guid(&md.guid) {
        errs.push(format!("guid '{}' is not {{8-4-4-4-12}} hex", md.guid));
    }
    match &md.co_simulation {
        None => errs.push("no <CoSimulation> element".into()),
        Some(cs) if cs.model_identifier.is_empty() => {
            errs.push("empty CoSimulation modelIdentifier".into())
        }
        _ => {}
    }
    let n = md.model_variables.len();
    let mut names = HashSet::new();
    let mut vrs = HashSet::new();
    let units: HashSet<&str> = md
        .unit_definitions
        .iter()
        .map(|u| u.name.as_str())
        .collect();
    for v in &md.model_variables {
        let who = format!("variable '{}' (vr {})", v.name, v.value_reference);
        if !names.insert(v.name.as_str()) {
            errs.push(format!("{who}: name used twice"));
        }
        if !vrs.insert(v.value_reference) {
            errs.push(format!("{who}: value reference used twice"));
        }
        use Causality as C;
        use Variability as V;
        let combo_ok = match v.causality {
            C::Parameter | C::CalculatedParameter => {
                matches!(v.variability, V::Fixed | V::Tunable)
            }
            C::Input => matches!(v.variability, V::Discrete | V::Continuous),
            C::Output => !matches!(v.variability, V::Fixed | V::Tunable),
            C::Local => true,
            C::Independent => v.variability == V::Continuous,
        };
        if !combo_ok {
            errs.push(format!(
                "{who}: causality {} with variability {} is not allowed",
                v.causality.as_str(),
                v.variability.as_str()
            ));
        }
        let is_real = matches!(v.kind, VariableType::Real { .. });
        if !is_real && v.variability == V::Continuous {
            errs.push(format!("{who}: only Real variables can be continuous"));
        }
        if matches!(v.causality, C::Input | C::Independent) && v.initial.is_some() {
            errs.push(format!("{who}: initial is not allowed for this causality"));
        }
        if v.causality == C::Parameter && !matches!(v.initial, None | Some(Initial::Exact)) {
            errs.push(format!("{who}: a parameter must have initial exact"));
        }
        let has_start = v.kind.has_start();
        let needs_start = matches!(v.causality, C::Input | C::Parameter)
            || v.initial == Some(Initial::Exact)
            || v.initial == Some(Initial::Approx);
        if needs_start && !has_start {
            errs.push(format!("{who}: needs a start value"));
        }
        if v.initial == Some(Initial::Calculated) && has_start {
            errs.push(format!(
                "{who}: initial calculated must not have a start value"
            ));
        }
        if let Some(u) = v.kind.unit() {
            if !units.contains(u) {
                errs.push(format!("{who}: unit '{u}' is not in <UnitDefinitions>"));
            }
        }
    }
    let outputs: Vec<usize> = md
        .model_variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i + 1)
        .collect();
    let listed: Vec<usize> = md.model_structure.outputs.iter().map(|u| u.index).collect();
    if listed != outputs {
        errs.push(format!(
            "<Outputs> lists {listed:?}, but the outputs are at indices {outputs:?}"
        ));
    }
    let structure = [
        ("Outputs", &md.model_structure.outputs),
        ("Derivatives", &md.model_structure.derivatives),
        ("InitialUnknowns", &md.model_structure.initial_unknowns),
    ];
    for (tag, list) in structure {
        let mut last = 0;
        for u in list.iter() {
            if u.index == 0 || u.index > n {
                errs.push(format!("<{tag}> index {} is out of 1..={n}", u.index));
                continue;
            }
            if u.index <= last {
                errs.push(format!(
                    "<{tag}> index {} is not in ascending order",
                    u.index
                ));
            }
            last = u.index;
            for &d in u.dependencies.iter().flatten() {
                if d == 0 || d > n || d == u.index {
                    errs.push(format!(
                        "<{tag}> index {}: dependency {d} is out of range or itself",
                        u.index
                    ));
                } else if tag == "Outputs"
                    && md.model_variables[d - 1].causality != Causality::Input
                {
                    errs.push(format!(
                        "<Outputs> index {}: dependency {d} ('{}') is not an input",
                        u.index,
                        md.model_variables[d - 1].name
                    ));
                }
            }
        }
    }
    errs
}
