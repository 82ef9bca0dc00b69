//! Import: an `.ssp` archive ([`import_ssp_with`], which [`crate::load`](mod@crate::load) calls) or
//! `SystemStructure.ssd` text ([`parse_ssd_with`]) as a [`SystemSpec`]; what is read and the
//! precedence of the settings are described in [`crate::ssp`].

use crate::ssp::common::{ssp_err, ANNOTATION_TYPE, OMS_ANNOTATION_TYPE};
use crate::system::{
    Algorithm, InstanceSpec, Overrides, Settings, StartValue, SystemError, SystemSpec, Unpacked,
};
use nsa_fmi2::import::unzip::{self, UnzipError};
use nsa_fmi2::import::{Limits, ENV_MAX_DESCRIPTION_BYTES, ENV_MAX_UNPACKED_BYTES};
use quick_xml::events::{BytesStart, Event};
use quick_xml::reader::Reader;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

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
    parse_ssd_with(text, base, file, &Overrides::default())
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
    overrides: &Overrides,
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
    fn finish(self, overrides: &Overrides) -> Result<SystemSpec, SystemError> {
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
            start_overrides: Vec::new(),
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
    import_ssp_with(path, &Overrides::default())
}

/// [`import_ssp`] with the caller's settings, which win over the file's (see
/// [`parse_ssd_with`]).
pub fn import_ssp_with(path: &Path, overrides: &Overrides) -> Result<SystemSpec, SystemError> {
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
