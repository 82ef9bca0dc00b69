//! SSP (System Structure and Parameterization, schemas in `tests/schemas/ssp/`) export and
//! import of a system.
//!
//! Export writes an `.ssp` zip with `SystemStructure.ssd` (SSD version 1.0, valid against
//! `SystemStructureDescription.xsd` and FMPy's SSD reader) and the FMUs under `resources/`.
//! Each instance is an `ssd:Component` with one `ssd:Connector` per input, output and parameter
//! of its FMU, typed with every FMI 2.0 type: `ssc:Real` (with the variable's `unit`, or its
//! declared type's, when the FMU defines that unit with a `BaseUnit`; the root's `ssd:Units`
//! then holds the `ssc:Unit`), `ssc:Integer`, `ssc:Boolean`, `ssc:String` and
//! `ssc:Enumeration name="..."` naming the variable's declared type, whose items go into the
//! root's `ssd:Enumerations`. A unit without a `BaseUnit` (FMI 2.0 section 2.2.2 allows it,
//! SSP's `ssc:Unit` requires one) is left off the connector; SSP then takes the unit of the
//! FMU variable. Start values are an inline `ssv:ParameterSet` in the component's
//! `ssd:ParameterBindings`; connections are `ssd:Connection`s; start and stop go into
//! `ssd:DefaultExperiment`, and the settings SSP has no element for (step, algorithm, output
//! interval, recorded variables, tolerances) into an `ssc:Annotation` of type
//! `org.nsa-cosim.simulation` there, which other tools ignore.
//!
//! **OMSimulator.** Its `oms_importFile` takes the system type and the step from its own
//! annotation only and wants identifier names, so the export also writes, on the `ssd:System`,
//! an `ssc:Annotation` of type `org.openmodelica` with `oms:FixedStepMaster` (`oms-ma`,
//! `stepSize`, tolerances; `oms:VariableStepMaster` `oms-mav` for `adaptive`), and it writes
//! the model, system and component names as identifiers `[A-Za-z_][A-Za-z0-9_]*` (see
//! [`identifier`]: `single-joint-tsm` becomes `single_joint_tsm`), renaming the instances
//! consistently in connections, parameter sets and recorded variables. Two instances whose
//! names become the same identifier are an error. FMU variable names are kept as they are.
//!
//! A system with `sources` (time-varying inputs) is **not exported**: SSD 1.0 has no element
//! for a signal generator (an `ssv` parameter is a constant), and an annotation other tools
//! ignore would silently run a different experiment there. [`system_structure`] fails with an
//! error naming the first source; remove the sources (or model them as an FMU) to export.
//!
//! Import reads the same structure (any SSD with FMU components, inline parameter sets and
//! connections; nested systems and parameter mappings are not supported and are reported),
//! including SSDs other tools write. The simulation settings come from, in this order of
//! precedence (see [`parse_ssd_with`]):
//!
//! 1. the caller's [`SettingOverrides`] (the CLI's `--step` / `--stop`);
//! 2. our `org.nsa-cosim.simulation` annotation (step, algorithm, ...);
//! 3. OMSimulator's `org.openmodelica` annotation on the system
//!    (`oms:SimulationInformation/oms:FixedStepMaster/@stepSize`);
//! 4. `ssd:DefaultExperiment` (`startTime`, default 0, and `stopTime`).
//!
//! A step or stop time none of them gives is an error naming the file, what is missing and
//! how to pass it. The archive is unpacked into a temporary directory that lives as long as
//! the returned spec.

use crate::system::{
    split_ref, Algorithm, InstanceSpec, SettingOverrides, Settings, StartValue, SystemError,
    SystemSpec,
};
use nsa_fmi2::description::{
    BaseType, BaseUnit, Causality, EnumerationItem, ModelDescription, ScalarVariable, VariableType,
};
use nsa_fmi2::import::unzip::{self, UnzipError};
use nsa_fmi2::import::{Limits, ENV_MAX_DESCRIPTION_BYTES, ENV_MAX_UNPACKED_BYTES};
use quick_xml::events::{BytesStart, Event};
use quick_xml::reader::Reader;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
const NS_NSA: &str = "urn:nsa-cosim:simulation";
const ANNOTATION_TYPE: &str = "org.nsa-cosim.simulation";
/// OMSimulator's annotation type and namespace (it matches the `oms:` prefix literally).
const OMS_ANNOTATION_TYPE: &str = "org.openmodelica";
const NS_OMS: &str =
    "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd";

/// Keeps an unpacked `.ssp` alive as long as a spec refers to its FMUs.
#[derive(Debug, Clone, Default)]
pub struct Unpacked(pub Option<Arc<tempfile::TempDir>>);

impl PartialEq for Unpacked {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

fn ssp_err(file: &Path, m: impl Into<String>) -> SystemError {
    SystemError::Ssp {
        file: file.to_path_buf(),
        message: m.into(),
    }
}

/// Puts `instance.variable = value` overrides into the spec's start values.
pub fn apply_overrides(
    spec: &mut SystemSpec,
    overrides: &[(String, StartValue)],
) -> Result<(), SystemError> {
    for (r, v) in overrides {
        let (i, var) = split_ref(r).ok_or_else(|| SystemError::Toml {
            file: spec.source.clone(),
            message: format!("--set {r}: expected instance.variable"),
        })?;
        let inst = spec.instances.get_mut(i).ok_or_else(|| SystemError::Toml {
            file: spec.source.clone(),
            message: format!("--set {r}: no instance named '{i}'"),
        })?;
        inst.start.insert(var.to_string(), v.clone());
    }
    Ok(())
}

/// `text` as an identifier `[A-Za-z_][A-Za-z0-9_]*`, the names OMSimulator accepts: every
/// other character becomes `_`, and a leading digit (or an empty name) gets a `_` in front.
/// Identifiers are returned unchanged.
pub fn identifier(text: &str) -> String {
    let mut o: String = text
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if !o.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_') {
        o.insert(0, '_');
    }
    o
}

/// The `ssd:Enumerations` and `ssd:Units` the connectors refer to, with the instance that
/// defined each first (for the error when two FMUs define the same name differently).
#[derive(Default)]
struct Definitions {
    enumerations: BTreeMap<String, (Vec<EnumerationItem>, String)>,
    units: BTreeMap<String, (BaseUnit, String)>,
}

/// The `ssc:` type element of a connector for variable `v` of instance `iname`.
fn type_element(
    md: &ModelDescription,
    v: &ScalarVariable,
    iname: &str,
    defs: &mut Definitions,
    file: &Path,
) -> Result<String, SystemError> {
    match &v.kind {
        VariableType::Real { .. } => {
            let unit = md.unit_of(v).and_then(|u| {
                let bu = md.unit_definition(&u)?.base_unit?;
                Some((u, bu))
            });
            let Some((u, bu)) = unit else {
                return Ok("<ssc:Real/>".to_string());
            };
            if let Some((other, first)) = defs.units.get(&u) {
                if *other != bu {
                    return Err(ssp_err(
                        file,
                        format!(
                            "unit '{u}' is defined differently by the FMUs of instances                              '{first}' and '{iname}' (their BaseUnits differ); an SSD has one                              definition per unit name"
                        ),
                    ));
                }
            } else {
                defs.units.insert(u.clone(), (bu, iname.to_string()));
            }
            Ok(format!(r#"<ssc:Real unit="{}"/>"#, esc(&u)))
        }
        VariableType::Enumeration { declared_type, .. } => {
            let t = md
                .simple_type(declared_type)
                .filter(|t| t.base_type == BaseType::Enumeration && !t.items.is_empty())
                .ok_or_else(|| {
                    ssp_err(
                        file,
                        format!(
                            "instance '{iname}': Enumeration variable '{}' has declaredType                              '{declared_type}', which the FMU's TypeDefinitions do not define                              as an Enumeration with items (FMI 2.0 section 2.2.3)",
                            v.name
                        ),
                    )
                })?;
            if let Some((other, first)) = defs.enumerations.get(declared_type) {
                if *other != t.items {
                    return Err(ssp_err(
                        file,
                        format!(
                            "enumeration type '{declared_type}' is defined differently by the                              FMUs of instances '{first}' and '{iname}'; an SSD has one                              definition per enumeration name"
                        ),
                    ));
                }
            } else {
                defs.enumerations
                    .insert(declared_type.clone(), (t.items.clone(), iname.to_string()));
            }
            Ok(format!(
                r#"<ssc:Enumeration name="{}"/>"#,
                esc(declared_type)
            ))
        }
        k => Ok(format!("<ssc:{}/>", k.base_type().as_str())),
    }
}

/// The attributes of an `ssc:BaseUnit` that differ from the defaults (exponents 0, factor 1,
/// offset 0).
fn base_unit_attrs(b: &BaseUnit) -> String {
    let mut a = String::new();
    for (k, v) in [
        ("kg", b.kg),
        ("m", b.m),
        ("s", b.s),
        ("A", b.a),
        ("K", b.k),
        ("mol", b.mol),
        ("cd", b.cd),
        ("rad", b.rad),
    ] {
        if v != 0 {
            let _ = write!(a, r#" {k}="{v}""#);
        }
    }
    if b.factor != 1.0 {
        let _ = write!(a, r#" factor="{:?}""#, b.factor);
    }
    if b.offset != 0.0 {
        let _ = write!(a, r#" offset="{:?}""#, b.offset);
    }
    a
}

/// The identifier each instance is exported under (see [`identifier`]); an error if two
/// instances would get the same one.
fn instance_identifiers(spec: &SystemSpec) -> Result<BTreeMap<&str, String>, SystemError> {
    let mut ids: BTreeMap<&str, String> = BTreeMap::new();
    let mut taken: BTreeMap<String, &str> = BTreeMap::new();
    for name in spec.instances.keys() {
        let id = identifier(name);
        if let Some(other) = taken.get(&id) {
            return Err(ssp_err(
                &spec.source,
                format!(
                    "instances '{other}' and '{name}' would both be exported as '{id}' (SSD \
                     names are written as identifiers for OMSimulator); rename one"
                ),
            ));
        }
        taken.insert(id.clone(), name);
        ids.insert(name, id);
    }
    Ok(ids)
}

/// The `SystemStructure.ssd` text of a system and the FMU files it refers to
/// (`(archive path, file on disk)`).
///
/// Written in steps: the root and the `ssd:System` with one `ssd:Component` per instance
/// (`write_component`), the `ssd:Connections` (`write_connections`), OMSimulator's annotation
/// (`write_oms_annotation`), the root's `ssd:Enumerations` and `ssd:Units`
/// (`write_definitions`) and the `ssd:DefaultExperiment` (`write_default_experiment`).
pub fn system_structure(
    spec: &SystemSpec,
) -> Result<(String, Vec<(String, PathBuf)>), SystemError> {
    let stem = spec
        .source
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("system")
        .trim_end_matches(".system");
    let name = identifier(stem);
    if let Some(src) = spec.sources.first() {
        return Err(ssp_err(
            &spec.source,
            format!(
                "source '{}' ({}) and {} more: time-varying sources cannot be expressed in SSD 1.0 \
                 (no signal generator element; an ssv parameter is constant), so the system is \
                 not exported; remove the sources or model them as an FMU",
                src.to,
                src.signal.kind(),
                spec.sources.len() - 1
            ),
        ));
    }
    let ids = instance_identifiers(spec)?;
    let mut defs = Definitions::default();
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<ssd:SystemStructureDescription xmlns:ssd="{NS_SSD}" xmlns:ssc="{NS_SSC}" xmlns:ssv="{NS_SSV}" version="1.0" name="{}" generationTool="nsa-cosim">"#,
        esc(&name)
    );
    let _ = writeln!(x, r#"  <ssd:System name="{}">"#, esc(&name));
    if !spec.instances.is_empty() {
        let _ = writeln!(x, "    <ssd:Elements>");
    }
    for (iname, inst) in &spec.instances {
        write_component(&mut x, spec, iname, inst, &ids, &mut defs, &mut files)?;
    }
    if !spec.instances.is_empty() {
        let _ = writeln!(x, "    </ssd:Elements>");
    }
    write_connections(&mut x, spec, &ids)?;
    write_oms_annotation(&mut x, &spec.simulation);
    let _ = writeln!(x, "  </ssd:System>");
    write_definitions(&mut x, &defs);
    write_default_experiment(&mut x, &spec.simulation, &ids);
    let _ = writeln!(x, "</ssd:SystemStructureDescription>");
    Ok((x, files))
}

/// One instance's `ssd:Component`: its FMU under `resources/` (added to `files` once per FMU
/// file), a connector per input, output and parameter, and its start values as an inline
/// `ssv:ParameterSet`.
fn write_component(
    x: &mut String,
    spec: &SystemSpec,
    iname: &str,
    inst: &InstanceSpec,
    ids: &BTreeMap<&str, String>,
    defs: &mut Definitions,
    files: &mut Vec<(String, PathBuf)>,
) -> Result<(), SystemError> {
    let id = &ids[iname];
    let path = spec.fmu_path(inst);
    let md = nsa_fmi2::import::read_model_description(&path)
        .map_err(|e| ssp_err(&spec.source, format!("instance '{iname}': {e}")))?;
    let source = match files.iter().find(|(_, p)| *p == path) {
        Some((a, _)) => a.clone(),
        None => {
            let stem = path
                .file_name()
                .and_then(|s| s.to_str())
                .unwrap_or("model.fmu")
                .to_string();
            let mut a = format!("resources/{stem}");
            if files.iter().any(|(b, _)| *b == a) {
                a = format!("resources/{id}-{stem}");
            }
            files.push((a.clone(), path.clone()));
            a
        }
    };
    let _ = writeln!(
        x,
        r#"      <ssd:Component name="{}" type="application/x-fmu-sharedlibrary" source="{}">"#,
        esc(id),
        esc(&source)
    );
    let connectors: Vec<_> = md
        .model_variables
        .iter()
        .filter(|v| {
            matches!(
                v.causality,
                Causality::Input | Causality::Output | Causality::Parameter
            )
        })
        .collect();
    if !connectors.is_empty() {
        let _ = writeln!(x, "        <ssd:Connectors>");
        for v in connectors {
            let ty = type_element(&md, v, iname, defs, &spec.source)?;
            let _ = writeln!(
                x,
                r#"          <ssd:Connector name="{}" kind="{}">{ty}</ssd:Connector>"#,
                esc(&v.name),
                v.causality.as_str(),
            );
        }
        let _ = writeln!(x, "        </ssd:Connectors>");
    }
    if !inst.start.is_empty() {
        let _ = writeln!(x, "        <ssd:ParameterBindings>");
        let _ = writeln!(x, "          <ssd:ParameterBinding>");
        let _ = writeln!(x, "            <ssd:ParameterValues>");
        let _ = writeln!(
            x,
            r#"              <ssv:ParameterSet version="1.0" name="{}">"#,
            esc(id)
        );
        let _ = writeln!(x, "                <ssv:Parameters>");
        for (var, value) in inst.start.iter() {
            let el = ssv_value(&md, &spec.source, iname, var, value)?;
            let _ = writeln!(
                x,
                r#"                  <ssv:Parameter name="{}">{el}</ssv:Parameter>"#,
                esc(var)
            );
        }
        let _ = writeln!(x, "                </ssv:Parameters>");
        let _ = writeln!(x, "              </ssv:ParameterSet>");
        let _ = writeln!(x, "            </ssd:ParameterValues>");
        let _ = writeln!(x, "          </ssd:ParameterBinding>");
        let _ = writeln!(x, "        </ssd:ParameterBindings>");
    }
    let _ = writeln!(x, "      </ssd:Component>");
    Ok(())
}

/// The `ssv:` element of start value `iname.var = value`, typed by the FMU variable; an error
/// when the FMU has no such variable or the value does not fit its type.
fn ssv_value(
    md: &ModelDescription,
    file: &Path,
    iname: &str,
    var: &str,
    value: &StartValue,
) -> Result<String, SystemError> {
    let base = md
        .variable(var)
        .map(|v| v.kind.base_type())
        .ok_or_else(|| {
            ssp_err(
                file,
                format!("start value {iname}.{var}: the FMU has no such variable"),
            )
        })?;
    Ok(match (base, value) {
        (BaseType::Real, StartValue::Float(f)) => {
            format!(r#"<ssv:Real value="{f:?}"/>"#)
        }
        (BaseType::Real, StartValue::Int(i)) => {
            format!(r#"<ssv:Real value="{:?}"/>"#, *i as f64)
        }
        (BaseType::Integer, StartValue::Int(i)) => {
            format!(r#"<ssv:Integer value="{i}"/>"#)
        }
        (BaseType::Enumeration, StartValue::Int(i)) => {
            format!(r#"<ssv:Integer value="{i}"/>"#)
        }
        (BaseType::Boolean, StartValue::Bool(b)) => {
            format!(r#"<ssv:Boolean value="{b}"/>"#)
        }
        (BaseType::String, StartValue::Str(s)) => {
            format!(r#"<ssv:String value="{}"/>"#, esc(s))
        }
        (b, v) => {
            return Err(ssp_err(
                file,
                format!(
                    "start value {iname}.{var} = {v} does not fit its type {}",
                    b.as_str()
                ),
            ))
        }
    })
}

/// The `ssd:Connections`, with the instances' exported names.
fn write_connections(
    x: &mut String,
    spec: &SystemSpec,
    ids: &BTreeMap<&str, String>,
) -> Result<(), SystemError> {
    if spec.connections.is_empty() {
        return Ok(());
    }
    let _ = writeln!(x, "    <ssd:Connections>");
    for c in &spec.connections {
        let bad = || ssp_err(&spec.source, format!("connection '{c}' is malformed"));
        let (a, b) = crate::system::split_connection(c).ok_or_else(bad)?;
        let (ai, av) = split_ref(a).ok_or_else(bad)?;
        let (bi, bv) = split_ref(b).ok_or_else(bad)?;
        let _ = writeln!(
            x,
            r#"      <ssd:Connection startElement="{}" startConnector="{}" endElement="{}" endConnector="{}"/>"#,
            esc(&ids.get(ai).cloned().unwrap_or_else(|| ai.to_string())),
            esc(av),
            esc(&ids.get(bi).cloned().unwrap_or_else(|| bi.to_string())),
            esc(bv)
        );
    }
    let _ = writeln!(x, "    </ssd:Connections>");
    Ok(())
}

/// The `ssd:System`'s annotation OMSimulator reads the system type and the step from (its
/// weakly coupled system with the fixed-step master oms-ma; the variable-step oms-mav for
/// adaptive).
fn write_oms_annotation(x: &mut String, s: &Settings) {
    let master = match s.algorithm {
        Algorithm::Adaptive => format!(
            r#"<oms:VariableStepMaster description="oms-mav" initialStepSize="{:?}" minimumStepSize="{:?}" maximumStepSize="{:?}" absoluteTolerance="{:?}" relativeTolerance="{:?}"/>"#,
            s.step,
            s.min_step.unwrap_or(s.step * 1e-3),
            s.step.max(s.output_interval.unwrap_or(s.step)),
            s.atol,
            s.rtol
        ),
        Algorithm::Jacobi | Algorithm::GaussSeidel => format!(
            r#"<oms:FixedStepMaster description="oms-ma" stepSize="{:?}" absoluteTolerance="{:?}" relativeTolerance="{:?}"/>"#,
            s.step, s.atol, s.rtol
        ),
    };
    let _ = writeln!(x, "    <ssd:Annotations>");
    let _ = writeln!(
        x,
        r#"      <ssc:Annotation type="{OMS_ANNOTATION_TYPE}"><oms:Annotations xmlns:oms="{NS_OMS}"><oms:SimulationInformation>{master}</oms:SimulationInformation></oms:Annotations></ssc:Annotation>"#
    );
    let _ = writeln!(x, "    </ssd:Annotations>");
}

/// The root's `ssd:Enumerations` and `ssd:Units` the connectors refer to.
fn write_definitions(x: &mut String, defs: &Definitions) {
    if !defs.enumerations.is_empty() {
        let _ = writeln!(x, "  <ssd:Enumerations>");
        for (ename, (items, _)) in &defs.enumerations {
            let _ = write!(x, r#"    <ssc:Enumeration name="{}">"#, esc(ename));
            for i in items {
                let _ = write!(
                    x,
                    r#"<ssc:Item name="{}" value="{}"/>"#,
                    esc(&i.name),
                    i.value
                );
            }
            let _ = writeln!(x, "</ssc:Enumeration>");
        }
        let _ = writeln!(x, "  </ssd:Enumerations>");
    }
    if !defs.units.is_empty() {
        let _ = writeln!(x, "  <ssd:Units>");
        for (uname, (bu, _)) in &defs.units {
            let _ = writeln!(
                x,
                r#"    <ssc:Unit name="{}"><ssc:BaseUnit{}/></ssc:Unit>"#,
                esc(uname),
                base_unit_attrs(bu)
            );
        }
        let _ = writeln!(x, "  </ssd:Units>");
    }
}

/// `ssd:DefaultExperiment` (start, stop) with our annotation for the settings SSP has no
/// element for (step, algorithm, tolerances, output interval, minimum step, the recorded
/// variables with the instances' exported names).
fn write_default_experiment(x: &mut String, s: &Settings, ids: &BTreeMap<&str, String>) {
    // `instance.variable` with the instance's exported name.
    let exported_ref = |r: &str| -> String {
        match split_ref(r) {
            Some((i, v)) => match ids.get(i) {
                Some(id) => format!("{id}.{v}"),
                None => r.to_string(),
            },
            None => r.to_string(),
        }
    };
    let mut attrs = format!(
        r#"step="{:?}" algorithm="{}" rtol="{:?}" atol="{:?}""#,
        s.step,
        s.algorithm.as_str(),
        s.rtol,
        s.atol
    );
    if let Some(oi) = s.output_interval {
        let _ = write!(attrs, r#" outputInterval="{oi:?}""#);
    }
    if let Some(m) = s.min_step {
        let _ = write!(attrs, r#" minStep="{m:?}""#);
    }
    if let Some(r) = &s.record {
        let r: Vec<String> = r.iter().map(|v| exported_ref(v)).collect();
        let _ = write!(attrs, r#" record="{}""#, esc(&r.join(" ")));
    }
    let _ = writeln!(
        x,
        r#"  <ssd:DefaultExperiment startTime="{:?}" stopTime="{:?}">"#,
        s.start, s.stop
    );
    let _ = writeln!(
        x,
        r#"    <ssd:Annotations><ssc:Annotation type="{ANNOTATION_TYPE}"><nsa:Simulation xmlns:nsa="{NS_NSA}" {attrs}/></ssc:Annotation></ssd:Annotations>"#
    );
    let _ = writeln!(x, "  </ssd:DefaultExperiment>");
}

/// Writes the system as an `.ssp` archive.
pub fn export_ssp(spec: &SystemSpec, out: &Path) -> Result<(), SystemError> {
    let (ssd, files) = system_structure(spec)?;
    let werr = |e: &dyn std::fmt::Display| ssp_err(out, format!("cannot write: {e}"));
    let f = std::fs::File::create(out).map_err(|e| werr(&e))?;
    let mut z = zip::ZipWriter::new(f);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    z.start_file("SystemStructure.ssd", opts)
        .map_err(|e| werr(&e))?;
    z.write_all(ssd.as_bytes()).map_err(|e| werr(&e))?;
    for (name, path) in &files {
        let bytes =
            std::fs::read(path).map_err(|e| ssp_err(out, format!("{}: {e}", path.display())))?;
        z.start_file(name.as_str(), opts).map_err(|e| werr(&e))?;
        z.write_all(&bytes).map_err(|e| werr(&e))?;
    }
    z.finish().map_err(|e| werr(&e))?;
    Ok(())
}

fn local_name(e: &BytesStart) -> String {
    let n = e.name();
    let s = AsRef::<str>::as_ref(&n).to_string();
    match s.rsplit_once(':') {
        Some((_, l)) => l.to_string(),
        None => s,
    }
}

fn attrs(e: &BytesStart, file: &Path) -> Result<BTreeMap<String, String>, SystemError> {
    let mut m = BTreeMap::new();
    for a in e.attributes() {
        let a = a.map_err(|x| ssp_err(file, format!("SystemStructure.ssd: {x}")))?;
        let key = AsRef::<str>::as_ref(&a.key).to_string();
        let key = key
            .rsplit_once(':')
            .map(|(_, l)| l.to_string())
            .unwrap_or(key);
        let v = a
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map_err(|x| ssp_err(file, format!("SystemStructure.ssd: {x}")))?;
        m.insert(key, v.into_owned());
    }
    Ok(m)
}

/// Parses `SystemStructure.ssd` text; FMU sources are resolved against `base`.
pub fn parse_ssd(text: &str, base: &Path, file: &Path) -> Result<SystemSpec, SystemError> {
    parse_ssd_with(text, base, file, SettingOverrides::default())
}

/// [`parse_ssd`] with the caller's settings, which win over the file's: the step is
/// `overrides.step`, else our annotation's `step`, else OMSimulator's
/// `oms:FixedStepMaster/@stepSize` on the system; the stop time is `overrides.stop`, else
/// `ssd:DefaultExperiment/@stopTime` (see the module doc). A file that needs neither to run
/// with the overrides is not refused for lacking them.
///
/// The reader keeps the path of open elements and hands each opening element to
/// `SsdReader::element`; `SsdReader::finish` then settles the simulation settings.
pub fn parse_ssd_with(
    text: &str,
    base: &Path,
    file: &Path,
    overrides: SettingOverrides,
) -> Result<SystemSpec, SystemError> {
    let mut reader = Reader::from_str(text);
    let mut ssd = SsdReader::new(base, file);
    loop {
        let ev = reader.read_event().map_err(|e| {
            ssp_err(
                file,
                format!(
                    "SystemStructure.ssd is malformed at byte {}: {e}",
                    reader.error_position()
                ),
            )
        })?;
        let (e, empty) = match &ev {
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(_) => {
                ssd.close();
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let name = local_name(e);
        let a = attrs(e, file)?;
        ssd.element(&name, a, empty)?;
        if !empty {
            ssd.stack.push(name);
        }
    }
    ssd.finish(overrides)
}

/// What [`parse_ssd_with`] has read so far.
struct SsdReader<'a> {
    base: &'a Path,
    file: &'a Path,
    /// The local names of the open elements.
    stack: Vec<String>,
    instances: BTreeMap<String, InstanceSpec>,
    connections: Vec<String>,
    /// The open ssd:Component, ssv:Parameter and ssc:Annotation (its type).
    component: Option<String>,
    parameter: Option<String>,
    annotation: Option<String>,
    system_depth: usize,
    start: f64,
    stop: Option<f64>,
    /// Our annotation's attributes.
    sim: BTreeMap<String, String>,
    oms_step: Option<f64>,
}

impl<'a> SsdReader<'a> {
    fn new(base: &'a Path, file: &'a Path) -> Self {
        SsdReader {
            base,
            file,
            stack: Vec::new(),
            instances: BTreeMap::new(),
            connections: Vec::new(),
            component: None,
            parameter: None,
            annotation: None,
            system_depth: 0,
            start: 0.0,
            stop: None,
            sim: BTreeMap::new(),
            oms_step: None,
        }
    }

    /// Attribute `k` of `m` as a number, if present.
    fn num(&self, m: &BTreeMap<String, String>, k: &str) -> Result<Option<f64>, SystemError> {
        m.get(k)
            .map(|v| {
                v.trim().parse::<f64>().map_err(|_| {
                    ssp_err(
                        self.file,
                        format!("SystemStructure.ssd: {k}=\"{v}\" is not a number"),
                    )
                })
            })
            .transpose()
    }

    /// An element's end.
    fn close(&mut self) {
        if let Some(n) = self.stack.pop() {
            match n.as_str() {
                "Component" => self.component = None,
                "Parameter" => self.parameter = None,
                "Annotation" => self.annotation = None,
                "System" => self.system_depth -= 1,
                _ => {}
            }
        }
    }

    /// An element's start (or an empty element) with its attributes `a`.
    fn element(
        &mut self,
        name: &str,
        a: BTreeMap<String, String>,
        empty: bool,
    ) -> Result<(), SystemError> {
        let file = self.file;
        let parent = self.stack.last().map(String::as_str);
        match name {
            "System" => {
                self.system_depth += 1;
                if self.system_depth > 1 {
                    return Err(ssp_err(
                        file,
                        "nested ssd:System elements are not supported",
                    ));
                }
            }
            "Component" => self.component(&a, empty)?,
            "ParameterBinding" => {
                if let Some(src) = a.get("source").filter(|s| !s.is_empty()) {
                    return Err(ssp_err(
                        file,
                        format!(
                            "parameter binding with an external source '{src}' is not supported"
                        ),
                    ));
                }
            }
            "ParameterMapping" => {
                return Err(ssp_err(file, "ssd:ParameterMapping is not supported"));
            }
            "Parameter" if self.component.is_some() => {
                self.parameter = a.get("name").cloned();
            }
            "Real" | "Float64" | "Float32" | "Integer" | "Int8" | "UInt8" | "Int16" | "UInt16"
            | "Int32" | "UInt32" | "Int64" | "UInt64" | "Boolean" | "String" | "Enumeration"
                if self.parameter.is_some() && parent == Some("Parameter") =>
            {
                self.parameter_value(name, &a)?
            }
            "Connection" => {
                let g = |k: &str| a.get(k).cloned();
                let (Some(se), Some(sc), Some(ee), Some(ec)) = (
                    g("startElement"),
                    g("startConnector"),
                    g("endElement"),
                    g("endConnector"),
                ) else {
                    return Err(ssp_err(
                        file,
                        "connections to the system's own connectors are not supported (startElement/endElement missing)",
                    ));
                };
                self.connections.push(format!("{se}.{sc} -> {ee}.{ec}"));
            }
            "DefaultExperiment" => {
                self.start = self.num(&a, "startTime")?.unwrap_or(0.0);
                self.stop = self.num(&a, "stopTime")?;
            }
            "Annotation" if !empty => {
                self.annotation = a.get("type").cloned();
            }
            "Simulation"
                if parent == Some("Annotation")
                    && self.annotation.as_deref() == Some(ANNOTATION_TYPE) =>
            {
                self.sim = a;
            }
            "FixedStepMaster" if self.annotation.as_deref() == Some(OMS_ANNOTATION_TYPE) => {
                self.oms_step = self.num(&a, "stepSize")?;
            }
            _ => {}
        }
        Ok(())
    }

    /// An `ssd:Component`: an FMU with a unique name and a source inside the archive.
    fn component(&mut self, a: &BTreeMap<String, String>, empty: bool) -> Result<(), SystemError> {
        let file = self.file;
        let cname = a
            .get("name")
            .cloned()
            .ok_or_else(|| ssp_err(file, "ssd:Component without a name"))?;
        let ty = a
            .get("type")
            .map(String::as_str)
            .unwrap_or("application/x-fmu-sharedlibrary");
        if ty != "application/x-fmu-sharedlibrary" {
            return Err(ssp_err(
                file,
                format!("component '{cname}': type '{ty}' is not an FMU"),
            ));
        }
        let src = a
            .get("source")
            .ok_or_else(|| ssp_err(file, format!("component '{cname}' has no source")))?;
        let rel = component_source(src)
            .map_err(|m| ssp_err(file, format!("component '{cname}': source '{src}': {m}")))?;
        if self.instances.contains_key(&cname) {
            // Names identify components in connections: a second one would silently
            // replace the first (and a later lookup fail on the other name).
            return Err(ssp_err(
                file,
                format!("two ssd:Component elements are named '{cname}' (names must be unique in a system)"),
            ));
        }
        self.instances.insert(
            cname.clone(),
            InstanceSpec {
                fmu: self.base.join(rel),
                start: Default::default(),
            },
        );
        if !empty {
            self.component = Some(cname);
        }
        Ok(())
    }

    /// The typed value element (`ssv:Real`, ...) of the open parameter of the open component:
    /// its start value.
    fn parameter_value(
        &mut self,
        ty: &str,
        a: &BTreeMap<String, String>,
    ) -> Result<(), SystemError> {
        let file = self.file;
        let (Some(c), Some(p)) = (&self.component, &self.parameter) else {
            return Ok(());
        };
        let v = a.get("value").cloned().unwrap_or_default();
        let sv = match ty {
            "Boolean" => StartValue::Bool(v.trim() == "true" || v.trim() == "1"),
            "String" => StartValue::Str(v),
            "Real" | "Float64" | "Float32" => {
                StartValue::Float(v.trim().parse().map_err(|_| {
                    ssp_err(file, format!("parameter {c}.{p}: '{v}' is not a number"))
                })?)
            }
            _ => StartValue::Int(v.trim().parse().map_err(|_| {
                ssp_err(file, format!("parameter {c}.{p}: '{v}' is not an integer"))
            })?),
        };
        if let Some(inst) = self.instances.get_mut(c) {
            inst.start.insert(p.clone(), sv);
        }
        Ok(())
    }

    /// The spec, with the settings from `overrides`, our annotation, OMSimulator's and
    /// `ssd:DefaultExperiment`, in this order; a missing step or stop time is an error saying
    /// how to pass it.
    fn finish(self, overrides: SettingOverrides) -> Result<SystemSpec, SystemError> {
        let file = self.file;
        let sim = &self.sim;
        let stop = overrides.stop.or(self.stop);
        let step = overrides.step.or(self.num(sim, "step")?).or(self.oms_step);
        let (Some(stop), Some(step)) = (stop, step) else {
            let mut missing = Vec::new();
            if step.is_none() {
                missing.push(format!(
                    "no communication step: pass --step, or give it in SystemStructure.ssd (the \
                     {ANNOTATION_TYPE} annotation's step in ssd:DefaultExperiment, or OMSimulator's \
                     {OMS_ANNOTATION_TYPE} annotation on the ssd:System with oms:FixedStepMaster \
                     stepSize)"
                ));
            }
            if stop.is_none() {
                missing.push(
                    "no stop time: pass --stop, or give it in SystemStructure.ssd as \
                     <ssd:DefaultExperiment stopTime=\"...\">"
                        .to_string(),
                );
            }
            return Err(ssp_err(file, missing.join("; ")));
        };
        let algorithm = match sim.get("algorithm") {
            None => Algorithm::default(),
            Some(a) => Algorithm::parse(a).ok_or_else(|| {
                ssp_err(file, format!("unknown algorithm '{a}' in the annotation"))
            })?,
        };
        let simulation = Settings {
            start: self.start,
            stop,
            step,
            algorithm,
            output_interval: self.num(sim, "outputInterval")?,
            record: sim
                .get("record")
                .map(|r| r.split_whitespace().map(str::to_string).collect()),
            rtol: self.num(sim, "rtol")?.unwrap_or(1e-3),
            atol: self.num(sim, "atol")?.unwrap_or(1e-6),
            min_step: self.num(sim, "minStep")?,
        };
        Ok(SystemSpec {
            instances: self.instances,
            connections: self.connections,
            sources: Vec::new(),
            simulation,
            source: file.to_path_buf(),
            unpacked: Unpacked::default(),
        })
    }
}

/// A component's `source` (SSP 1.0 §5.3.3: a URI reference relative to the archive's root)
/// as a relative path inside the archive: percent-escapes decoded (`%20` is a space), an
/// optional relative `file:` scheme dropped; refused when it leaves the archive (an absolute
/// path, `file:///…`, a `..` that climbs above the root) or names another scheme.
fn component_source(src: &str) -> Result<PathBuf, String> {
    let s = src.trim();
    let s = match s.split_once(':') {
        Some((scheme, rest))
            if !scheme.is_empty()
                && !scheme.contains('/')
                && scheme
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c)) =>
        {
            if !scheme.eq_ignore_ascii_case("file") {
                return Err(format!(
                    "the scheme '{scheme}:' is not supported (only paths inside the archive)"
                ));
            }
            rest
        }
        _ => s,
    };
    // Percent-decoding (RFC 3986 §2.1), on bytes, then UTF-8.
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| {
                    format!("'{}' is not a percent-escape", &s[i..(i + 3).min(s.len())])
                })?;
            out.push(hex);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    let path =
        String::from_utf8(out).map_err(|_| "decodes to bytes that are not UTF-8".to_string())?;
    if path.starts_with('/') || path.starts_with('\\') {
        return Err("an absolute path points outside the archive".into());
    }
    let mut rel = PathBuf::new();
    let mut depth = 0usize;
    for part in path.split('/') {
        match part {
            "" | "." => {}
            ".." => {
                if depth == 0 {
                    return Err("'..' climbs out of the archive".into());
                }
                depth -= 1;
                rel.pop();
            }
            p if p.contains('\0') => return Err("a NUL byte in the path".into()),
            p => {
                depth += 1;
                rel.push(p);
            }
        }
    }
    if depth == 0 {
        return Err("names no file".into());
    }
    Ok(rel)
}

/// Reads an `.ssp` archive (unpacked into a temporary directory kept alive by the spec).
pub fn import_ssp(path: &Path) -> Result<SystemSpec, SystemError> {
    import_ssp_with(path, SettingOverrides::default())
}

/// [`import_ssp`] with the caller's settings, which win over the file's (see
/// [`parse_ssd_with`]).
pub fn import_ssp_with(
    path: &Path,
    overrides: SettingOverrides,
) -> Result<SystemSpec, SystemError> {
    let f = std::fs::File::open(path).map_err(|cause| SystemError::Io {
        file: path.to_path_buf(),
        cause,
    })?;
    let mut z = zip::ZipArchive::new(f)
        .map_err(|e| ssp_err(path, format!("not a zip archive (an .ssp is one): {e}")))?;
    // The same size limits as an FMU's (nsa_fmi2::import::Limits): the .ssd is refused above
    // the description limit before it is read whole, the unpacked files above the other.
    let limits = Limits::from_env().map_err(|e| ssp_err(path, e.to_string()))?;
    let too_large = |cause: UnzipError, variable: &str| match cause {
        UnzipError::Missing => ssp_err(path, "the archive has no SystemStructure.ssd"),
        cause @ UnzipError::TooLarge { .. } => {
            ssp_err(path, format!("{cause} (raise the limit with {variable})"))
        }
        UnzipError::Other(m) => ssp_err(path, format!("cannot unpack: {m}")),
    };
    let ssd = unzip::read_entry(&mut z, "SystemStructure.ssd", limits.description_bytes)
        .map_err(|e| too_large(e, ENV_MAX_DESCRIPTION_BYTES))?;
    let ssd = String::from_utf8(ssd)
        .map_err(|e| ssp_err(path, format!("SystemStructure.ssd: not UTF-8: {e}")))?;
    let dir = tempfile::Builder::new()
        .prefix("nsa-ssp-")
        .tempdir()
        .map_err(|e| ssp_err(path, format!("cannot create a temporary directory: {e}")))?;
    unzip::extract(
        &mut z,
        dir.path(),
        &|_| true,
        limits.unpacked_bytes,
        limits.unpacked_bytes,
    )
    .map_err(|e| too_large(e, ENV_MAX_UNPACKED_BYTES))?;
    let mut spec = parse_ssd_with(&ssd, dir.path(), path, overrides)?;
    spec.unpacked = Unpacked(Some(Arc::new(dir)));
    Ok(spec)
}
