//! SSP import of SSDs written by other tools (no `org.nsa-cosim.simulation` annotation;
//! OMSimulator's `org.openmodelica` annotation) and the SSD export: identifier names,
//! OMSimulator's annotation, Enumerations and Units. (The XSD validation of the export and
//! FMPy's reader are in tests/python/test_master.py.)

use nsa_fmi2_testing::fixture::{write_fmu, LinearFmu};
use nsa_master::{run_file, RunOptions, SystemSpec};
use quick_xml::events::Event;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const NS: &str = r#"xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon""#;
const OMS_NS: &str =
    "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd";

struct Env {
    dir: tempfile::TempDir,
    unpack: tempfile::TempDir,
}

impl Env {
    fn new() -> Self {
        Self {
            dir: tempfile::tempdir().expect("tempdir"),
            unpack: tempfile::tempdir().expect("tempdir"),
        }
    }
    fn opts(&self, step: Option<f64>, stop: Option<f64>) -> RunOptions {
        RunOptions {
            step,
            stop,
            keep_traces: true,
            unpack_in: Some(self.unpack.path().to_path_buf()),
            ..Default::default()
        }
    }
    /// The PI loop of master_coupled.rs: plant integrator, controller `u = -0.5 xc - 2 e`.
    fn fmus(&self) -> (PathBuf, PathBuf) {
        let plant = LinearFmu {
            x0: 1.0,
            ..LinearFmu::integrator("Plant")
        };
        let ctrl = LinearFmu {
            a: 0.0,
            b: 1.0,
            c: -0.5,
            d: -2.0,
            ..LinearFmu::integrator("Ctrl")
        };
        let (p, c) = (
            self.dir.path().join("Plant.fmu"),
            self.dir.path().join("Ctrl.fmu"),
        );
        plant.build(self.dir.path(), &p).expect("plant FMU");
        ctrl.build(self.dir.path(), &c).expect("controller FMU");
        (p, c)
    }
    fn toml(&self, name: &str, step: f64, stop: f64) -> PathBuf {
        let p = self.dir.path().join(name);
        std::fs::write(
            &p,
            format!(
                r#"connections = ["plant.y -> controller.u", "controller.y -> plant.u"]
[instances.plant]
fmu = "Plant.fmu"
[instances.controller]
fmu = "Ctrl.fmu"
[simulation]
stop = {stop:?}
step = {step:?}
"#
            ),
        )
        .expect("write system");
        p
    }
    /// An `.ssp` with this SSD text and the two FMUs under `resources/`.
    fn ssp(&self, name: &str, ssd: &str) -> PathBuf {
        let (p, c) = self.fmus();
        let out = self.dir.path().join(name);
        write_fmu(
            &out,
            &[
                ("SystemStructure.ssd", ssd.as_bytes().to_vec()),
                ("resources/Plant.fmu", std::fs::read(p).expect("plant")),
                ("resources/Ctrl.fmu", std::fs::read(c).expect("ctrl")),
            ],
        )
        .expect("write ssp");
        out
    }
}

/// The SSD of the PI loop as a third party writes it: `system_annotations` inside the
/// `ssd:System`, `experiment` after it.
fn third_party_ssd(system_annotations: &str, experiment: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} xmlns:oms="{OMS_NS}" version="1.0" name="pi">
  <ssd:System name="Root">
    <ssd:Elements>
      <ssd:Component name="plant" type="application/x-fmu-sharedlibrary" source="resources/Plant.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="controller" source="resources/Ctrl.fmu"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="plant" startConnector="y" endElement="controller" endConnector="u"/>
      <ssd:Connection startElement="controller" startConnector="y" endElement="plant" endConnector="u"/>
    </ssd:Connections>
    {system_annotations}
  </ssd:System>
  {experiment}
</ssd:SystemStructureDescription>
"#
    )
}

/// What OMSimulator writes on a weakly coupled system (its `oms-ma` fixed-step master).
fn oms_annotation(step: &str) -> String {
    format!(
        r#"<ssd:Annotations>
      <ssc:Annotation type="org.openmodelica">
        <oms:Annotations>
          <oms:SimulationInformation>
            <oms:FixedStepMaster description="oms-ma" stepSize="{step}" absoluteTolerance="0.000100" relativeTolerance="0.000100" />
          </oms:SimulationInformation>
        </oms:Annotations>
      </ssc:Annotation>
    </ssd:Annotations>"#
    )
}

fn nsa_annotation(step: &str) -> String {
    format!(
        r#"<ssd:Annotations><ssc:Annotation type="org.nsa-cosim.simulation"><nsa:Simulation xmlns:nsa="urn:nsa-cosim:simulation" step="{step}"/></ssc:Annotation></ssd:Annotations>"#
    )
}

#[test]
fn third_party_ssd_without_annotation_runs_with_step_and_stop_from_the_caller() {
    let env = Env::new();
    let (h, stop) = (0.01, 0.2);
    let ssp = env.ssp("plain.ssp", &third_party_ssd("", ""));
    // Neither a step nor a stop time in the file: the caller's (the CLI's --step/--stop) apply.
    let r = run_file(&ssp, &env.opts(Some(h), Some(stop)), &mut |_| {}).expect("runs");
    assert_eq!(r.stats.steps, 20);
    let toml = env.toml("pi.toml", h, stop);
    let reference = run_file(&toml, &env.opts(None, None), &mut |_| {}).expect("toml run");
    assert_eq!(r.traces, reference.traces, "the SSD is the TOML system");

    // Missing settings are named, with the file and how to pass them.
    let e = SystemSpec::load(&ssp)
        .expect_err("no step, no stop")
        .to_string();
    assert!(e.contains("plain.ssp"), "{e}");
    assert!(
        e.contains("communication step") && e.contains("--step"),
        "{e}"
    );
    assert!(e.contains("FixedStepMaster"), "{e}");
    let e = run_file(&ssp, &env.opts(Some(h), None), &mut |_| {})
        .expect_err("no stop")
        .to_string();
    assert!(
        e.contains("plain.ssp") && e.contains("stopTime") && e.contains("--stop"),
        "{e}"
    );
}

#[test]
fn omsimulator_annotation_and_default_experiment_give_step_start_and_stop() {
    let env = Env::new();
    let de = r#"<ssd:DefaultExperiment startTime="0.000000" stopTime="0.200000"/>"#;
    let ssp = env.ssp("oms.ssp", &third_party_ssd(&oms_annotation("0.010000"), de));
    let spec = SystemSpec::load(&ssp).expect("OMSimulator SSD");
    assert_eq!(spec.simulation.step, 0.01);
    assert_eq!(spec.simulation.start, 0.0);
    assert_eq!(spec.simulation.stop, 0.2);
    let r = run_file(&ssp, &env.opts(None, None), &mut |_| {}).expect("runs");
    assert_eq!(r.stats.steps, 20);

    // Precedence: the caller > our annotation > OMSimulator's > DefaultExperiment.
    let de_ours = format!(
        r#"<ssd:DefaultExperiment startTime="0" stopTime="0.2">{}</ssd:DefaultExperiment>"#,
        nsa_annotation("0.02")
    );
    let both = env.ssp(
        "both.ssp",
        &third_party_ssd(&oms_annotation("0.010000"), &de_ours),
    );
    assert_eq!(SystemSpec::load(&both).expect("load").simulation.step, 0.02);
    let r = run_file(&both, &env.opts(Some(0.05), Some(0.1)), &mut |_| {}).expect("runs");
    assert_eq!(r.stats.steps, 2, "--step 0.05 --stop 0.1 win over the file");

    let bad = env.ssp("bad.ssp", &third_party_ssd(&oms_annotation("fast"), de));
    let e = SystemSpec::load(&bad)
        .expect_err("bad stepSize")
        .to_string();
    assert!(
        e.contains("bad.ssp") && e.contains("stepSize=\"fast\""),
        "{e}"
    );
}

/// Every element of an XML text as (local name, attributes), in document order.
fn elements(xml: &str) -> Vec<(String, BTreeMap<String, String>)> {
    let mut r = quick_xml::reader::Reader::from_str(xml);
    let mut out = Vec::new();
    loop {
        match r.read_event().expect("well-formed XML") {
            Event::Start(e) | Event::Empty(e) => {
                let name = AsRef::<str>::as_ref(&e.local_name()).to_string();
                let attrs = e
                    .attributes()
                    .map(|a| {
                        let a = a.expect("attribute");
                        (
                            AsRef::<str>::as_ref(&a.key.local_name()).to_string(),
                            a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
                                .expect("value")
                                .into_owned(),
                        )
                    })
                    .collect();
                out.push((name, attrs));
            }
            Event::Eof => break,
            _ => {}
        }
    }
    out
}

fn is_identifier(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(f) if f.is_ascii_alphabetic() || f == '_')
        && c.all(|x| x.is_ascii_alphanumeric() || x == '_')
}

#[test]
fn export_has_identifier_names_and_omsimulator_annotation_and_round_trips() {
    let env = Env::new();
    env.fmus();
    let sys = env.dir.path().join("single-joint-tsm.toml");
    std::fs::write(
        &sys,
        r#"connections = ["the-plant.y -> 2ctrl.u", "2ctrl.y -> the-plant.u"]
[instances.the-plant]
fmu = "Plant.fmu"
[instances.2ctrl]
fmu = "Ctrl.fmu"
[simulation]
start = 0.1
stop = 0.3
step = 0.01
record = ["the-plant.y", "2ctrl.y"]
"#,
    )
    .expect("write");
    let spec = SystemSpec::load(&sys).expect("load");
    let (ssd, _) = nsa_master::ssp::system_structure(&spec).expect("export");
    let els = elements(&ssd);
    let get = |name: &str| -> Vec<&BTreeMap<String, String>> {
        els.iter()
            .filter(|(n, _)| n == name)
            .map(|(_, a)| a)
            .collect()
    };
    assert_eq!(
        get("SystemStructureDescription")[0]["name"],
        "single_joint_tsm"
    );
    assert_eq!(get("System")[0]["name"], "single_joint_tsm");
    let components: Vec<&str> = get("Component")
        .iter()
        .map(|a| a["name"].as_str())
        .collect();
    assert_eq!(components, ["_2ctrl", "the_plant"]);
    for c in get("Connection") {
        assert!(
            is_identifier(&c["startElement"]) && is_identifier(&c["endElement"]),
            "{c:?}"
        );
        assert!(components.contains(&c["startElement"].as_str()), "{c:?}");
        assert!(components.contains(&c["endElement"].as_str()), "{c:?}");
    }
    // OMSimulator's annotation (its fixed-step master) says what our settings say.
    let oms = get("Annotation")
        .into_iter()
        .filter(|a| a["type"] == "org.openmodelica")
        .count();
    assert_eq!(oms, 1, "{ssd}");
    let master = get("FixedStepMaster");
    assert_eq!(master.len(), 1, "{ssd}");
    assert_eq!(master[0]["description"], "oms-ma");
    assert_eq!(master[0]["stepSize"].parse::<f64>().expect("number"), 0.01);
    let de = get("DefaultExperiment")[0];
    assert_eq!(de["startTime"].parse::<f64>().expect("number"), 0.1);
    assert_eq!(de["stopTime"].parse::<f64>().expect("number"), 0.3);
    assert!(
        ssd.contains(&format!("<oms:Annotations xmlns:oms=\"{OMS_NS}\">")),
        "OMSimulator matches the oms: prefix literally: {ssd}"
    );

    // Our import of our export: the same system under the identifier names.
    let ssp = env.dir.path().join("out.ssp");
    nsa_master::ssp::export_ssp(&spec, &ssp).expect("export");
    let back = SystemSpec::load(&ssp).expect("import");
    assert_eq!(
        back.connections,
        ["the_plant.y -> _2ctrl.u", "_2ctrl.y -> the_plant.u"]
    );
    assert_eq!(
        back.simulation.record,
        Some(vec!["the_plant.y".to_string(), "_2ctrl.y".to_string()])
    );
    let a = run_file(&sys, &env.opts(None, None), &mut |_| {}).expect("toml run");
    let b = run_file(&ssp, &env.opts(None, None), &mut |_| {}).expect("ssp run");
    assert_eq!(a.traces.time, b.traces.time);
    assert_eq!(a.traces.values, b.traces.values);
    assert_eq!(b.traces.names, ["the_plant.y", "_2ctrl.y"]);
}

#[test]
fn export_refuses_instance_names_that_sanitise_to_the_same_identifier() {
    let env = Env::new();
    env.fmus();
    let sys = env.dir.path().join("clash.toml");
    std::fs::write(
        &sys,
        "[instances.a-b]\nfmu = \"Plant.fmu\"\n[instances.a_b]\nfmu = \"Ctrl.fmu\"\n[simulation]\nstop = 0.1\nstep = 0.1\n",
    )
    .expect("write");
    let spec = SystemSpec::load(&sys).expect("load");
    let e = nsa_master::ssp::system_structure(&spec)
        .expect_err("clash")
        .to_string();
    assert!(e.contains("'a-b'") && e.contains("'a_b'"), "{e}");
}

/// A model description with every FMI 2.0 type, an Enumeration type and units with and
/// without a BaseUnit (no binary: the export only reads the description).
pub const TYPES_MD: &str =
    include_str!("../../../../tests/python/fixtures/AllTypes/modelDescription.xml");

fn types_fmu(dir: &Path) -> PathBuf {
    let p = dir.join("AllTypes.fmu");
    write_fmu(
        &p,
        &[("modelDescription.xml", TYPES_MD.as_bytes().to_vec())],
    )
    .expect("fmu");
    p
}

#[test]
fn export_writes_enumerations_and_units() {
    let env = Env::new();
    types_fmu(env.dir.path());
    let sys = env.dir.path().join("types.toml");
    std::fs::write(
        &sys,
        "[instances.block]\nfmu = \"AllTypes.fmu\"\nstart = { mode = 2, gain = 1.5 }\n[simulation]\nstop = 1.0\nstep = 0.1\n",
    )
    .expect("write");
    let spec = SystemSpec::load(&sys).expect("load");
    let (ssd, _) = nsa_master::ssp::system_structure(&spec).expect("export");
    let els = elements(&ssd);
    // The type element of each connector, with its attributes.
    let mut types = BTreeMap::new();
    for (i, (n, a)) in els.iter().enumerate() {
        if n == "Connector" {
            types.insert(a["name"].clone(), els[i + 1].clone());
        }
    }
    let ty = |c: &str| {
        let (n, a) = &types[c];
        (
            n.as_str(),
            a.get("name").or(a.get("unit")).map(String::as_str),
        )
    };
    assert_eq!(ty("mode"), ("Enumeration", Some("Mode")));
    assert_eq!(ty("mode_out"), ("Enumeration", Some("Mode")));
    assert_eq!(
        ty("angle"),
        ("Real", Some("rad")),
        "unit of the declared type"
    );
    assert_eq!(ty("torque"), ("Real", Some("N.m")));
    assert_eq!(ty("gain"), ("Real", None), "no unit");
    assert_eq!(ty("label_unit"), ("Real", None), "'label' has no BaseUnit");
    assert_eq!(ty("count"), ("Integer", None));
    assert_eq!(ty("on"), ("Boolean", None));
    assert_eq!(ty("text"), ("String", None));

    // The root's Enumerations and Units, in the XSD's order (System, Enumerations, Units,
    // DefaultExperiment), define what the connectors name.
    let order: Vec<&str> = els
        .iter()
        .map(|(n, _)| n.as_str())
        .filter(|n| ["Enumerations", "Units", "DefaultExperiment"].contains(n))
        .collect();
    assert_eq!(order, ["Enumerations", "Units", "DefaultExperiment"]);
    let enums: Vec<_> = els
        .iter()
        .skip_while(|(n, _)| n != "Enumerations")
        .take_while(|(n, _)| n != "Units")
        .filter(|(n, _)| n == "Enumeration" || n == "Item")
        .map(|(n, a)| {
            format!(
                "{n} {} {}",
                a["name"],
                a.get("value").cloned().unwrap_or_default()
            )
        })
        .collect();
    assert_eq!(
        enums,
        [
            "Enumeration Mode ",
            "Item off 1",
            "Item slow 2",
            "Item fast 3"
        ]
    );
    let units: BTreeMap<_, _> = els
        .iter()
        .enumerate()
        .filter(|(_, (n, _))| n == "Unit")
        .map(|(i, (_, a))| (a["name"].clone(), els[i + 1].1.clone()))
        .collect();
    assert_eq!(units.keys().collect::<Vec<_>>(), ["N.m", "rad"]);
    let nm = &units["N.m"];
    assert_eq!(
        (&nm["kg"][..], &nm["m"][..], &nm["s"][..]),
        ("1", "2", "-2")
    );
    assert_eq!(units["rad"]["rad"], "1");
    assert_eq!(units["rad"].len(), 1, "only non-default attributes");
}

#[test]
fn export_names_an_enumeration_variable_without_its_type() {
    let env = Env::new();
    let md = TYPES_MD.replace(
        r#"<SimpleType name="Mode">"#,
        r#"<SimpleType name="Other">"#,
    );
    let p = env.dir.path().join("AllTypes.fmu");
    write_fmu(&p, &[("modelDescription.xml", md.into_bytes())]).expect("fmu");
    let sys = env.dir.path().join("types.toml");
    std::fs::write(
        &sys,
        "[instances.block]\nfmu = \"AllTypes.fmu\"\n[simulation]\nstop = 1.0\nstep = 0.1\n",
    )
    .expect("write");
    let spec = SystemSpec::load(&sys).expect("load");
    let e = nsa_master::ssp::system_structure(&spec)
        .expect_err("undefined type")
        .to_string();
    assert!(
        e.contains("instance 'block'") && e.contains("mode") && e.contains("'Mode'"),
        "{e}"
    );
}

/// Two components with one name: an error naming the duplicate (it once replaced the first
/// component silently and a connection then reported "no instance named 'plant'").
#[test]
fn two_components_with_one_name_are_refused_naming_it() {
    let env = Env::new();
    let text = third_party_ssd("", "").replace(
        r#"<ssd:Component name="plant" type"#,
        r#"<ssd:Component name="controller" type"#,
    );
    let ssp = env.ssp("dup.ssp", &text);
    let e = run_file(&ssp, &env.opts(Some(0.01), Some(0.1)), &mut |_| {})
        .expect_err("a duplicate name is refused")
        .to_string();
    assert!(
        e.contains("two ssd:Component elements are named 'controller'"),
        "{e}"
    );
    assert!(!e.contains("no instance named"), "{e}");
}

/// A bad start value in an SSD is reported in SSP terms (the component's parameter set), not
/// in the TOML system file's (`[instances.plant.start]`).
#[test]
fn start_value_errors_of_an_ssd_speak_ssp() {
    let env = Env::new();
    let text = third_party_ssd("", "").replace(
        "      </ssd:Component>\n      <ssd:Component name=\"controller\"",
        "        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\" version=\"1.0\" name=\"p\"><ssv:Parameters><ssv:Parameter name=\"no_such_variable\"><ssv:Real value=\"1.0\"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>\n      </ssd:Component>\n      <ssd:Component name=\"controller\"",
    );
    assert!(text.contains("no_such_variable"));
    let ssp = env.ssp("bad-start.ssp", &text);
    let e = run_file(&ssp, &env.opts(Some(0.01), Some(0.1)), &mut |_| {})
        .expect_err("an unknown variable is refused")
        .to_string();
    assert!(e.contains("no_such_variable"), "{e}");
    assert!(e.contains("ParameterSet of component 'plant'"), "{e}");
    assert!(!e.contains("[instances."), "{e}");
}
