//! The model description the export layer generates: structural invariants of the fixture's
//! XML (parsed back with quick-xml), and the checks of the table builder.

use std::collections::{HashMap, HashSet};

use nsa_fmi2::description::DefaultExperiment;
use nsa_fmi2::export::{
    build_table, CoSimModel, ModelError, ModelInfo, StateError, StateReader, StateWriter,
    TableBuilder, TableError,
};
use nsa_fmi2::xml_write::xml_f64;
use quick_xml::events::Event;

/// Every element of the XML as (path, attributes).
fn elements(xml: &str) -> Vec<(String, HashMap<String, String>)> {
    let mut r = quick_xml::Reader::from_str(xml);
    let mut path: Vec<String> = Vec::new();
    let mut out = Vec::new();
    loop {
        let ev = r.read_event().expect("well-formed XML");
        let (e, empty) = match &ev {
            Event::Start(e) => (e.clone(), false),
            Event::Empty(e) => (e.clone(), true),
            Event::End(_) => {
                path.pop();
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let name = e.name().0.to_string();
        path.push(name);
        let attrs = e
            .attributes()
            .map(|a| {
                let a = a.unwrap();
                (
                    a.key.0.to_string(),
                    a.normalized_value(quick_xml::XmlVersion::Explicit1_0)
                        .unwrap()
                        .into_owned(),
                )
            })
            .collect();
        out.push((path.join("/"), attrs));
        if empty {
            path.pop();
        }
    }
    out
}

#[test]
fn fixture_xml_structural_invariants() {
    let xml = crate::export_support::xml();
    let els = elements(&xml);
    let root = &els[0];
    assert_eq!(root.0, "fmiModelDescription");
    assert_eq!(root.1["fmiVersion"], "2.0");
    let guid = &root.1["guid"];
    assert_eq!(guid.len(), 38);
    assert!(guid.starts_with('{') && guid.ends_with('}'));
    assert_eq!(
        guid.chars().filter(|&c| c == '-').count(),
        4,
        "GUID format {guid}"
    );

    let vars: Vec<&HashMap<String, String>> = els
        .iter()
        .filter(|(p, _)| p == "fmiModelDescription/ModelVariables/ScalarVariable")
        .map(|(_, a)| a)
        .collect();
    assert!(vars.len() >= 10);
    let names: HashSet<&str> = vars.iter().map(|v| v["name"].as_str()).collect();
    assert_eq!(names.len(), vars.len(), "names unique");
    let vrs: HashSet<&str> = vars.iter().map(|v| v["valueReference"].as_str()).collect();
    assert_eq!(vrs.len(), vars.len(), "value references unique");

    let outputs: Vec<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v["causality"] == "output")
        .map(|(i, _)| i + 1)
        .collect();
    let inputs: HashSet<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v["causality"] == "input")
        .map(|(i, _)| i + 1)
        .collect();
    let listed: Vec<(usize, Option<String>)> = els
        .iter()
        .filter(|(p, _)| p == "fmiModelDescription/ModelStructure/Outputs/Unknown")
        .map(|(_, a)| (a["index"].parse().unwrap(), a.get("dependencies").cloned()))
        .collect();
    let listed_idx: Vec<usize> = listed.iter().map(|(i, _)| *i).collect();
    assert_eq!(
        listed_idx, outputs,
        "every output listed exactly once, in order"
    );
    for (i, deps) in &listed {
        let deps = deps.as_ref().expect("explicit dependencies");
        for d in deps.split_whitespace() {
            let d: usize = d.parse().unwrap();
            assert!(
                inputs.contains(&d),
                "output {i} depends on {d}, not an input"
            );
        }
    }
    // The acceleration depends on the force, the position does not.
    let idx = |n: &str| vars.iter().position(|v| v["name"] == n).unwrap() + 1;
    let deps_of = |n: &str| {
        listed
            .iter()
            .find(|(i, _)| *i == idx(n))
            .unwrap()
            .1
            .clone()
            .unwrap()
    };
    assert_eq!(deps_of("a"), idx("F").to_string());
    assert_eq!(deps_of("x"), "");
    let initial: Vec<usize> = els
        .iter()
        .filter(|(p, _)| p == "fmiModelDescription/ModelStructure/InitialUnknowns/Unknown")
        .map(|(_, a)| a["index"].parse().unwrap())
        .collect();
    assert_eq!(initial, outputs, "InitialUnknowns = the calculated outputs");
    // Their dependencies are declared (an absent list means "every known", inputs included,
    // which makes importers see an algebraic loop at initialisation): the parameters, plus the
    // inputs the output depends on directly at a communication point, no other input.
    let parameters: HashSet<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v["causality"] == "parameter")
        .map(|(i, _)| i + 1)
        .collect();
    let init_deps = |n: &str| -> HashSet<usize> {
        let a = els
            .iter()
            .find(|(p, a)| {
                p == "fmiModelDescription/ModelStructure/InitialUnknowns/Unknown"
                    && a["index"] == idx(n).to_string()
            })
            .map(|(_, a)| a)
            .unwrap();
        a.get("dependencies")
            .unwrap_or_else(|| panic!("InitialUnknown {n} declares no dependencies"))
            .split_whitespace()
            .map(|d| d.parse().unwrap())
            .collect()
    };
    assert!(!parameters.is_empty());
    assert_eq!(
        init_deps("x"),
        parameters,
        "x at initialisation: parameters only"
    );
    let mut a_deps = parameters.clone();
    a_deps.insert(idx("F"));
    assert_eq!(
        init_deps("a"),
        a_deps,
        "a at initialisation: parameters and F"
    );

    // Units used are defined, each with a BaseUnit.
    let units: HashSet<&str> = els
        .iter()
        .filter(|(p, _)| p == "fmiModelDescription/UnitDefinitions/Unit")
        .map(|(_, a)| a["name"].as_str())
        .collect();
    for (p, a) in &els {
        if p.ends_with("ScalarVariable/Real") {
            if let Some(u) = a.get("unit") {
                assert!(units.contains(u.as_str()), "unit {u} not defined");
            }
        }
    }
    let base_units = els
        .iter()
        .filter(|(p, _)| p == "fmiModelDescription/UnitDefinitions/Unit/BaseUnit")
        .count();
    assert_eq!(base_units, units.len());
    let n_m = els
        .iter()
        .position(|(p, a)| p.ends_with("/Unit") && a["name"] == "N/m")
        .unwrap();
    assert_eq!(els[n_m + 1].1["kg"], "1");
    assert_eq!(els[n_m + 1].1["s"], "-2");

    // Inputs and parameters have start values, calculated outputs do not.
    for (k, (p, a)) in els.iter().enumerate() {
        if p == "fmiModelDescription/ModelVariables/ScalarVariable" {
            let ty = &els[k + 1].1;
            let has_start = ty.contains_key("start");
            match a["causality"].as_str() {
                "input" | "parameter" => assert!(has_start, "{} needs a start", a["name"]),
                _ => assert!(!has_start, "{} must not have a start", a["name"]),
            }
            if a["causality"] == "input" {
                assert!(!a.contains_key("initial"), "inputs have no initial");
            }
        }
    }
    let cs = &els
        .iter()
        .find(|(p, _)| p == "fmiModelDescription/CoSimulation")
        .unwrap()
        .1;
    assert_eq!(cs["modelIdentifier"], "Oscillator");
    assert_eq!(cs["canGetAndSetFMUstate"], "true");
    assert_eq!(cs["canSerializeFMUstate"], "true");
    assert_eq!(cs["providesDirectionalDerivative"], "false");
    let cats: Vec<&str> = els
        .iter()
        .filter(|(p, _)| p == "fmiModelDescription/LogCategories/Category")
        .map(|(_, a)| a["name"].as_str())
        .collect();
    assert!(cats.contains(&"logStatusError") && cats.contains(&"logAll"));
}

#[test]
fn reals_round_trip_exactly_through_the_xml_format() {
    for x in [
        0.1,
        1.0 / 3.0,
        -2.5e-300,
        6.02214076e23,
        f64::MIN_POSITIVE,
        f64::MAX,
        -0.0,
        1e-9,
    ] {
        let s = xml_f64(x);
        let back: f64 = s.parse().unwrap();
        assert_eq!(back.to_bits(), x.to_bits(), "{x} -> {s}");
    }
    assert_eq!(xml_f64(f64::INFINITY), "INF");
    assert_eq!(xml_f64(f64::NEG_INFINITY), "-INF");
}

// ---- the table builder's checks, on a tiny model defined here ----

#[derive(Clone, Default)]
struct Tiny {
    u: f64,
    y: f64,
    flavour: u8,
}

impl CoSimModel for Tiny {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "Tiny".into(),
            model_identifier: "Tiny".into(),
            description: "test <model> & \"quotes\"".into(),
            author: String::new(),
            version: "1".into(),
            license: String::new(),
            default_experiment: DefaultExperiment::default(),
            variable_step: true,
        }
    }
    fn variables(t: &mut TableBuilder<Self>) {
        t.real("u", "input").input().unit("N.m").access(
            |m| m.u,
            |m, v| {
                m.u = v;
                Ok(())
            },
        );
        t.real("y", "output")
            .output()
            .unit("rad")
            .depends_on(&["u"])
            .get(|m| m.y);
    }
    fn do_step(&mut self, _t: f64, _h: f64) -> Result<(), ModelError> {
        Ok(())
    }
    fn write_state(&self, w: &mut StateWriter) {
        w.f64(self.u);
    }
    fn read_state(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError> {
        self.u = r.f64()?;
        Ok(())
    }
}

fn tiny_with(extra: fn(&mut TableBuilder<Tiny>)) -> Result<(), TableError> {
    let mut b = TableBuilder::new(Tiny::info());
    Tiny::variables(&mut b);
    extra(&mut b);
    b.finish(&Tiny::default()).map(|_| ())
}

#[test]
fn the_builder_refuses_inconsistent_tables() {
    assert!(tiny_with(|_| {}).is_ok());
    assert_eq!(
        tiny_with(|t| t.real("u", "again").output().get(|m| m.y)),
        Err(TableError::DuplicateName("u".into()))
    );
    assert!(matches!(
        tiny_with(|t| t.real("z", "").output().depends_on(&["y"]).get(|m| m.y)),
        Err(TableError::BadDependency { .. })
    ));
    assert!(matches!(
        tiny_with(|t| t.real("z", "").output().unit("furlong").get(|m| m.y)),
        Err(TableError::UnknownUnit { .. })
    ));
    assert!(matches!(
        tiny_with(|t| t.real("p", "").parameter().get(|m| m.y)),
        Err(TableError::Invalid { .. })
    ));
    assert!(matches!(
        tiny_with(|t| t.integer("n", "").input().access(|_| 0, |_, _| Ok(()))),
        Ok(())
    ));
    assert!(matches!(
        tiny_with(|t| t
            .real("p", "")
            .parameter()
            .min(1.0)
            .access(|_| 0.0, |_, _| Ok(()))),
        Err(TableError::Invalid { .. })
    ));
    let _ = Tiny::default().flavour;
}

#[test]
fn xml_escapes_and_guid_tracks_the_interface() {
    let t = build_table::<Tiny>().unwrap();
    assert!(t
        .xml()
        .expect("xml")
        .contains("test &lt;model&gt; &amp; &quot;quotes&quot;"));
    assert_eq!(t.vr("u"), Some(0));
    assert_eq!(t.vr("y"), Some(1));
    let mut b = TableBuilder::new(Tiny::info());
    Tiny::variables(&mut b);
    b.real("extra", "").output().get(|m| m.y);
    let t2 = b.finish(&Tiny::default()).unwrap();
    assert_ne!(t.guid(), t2.guid(), "a new variable changes the GUID");
    assert_eq!(
        t.guid(),
        build_table::<Tiny>().unwrap().guid(),
        "deterministic"
    );
    // The description round-trips through the data model it was written from.
    let md = t.model_description();
    assert_eq!(
        md.unit_of(md.variable("u").unwrap()).as_deref(),
        Some("N.m")
    );
    assert_eq!(md.model_structure.outputs[0].dependencies, Some(vec![1]));
}

#[test]
fn the_fixture_description_passes_the_structural_check_after_a_round_trip_through_xml() {
    let md = nsa_fmi2::xml_read::parse_model_description(&crate::export_support::xml()).unwrap();
    assert_eq!(
        nsa_fmi2::export::check_model_description(&md),
        Vec::<String>::new()
    );
    // And the check does catch violations.
    let mut bad = md.clone();
    bad.model_variables[1].name = bad.model_variables[0].name.clone();
    bad.model_structure.outputs.pop();
    bad.guid = "not-a-guid".into();
    let errs = nsa_fmi2::export::check_model_description(&bad);
    assert!(
        errs.iter().any(|e| e.contains("name used twice")),
        "{errs:?}"
    );
    assert!(
        errs.iter().any(|e| e.contains("<Outputs> lists")),
        "{errs:?}"
    );
    assert!(errs.iter().any(|e| e.contains("guid")), "{errs:?}");
}
