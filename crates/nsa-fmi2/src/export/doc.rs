//! The `documentation/index.html` page of an FMU, generated from the same model description
//! as the XML (so from the same variable table).

use crate::description::{ModelDescription, ScalarVariable, VariableType};

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A start, min or max as `modelDescription.xml` writes it ([`crate::xml_write::xml_f64`]).
fn num(x: Option<f64>) -> String {
    x.map(crate::xml_write::xml_f64).unwrap_or_default()
}

/// The page: model metadata, the model's own documentation (`extra`, an HTML fragment from
/// [`crate::export::table::TableBuilder::documentation`]), and one table row per variable.
pub fn documentation_html(md: &ModelDescription, extra: &str) -> String {
    let mut s = String::new();
    s.push_str("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>");
    s.push_str(&esc(&md.model_name));
    s.push_str("</title></head><body>\n<h1>");
    s.push_str(&esc(&md.model_name));
    s.push_str("</h1>\n<p>");
    s.push_str(&esc(md.description.as_deref().unwrap_or("")));
    s.push_str("</p>\n<p>FMI 2.0 Co-Simulation, GUID <code>");
    s.push_str(&esc(&md.guid));
    s.push_str("</code>");
    if let Some(cs) = &md.co_simulation {
        s.push_str(", model identifier <code>");
        s.push_str(&esc(&cs.model_identifier));
        s.push_str("</code>");
    }
    s.push_str(".</p>\n");
    s.push_str(extra);
    s.push_str("\n<h2>Variables</h2>\n<table border=\"1\">\n<tr><th>vr</th><th>name</th><th>type</th><th>causality</th><th>variability</th><th>unit</th><th>display unit</th><th>start</th><th>min</th><th>max</th><th>description</th></tr>\n");
    for v in &md.model_variables {
        let (start, min, max) = match &v.kind {
            VariableType::Real {
                start, min, max, ..
            } => (num(*start), num(*min), num(*max)),
            VariableType::Integer {
                start, min, max, ..
            } => (
                start.map(|x| x.to_string()).unwrap_or_default(),
                min.map(|x| x.to_string()).unwrap_or_default(),
                max.map(|x| x.to_string()).unwrap_or_default(),
            ),
            VariableType::Boolean { start, .. } => (
                start.map(|x| x.to_string()).unwrap_or_default(),
                String::new(),
                String::new(),
            ),
            _ => (String::new(), String::new(), String::new()),
        };
        s.push_str(&format!(
            "<tr><td>{}</td><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            v.value_reference,
            esc(&v.name),
            v.kind.base_type().as_str(),
            v.causality.as_str(),
            v.variability.as_str(),
            esc(v.kind.unit().unwrap_or("")),
            esc(&display_unit_cell(md, v)),
            esc(&start),
            esc(&min),
            esc(&max),
            esc(v.description.as_deref().unwrap_or("")),
        ));
    }
    s.push_str("</table>\n</body></html>\n");
    s
}

/// The display-unit cell of a variable: its `displayUnit` with the conversion the
/// `<DisplayUnit>` gives (FMI 2.0 §2.2.2: shown = factor · value + offset), e.g.
/// `deg (= 57.29577951308232 · rad)`; empty without a display unit.
fn display_unit_cell(md: &ModelDescription, v: &ScalarVariable) -> String {
    let Some(d) = v.kind.display_unit() else {
        return String::new();
    };
    let unit = md.unit_of(v).unwrap_or_default();
    match md.unit_definition(&unit).and_then(|u| u.display_unit(d)) {
        Some(du) if du.offset != 0.0 => {
            format!("{d} (= {} · {unit} + {})", du.factor, du.offset)
        }
        Some(du) => format!("{d} (= {} · {unit})", du.factor),
        None => d.to_string(),
    }
}
