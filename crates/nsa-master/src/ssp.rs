//! SSP (System Structure and Parameterization, schemas in `shared/schemas/ssp/`) export and
//! import of a system.
//!
//! Export writes an `.ssp` zip with `SystemStructure.ssd` (SSD version 1.0, valid against
//! `SystemStructureDescription.xsd`) and the FMUs under `resources/`. Each instance is an
//! `ssd:Component` with one `ssd:Connector` per input, output and parameter of its FMU; start
//! values are an inline `ssv:ParameterSet` in the component's `ssd:ParameterBindings`;
//! connections are `ssd:Connection`s; start and stop go into `ssd:DefaultExperiment`, and the
//! settings SSP has no element for (step, algorithm, output interval, recorded variables,
//! tolerances) into an `ssc:Annotation` of type `org.nsa-cosim.simulation` there, which other
//! tools ignore.
//!
//! A system with `sources` (time-varying inputs) is **not exported**: SSD 1.0 has no element
//! for a signal generator (an `ssv` parameter is a constant), and an annotation other tools
//! ignore would silently run a different experiment there. [`system_structure`] fails with an
//! error naming the first source; remove the sources (or model them as an FMU) to export.
//!
//! Import reads the same structure (any SSD with FMU components, inline parameter sets and
//! connections; nested systems and parameter mappings are not supported and are reported). The
//! archive is unpacked into a temporary directory that lives as long as the returned spec.

use crate::system::{
    split_ref, Algorithm, InstanceSpec, Settings, StartValue, SystemError, SystemSpec,
};
use nsa_fmi2::description::{BaseType, Causality};
use quick_xml::events::{BytesStart, Event};
use quick_xml::reader::Reader;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
const NS_NSA: &str = "urn:nsa-cosim:simulation";
const ANNOTATION_TYPE: &str = "org.nsa-cosim.simulation";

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

fn type_element(b: BaseType, unit: Option<&str>) -> String {
    let _ = unit;
    format!("<ssc:{}/>", b.as_str())
}

/// The `SystemStructure.ssd` text of a system and the FMU files it refers to
/// (`(archive path, file on disk)`).
pub fn system_structure(
    spec: &SystemSpec,
) -> Result<(String, Vec<(String, PathBuf)>), SystemError> {
    let name = spec
        .source
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("system")
        .trim_end_matches(".system")
        .to_string();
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
                    a = format!("resources/{iname}-{stem}");
                }
                files.push((a.clone(), path.clone()));
                a
            }
        };
        let _ = writeln!(
            x,
            r#"      <ssd:Component name="{}" type="application/x-fmu-sharedlibrary" source="{}">"#,
            esc(iname),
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
                let _ = writeln!(
                    x,
                    r#"          <ssd:Connector name="{}" kind="{}">{}</ssd:Connector>"#,
                    esc(&v.name),
                    v.causality.as_str(),
                    type_element(v.kind.base_type(), v.kind.unit())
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
                esc(iname)
            );
            let _ = writeln!(x, "                <ssv:Parameters>");
            for (var, value) in inst.start.iter() {
                let base = md
                    .variable(var)
                    .map(|v| v.kind.base_type())
                    .ok_or_else(|| {
                        ssp_err(
                            &spec.source,
                            format!("start value {iname}.{var}: the FMU has no such variable"),
                        )
                    })?;
                let el = match (base, value) {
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
                            &spec.source,
                            format!(
                                "start value {iname}.{var} = {v} does not fit its type {}",
                                b.as_str()
                            ),
                        ))
                    }
                };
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
    }
    if !spec.instances.is_empty() {
        let _ = writeln!(x, "    </ssd:Elements>");
    }
    if !spec.connections.is_empty() {
        let _ = writeln!(x, "    <ssd:Connections>");
        for c in &spec.connections {
            let bad = || ssp_err(&spec.source, format!("connection '{c}' is malformed"));
            let (a, b) = crate::system::split_connection(c).ok_or_else(bad)?;
            let (ai, av) = split_ref(a).ok_or_else(bad)?;
            let (bi, bv) = split_ref(b).ok_or_else(bad)?;
            let _ = writeln!(
                x,
                r#"      <ssd:Connection startElement="{}" startConnector="{}" endElement="{}" endConnector="{}"/>"#,
                esc(ai),
                esc(av),
                esc(bi),
                esc(bv)
            );
        }
        let _ = writeln!(x, "    </ssd:Connections>");
    }
    let _ = writeln!(x, "  </ssd:System>");
    let s = &spec.simulation;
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
    let _ = writeln!(x, "</ssd:SystemStructureDescription>");
    Ok((x, files))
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
    let mut reader = Reader::from_str(text);
    let mut stack: Vec<String> = Vec::new();
    let mut instances = BTreeMap::new();
    let mut connections = Vec::new();
    let mut component: Option<String> = None;
    let mut parameter: Option<String> = None;
    let mut start = 0.0;
    let mut stop: Option<f64> = None;
    let mut sim: BTreeMap<String, String> = BTreeMap::new();
    let mut system_depth = 0usize;
    let num = |m: &BTreeMap<String, String>, k: &str| -> Result<Option<f64>, SystemError> {
        m.get(k)
            .map(|v| {
                v.trim().parse::<f64>().map_err(|_| {
                    ssp_err(
                        file,
                        format!("SystemStructure.ssd: {k}=\"{v}\" is not a number"),
                    )
                })
            })
            .transpose()
    };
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
                if let Some(n) = stack.pop() {
                    match n.as_str() {
                        "Component" => component = None,
                        "Parameter" => parameter = None,
                        "System" => system_depth -= 1,
                        _ => {}
                    }
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let name = local_name(e);
        let a = attrs(e, file)?;
        match name.as_str() {
            "System" => {
                system_depth += 1;
                if system_depth > 1 {
                    return Err(ssp_err(
                        file,
                        "nested ssd:System elements are not supported",
                    ));
                }
            }
            "Component" => {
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
                let src = src.strip_prefix("file:").unwrap_or(src);
                instances.insert(
                    cname.clone(),
                    InstanceSpec {
                        fmu: base.join(src),
                        start: Default::default(),
                    },
                );
                if !empty {
                    component = Some(cname);
                }
            }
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
            "Parameter" if component.is_some() => {
                parameter = a.get("name").cloned();
            }
            "Real" | "Float64" | "Float32" | "Integer" | "Int8" | "UInt8" | "Int16" | "UInt16"
            | "Int32" | "UInt32" | "Int64" | "UInt64" | "Boolean" | "String" | "Enumeration"
                if parameter.is_some() && stack.last().map(String::as_str) == Some("Parameter") =>
            {
                let (Some(c), Some(p)) = (&component, &parameter) else {
                    continue;
                };
                let v = a.get("value").cloned().unwrap_or_default();
                let sv = match name.as_str() {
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
                if let Some(inst) = instances.get_mut(c) {
                    inst.start.insert(p.clone(), sv);
                }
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
                connections.push(format!("{se}.{sc} -> {ee}.{ec}"));
            }
            "DefaultExperiment" => {
                start = num(&a, "startTime")?.unwrap_or(0.0);
                stop = num(&a, "stopTime")?;
            }
            "Simulation" if stack.last().map(String::as_str) == Some("Annotation") => {
                sim = a;
            }
            _ => {}
        }
        if !empty {
            stack.push(name);
        }
    }
    let stop = stop.ok_or_else(|| {
        ssp_err(
            file,
            "ssd:DefaultExperiment with a stopTime is required to run the system",
        )
    })?;
    let step = match num(&sim, "step")? {
        Some(h) => h,
        None => {
            return Err(ssp_err(
                file,
                format!(
                    "no communication step: add the {ANNOTATION_TYPE} annotation or pass --step"
                ),
            ))
        }
    };
    let algorithm = match sim.get("algorithm") {
        None => Algorithm::default(),
        Some(a) => Algorithm::parse(a)
            .ok_or_else(|| ssp_err(file, format!("unknown algorithm '{a}' in the annotation")))?,
    };
    Ok(SystemSpec {
        instances,
        connections,
        sources: Vec::new(),
        simulation: Settings {
            start,
            stop,
            step,
            algorithm,
            output_interval: num(&sim, "outputInterval")?,
            record: sim
                .get("record")
                .map(|r| r.split_whitespace().map(str::to_string).collect()),
            rtol: num(&sim, "rtol")?.unwrap_or(1e-3),
            atol: num(&sim, "atol")?.unwrap_or(1e-6),
            min_step: num(&sim, "minStep")?,
        },
        source: file.to_path_buf(),
        unpacked: Unpacked::default(),
    })
}

/// Reads an `.ssp` archive (unpacked into a temporary directory kept alive by the spec).
pub fn import_ssp(path: &Path) -> Result<SystemSpec, SystemError> {
    let f = std::fs::File::open(path).map_err(|cause| SystemError::Io {
        file: path.to_path_buf(),
        cause,
    })?;
    let mut z = zip::ZipArchive::new(f)
        .map_err(|e| ssp_err(path, format!("not a zip archive (an .ssp is one): {e}")))?;
    let mut ssd = String::new();
    z.by_name("SystemStructure.ssd")
        .map_err(|_| ssp_err(path, "the archive has no SystemStructure.ssd"))?
        .read_to_string(&mut ssd)
        .map_err(|e| ssp_err(path, format!("SystemStructure.ssd: {e}")))?;
    let dir = tempfile::Builder::new()
        .prefix("nsa-ssp-")
        .tempdir()
        .map_err(|e| ssp_err(path, format!("cannot create a temporary directory: {e}")))?;
    z.extract(dir.path())
        .map_err(|e| ssp_err(path, format!("cannot unpack: {e}")))?;
    let mut spec = parse_ssd(&ssd, dir.path(), path)?;
    spec.unpacked = Unpacked(Some(Arc::new(dir)));
    Ok(spec)
}
