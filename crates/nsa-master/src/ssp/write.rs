//! Export: a [`SystemSpec`] as an `.ssp` archive ([`export_ssp`]) or its
//! `SystemStructure.ssd` text ([`system_structure`]); the format is described in
//! [`crate::ssp`].

use crate::ssp::common::{
    ssp_err, ANNOTATION_TYPE, NS_NSA, NS_OMS, NS_SSC, NS_SSD, NS_SSV, OMS_ANNOTATION_TYPE,
};
use crate::system::{
    split_connection, split_ref, Algorithm, InstanceSpec, Settings, StartValue, SystemError,
    SystemSpec,
};
use nsa_fmi2::description::{
    BaseType, BaseUnit, Causality, EnumerationItem, ModelDescription, ScalarVariable, VariableType,
};
use nsa_fmi2::escape_xml as esc;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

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
        VariableType::Float32 { .. } | VariableType::Int { .. } => Err(ssp_err(
            file,
            format!(
                "instance '{iname}': variable '{}' is an FMI 3.0 {}, for which SSP 1.0 has no connector type",
                v.name,
                v.kind.base_type().as_str()
            ),
        )),
        k => Ok(format!("<ssc:{}/>", k.base_type().as_str())),
    }
}

/// The attributes of an `ssc:BaseUnit` that differ from the defaults (exponents 0, factor 1,
/// offset 0).
fn base_unit_attrs(b: &BaseUnit) -> String {
    let mut a = String::new();
    for (k, v) in b.exponents() {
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
    // A start override for an instance the system lacks (`check` reports it the same way).
    for (r, _) in &spec.start_overrides {
        match split_ref(r) {
            Some((i, _)) if spec.instances.contains_key(i) => {}
            Some((i, _)) => {
                return Err(ssp_err(
                    &spec.source,
                    format!("--set {r}: no instance named '{i}'"),
                ))
            }
            None => {
                return Err(ssp_err(
                    &spec.source,
                    format!("--set {r}: expected instance.variable"),
                ))
            }
        }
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
    let starts = spec.start_values(iname);
    if !starts.is_empty() {
        let _ = writeln!(x, "        <ssd:ParameterBindings>");
        let _ = writeln!(x, "          <ssd:ParameterBinding>");
        let _ = writeln!(x, "            <ssd:ParameterValues>");
        let _ = writeln!(
            x,
            r#"              <ssv:ParameterSet version="1.0" name="{}">"#,
            esc(id)
        );
        let _ = writeln!(x, "                <ssv:Parameters>");
        for (var, value) in starts.iter() {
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
        let (a, b) = split_connection(c).ok_or_else(bad)?;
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
