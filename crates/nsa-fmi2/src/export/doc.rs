//! The documentation of an FMU, generated from the same model description as the XML (so from
//! the same variable table): the `documentation/index.html` page packaged into the FMU, and a
//! markdown page of its variables for the project's book (`docs/src/reference/variables/`).

use crate::description::{Causality, ModelDescription, ScalarVariable, VariableType};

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
        let (start, min, max) = start_min_max(v);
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

/// The start, min and max cells of a variable (empty where the type has none or the
/// variable does not declare one).
fn start_min_max(v: &ScalarVariable) -> (String, String, String) {
    let int = |x: &Option<i32>| x.map(|x| x.to_string()).unwrap_or_default();
    match &v.kind {
        VariableType::Real {
            start, min, max, ..
        } => (num(*start), num(*min), num(*max)),
        VariableType::Integer {
            start, min, max, ..
        }
        | VariableType::Enumeration {
            start, min, max, ..
        } => (int(start), int(min), int(max)),
        VariableType::Boolean { start, .. } => (
            start.map(|x| x.to_string()).unwrap_or_default(),
            String::new(),
            String::new(),
        ),
        VariableType::String { start, .. } => (
            start.clone().unwrap_or_default(),
            String::new(),
            String::new(),
        ),
        VariableType::Float32 {
            start, min, max, ..
        } => (num(start.map(f64::from)), num(*min), num(*max)),
        VariableType::Int {
            start, min, max, ..
        } => {
            let int = |x: &Option<i128>| x.map(|x| x.to_string()).unwrap_or_default();
            (int(start), int(min), int(max))
        }
        VariableType::Binary { start, .. } => (
            start
                .as_ref()
                .map(|b| b.iter().map(|x| format!("{x:02x}")).collect())
                .unwrap_or_default(),
            String::new(),
            String::new(),
        ),
    }
}

/// The sections of the markdown page, in this order; a causality without variables gets none.
const SECTIONS: [(Causality, &str); 6] = [
    (Causality::Input, "Inputs"),
    (Causality::Output, "Outputs"),
    (Causality::Parameter, "Parameters"),
    (Causality::CalculatedParameter, "Calculated parameters"),
    (Causality::Local, "Local variables"),
    (Causality::Independent, "Independent variable"),
];

/// Text in a markdown table cell: the characters markdown would read as markup are escaped
/// (a `|` would end the cell), and a line break becomes a space.
fn md_cell(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\\' | '|' | '*' | '_' | '`' | '[' | ']' | '#' | '~' => {
                out.push('\\');
                out.push(c);
            }
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            '\n' | '\r' => out.push(' '),
            _ => out.push(c),
        }
    }
    out
}

/// Text in a markdown code span of a table cell (a variable name): only `|` needs escaping.
fn md_code(s: &str) -> String {
    format!("`{}`", s.replace('|', "\\|"))
}

/// The markdown page of the variables, one table per causality (inputs, outputs, parameters,
/// ...), each row a variable in the order of the model description: value reference, name,
/// type, variability, unit, display unit, start, min, max and description, as the XML
/// declares them. The project's book commits these pages; a test of each FMU crate renders
/// the page again and compares it with the committed file.
pub fn variables_markdown(md: &ModelDescription) -> String {
    let mut s = String::new();
    s.push_str(&format!("# {}\n\n", md.model_name));
    s.push_str(
        "<!-- Generated from the FMU's variable table by \
         nsa_fmi2::export::doc::variables_markdown; do not edit (the book's Tests page, \
         \"Generated pages\", says how to regenerate it). -->\n\n",
    );
    if let Some(d) = &md.description {
        s.push_str(&md_cell(d));
        s.push_str("\n\n");
    }
    s.push_str("FMI 2.0 Co-Simulation");
    if let Some(cs) = &md.co_simulation {
        s.push_str(&format!(", model identifier `{}`", cs.model_identifier));
    }
    s.push_str(&format!(
        ", GUID `{}`, {} variables.",
        md.guid,
        md.model_variables.len()
    ));
    if let Some(de) = &md.default_experiment {
        let part = |name: &str, x: Option<f64>| x.map(|x| format!(" {name} {x:?}"));
        let parts: Vec<String> = [
            part("start", de.start_time),
            part("stop", de.stop_time),
            part("step", de.step_size),
            part("tolerance", de.tolerance),
        ]
        .into_iter()
        .flatten()
        .collect();
        if !parts.is_empty() {
            s.push_str(&format!(" Default experiment:{}.", parts.join(",")));
        }
    }
    s.push_str(
        " The display unit column gives the conversion a tool shows (FMI 2.0 §2.2.2); \
         `fmi2GetReal`/`fmi2SetReal` and the start values are in the unit.\n",
    );
    for (causality, title) in SECTIONS {
        let vars: Vec<&ScalarVariable> = md
            .model_variables
            .iter()
            .filter(|v| v.causality == causality)
            .collect();
        if vars.is_empty() {
            continue;
        }
        s.push_str(&format!("\n## {title}\n\n"));
        s.push_str("| vr | name | type | variability | unit | display unit | start | min | max | description |\n");
        s.push_str("|---:|---|---|---|---|---|---|---|---|---|\n");
        for v in vars {
            let (start, min, max) = start_min_max(v);
            let cells = [
                v.value_reference.to_string(),
                md_code(&v.name),
                v.kind.base_type().as_str().to_string(),
                v.variability.as_str().to_string(),
                md_cell(&md.unit_of(v).unwrap_or_default()),
                md_cell(&display_unit_cell(md, v)),
                md_cell(&start),
                md_cell(&min),
                md_cell(&max),
                md_cell(v.description.as_deref().unwrap_or("")),
            ];
            s.push_str(&format!("| {} |\n", cells.join(" | ")));
        }
    }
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
