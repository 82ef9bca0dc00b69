//! Recording: CSV (`time,instance.variable,...`), MCAP (one channel per instance, JSON-schema
//! messages stamped with simulation time in ns) and in-memory traces.
//!
//! Every writer is buffered and finished explicitly by the runner, also when the simulation
//! fails: the samples written up to the failure are on disk and the file is well-formed (the
//! MCAP summary and footer are written, the CSV buffer is flushed).

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Errors while writing a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{file}: {message}")]
    Write { file: PathBuf, message: String },
    #[error("{file}: unknown output format (expected .csv or .mcap)")]
    Format { file: PathBuf },
}

/// The recorded columns: `names[i]` = `instance.variable`, `instance_of[i]` its instance.
#[derive(Debug, Clone, Default)]
pub struct Columns {
    pub names: Vec<String>,
    pub instance_of: Vec<usize>,
    pub instance_names: Vec<String>,
    /// `units[i]`: the unit of `names[i]` from its FMU's modelDescription.xml (FMI 2.0 §2.2.2
    /// `UnitDefinitions`, §2.2.7 `unit`, else its `declaredType`'s), if it has one; empty when
    /// not known. Written to the MCAP metadata record [`MCAP_UNITS`].
    pub units: Vec<Option<String>>,
    /// The system file the recording is a run of; its text goes to the MCAP metadata record
    /// [`MCAP_SYSTEM`].
    pub system_file: Option<PathBuf>,
}

/// MCAP metadata record: version, commit, date and machine ([`crate::provenance`]).
pub const MCAP_PROVENANCE: &str = "provenance";
/// MCAP metadata record: `instance.variable` → unit, for every recorded variable with a unit.
pub const MCAP_UNITS: &str = "units";
/// MCAP metadata record: `path` and `text` of the system file (`text` only for a UTF-8 file of
/// at most [`MCAP_SYSTEM_MAX_BYTES`]; otherwise, e.g. an SSP archive, its size as `bytes`).
pub const MCAP_SYSTEM: &str = "system";
/// The largest system file copied into the recording.
pub const MCAP_SYSTEM_MAX_BYTES: u64 = 1 << 20;

/// Recorded samples in memory (row-major: `values[k * width + j]`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Traces {
    pub names: Vec<String>,
    pub time: Vec<f64>,
    pub values: Vec<f64>,
}

impl Traces {
    /// Number of recorded variables per sample.
    pub fn width(&self) -> usize {
        self.names.len()
    }
    /// The samples of one column by name.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.names.iter().position(|n| n == name)?;
        let w = self.width();
        Some(
            (0..self.time.len())
                .map(|k| self.values[k * w + j])
                .collect(),
        )
    }
    /// The last sample of one column.
    pub fn last(&self, name: &str) -> Option<f64> {
        let j = self.names.iter().position(|n| n == name)?;
        let k = self.time.len().checked_sub(1)?;
        Some(self.values[k * self.width() + j])
    }
}

/// A destination of samples.
pub trait Recorder {
    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError>;
    /// Completes the recording (a run that ended, successfully or with an error).
    fn finish(&mut self) -> Result<(), RecordError>;
    /// Ends an interrupted recording: written out, but marked incomplete where the format
    /// cannot say so itself (the CSV stays `NAME.csv.partial`). Default: [`Recorder::finish`].
    fn abandon(&mut self) -> Result<(), RecordError> {
        self.finish()
    }
}

/// Keeps everything in memory.
#[derive(Debug, Default)]
pub struct MemoryRecorder {
    pub traces: Traces,
}

impl MemoryRecorder {
    pub fn new(cols: &Columns) -> Self {
        Self {
            traces: Traces {
                names: cols.names.clone(),
                ..Default::default()
            },
        }
    }
}

impl Recorder for MemoryRecorder {
    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        self.traces.time.push(t);
        self.traces.values.extend_from_slice(values);
        Ok(())
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        Ok(())
    }
}

/// CSV with a header `time,instance.variable,...`; numbers in shortest round-trip form.
///
/// The rows go to `NAME.csv.partial` ([`partial_path`]), renamed to `NAME.csv` by
/// [`Recorder::finish`]: a run that is interrupted ([`Recorder::abandon`]) or killed leaves
/// only the `.partial` file, never a `NAME.csv` that looks complete.
pub struct CsvRecorder {
    file: PathBuf,
    partial: PathBuf,
    out: Option<BufWriter<File>>,
    line: String,
}

/// Where a CSV recording is written until it is complete: the file name with `.partial`
/// appended (`run.csv` → `run.csv.partial`).
pub fn partial_path(file: &Path) -> PathBuf {
    let mut name = file.as_os_str().to_os_string();
    name.push(".partial");
    PathBuf::from(name)
}

/// A write error with its whole cause chain: `mcap`'s errors wrap the I/O error whose text
/// (`No space left on device`) is the one a user needs, and their own text alone loses it.
fn werr(file: &Path, e: impl std::error::Error) -> RecordError {
    let mut message = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !message.ends_with(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        cause = c.source();
    }
    RecordError::Write {
        file: file.to_path_buf(),
        message,
    }
}

impl CsvRecorder {
    pub fn create(file: &Path, cols: &Columns) -> Result<Self, RecordError> {
        let partial = partial_path(file);
        let f = File::create(&partial).map_err(|e| werr(&partial, e))?;
        // A stale complete recording of an earlier run must not survive this one.
        match std::fs::remove_file(file) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(werr(file, e)),
            _ => {}
        }
        let mut out = BufWriter::new(f);
        let mut header = String::from("time");
        for n in &cols.names {
            header.push(',');
            header.push_str(n);
        }
        header.push('\n');
        out.write_all(header.as_bytes())
            .map_err(|e| werr(file, e))?;
        Ok(Self {
            file: file.to_path_buf(),
            partial,
            out: Some(out),
            line: String::new(),
        })
    }
}

impl Recorder for CsvRecorder {
    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        let Some(out) = self.out.as_mut() else {
            return Err(werr(&self.file, std::io::Error::other("already finished")));
        };
        self.line.clear();
        let _ = write!(self.line, "{t:?}");
        for v in values {
            let _ = write!(self.line, ",{v:?}");
        }
        self.line.push('\n');
        out.write_all(self.line.as_bytes())
            .map_err(|e| werr(&self.file, e))
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        if self.out.is_some() {
            self.abandon()?;
            std::fs::rename(&self.partial, &self.file).map_err(|e| werr(&self.file, e))?;
        }
        Ok(())
    }
    fn abandon(&mut self) -> Result<(), RecordError> {
        if let Some(mut out) = self.out.take() {
            out.flush().map_err(|e| werr(&self.partial, e))?;
            out.get_ref()
                .sync_all()
                .map_err(|e| werr(&self.partial, e))?;
        }
        Ok(())
    }
}

impl Drop for CsvRecorder {
    /// Without [`Recorder::finish`] the recording stays `.partial`.
    fn drop(&mut self) {
        let _ = self.abandon();
    }
}

/// MCAP: one channel per instance (topic = instance name), JSON messages
/// `{"time": t, "<variable>": value, ...}` with a JSON schema, log and publish time = simulation
/// time in nanoseconds.
pub struct McapRecorder {
    file: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    /// Per channel: (channel id, columns of that instance, variable names).
    channels: Vec<(u16, Vec<usize>, Vec<String>)>,
    sequence: u32,
    buf: String,
}

fn json_number(out: &mut String, v: f64) {
    if v.is_finite() {
        let _ = write!(out, "{v:?}");
    } else {
        out.push_str("null");
    }
}

impl McapRecorder {
    pub fn create(file: &Path, cols: &Columns) -> Result<Self, RecordError> {
        let f = File::create(file).map_err(|e| werr(file, e))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .create(BufWriter::new(f))
            .map_err(|e| werr(file, e))?;
        let mut channels = Vec::new();
        for (i, inst) in cols.instance_names.iter().enumerate() {
            let col_idx: Vec<usize> = (0..cols.names.len())
                .filter(|&j| cols.instance_of[j] == i)
                .collect();
            if col_idx.is_empty() {
                continue;
            }
            let vars: Vec<String> = col_idx
                .iter()
                .map(|&j| {
                    let n = &cols.names[j];
                    n.strip_prefix(&format!("{inst}.")).unwrap_or(n).to_string()
                })
                .collect();
            let mut props = serde_json::Map::new();
            props.insert(
                "time".into(),
                serde_json::json!({"type": "number", "description": "simulation time [s]"}),
            );
            for v in &vars {
                props.insert(v.clone(), serde_json::json!({"type": ["number", "null"]}));
            }
            let schema = serde_json::json!({
                "$schema": "https://json-schema.org/draft/2020-12/schema",
                "title": inst,
                "type": "object",
                "properties": props,
            });
            let schema_bytes = serde_json::to_vec(&schema).map_err(|e| werr(file, e))?;
            let sid = writer
                .add_schema(inst, "jsonschema", &schema_bytes)
                .map_err(|e| werr(file, e))?;
            let cid = writer
                .add_channel(sid, inst, "json", &Default::default())
                .map_err(|e| werr(file, e))?;
            channels.push((cid, col_idx, vars));
        }
        for m in mcap_metadata(cols) {
            writer.write_metadata(&m).map_err(|e| werr(file, e))?;
        }
        Ok(Self {
            file: file.to_path_buf(),
            writer: Some(writer),
            channels,
            sequence: 0,
            buf: String::new(),
        })
    }
}

/// The metadata records of a recording: [`MCAP_PROVENANCE`], [`MCAP_UNITS`] and, when the
/// system file is known, [`MCAP_SYSTEM`].
fn mcap_metadata(cols: &Columns) -> Vec<mcap::records::Metadata> {
    use std::collections::BTreeMap;
    let mut out = vec![mcap::records::Metadata {
        name: MCAP_PROVENANCE.into(),
        metadata: crate::provenance::Provenance::current().to_map(),
    }];
    let units: BTreeMap<String, String> = cols
        .names
        .iter()
        .zip(&cols.units)
        .filter_map(|(n, u)| Some((n.clone(), u.clone()?)))
        .collect();
    out.push(mcap::records::Metadata {
        name: MCAP_UNITS.into(),
        metadata: units,
    });
    if let Some(path) = &cols.system_file {
        let mut m = BTreeMap::from([("path".to_string(), path.display().to_string())]);
        let size = std::fs::metadata(path).map(|m| m.len());
        match size {
            Ok(n) if n <= MCAP_SYSTEM_MAX_BYTES => match std::fs::read(path) {
                Ok(bytes) => match String::from_utf8(bytes) {
                    Ok(text) => {
                        m.insert("text".into(), text);
                    }
                    Err(e) => {
                        m.insert("bytes".into(), e.as_bytes().len().to_string());
                    }
                },
                Err(e) => {
                    m.insert("error".into(), e.to_string());
                }
            },
            Ok(n) => {
                m.insert("bytes".into(), n.to_string());
            }
            Err(e) => {
                m.insert("error".into(), e.to_string());
            }
        }
        out.push(mcap::records::Metadata {
            name: MCAP_SYSTEM.into(),
            metadata: m,
        });
    }
    out
}

impl Recorder for McapRecorder {
    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        let Some(w) = self.writer.as_mut() else {
            return Err(werr(&self.file, std::io::Error::other("already finished")));
        };
        let ns = (t * 1e9).round().max(0.0) as u64;
        for (cid, cols, vars) in &self.channels {
            self.buf.clear();
            self.buf.push_str("{\"time\":");
            json_number(&mut self.buf, t);
            for (j, v) in cols.iter().zip(vars) {
                self.buf.push(',');
                // Variable names are JSON-escaped through serde_json.
                self.buf
                    .push_str(&serde_json::to_string(v).unwrap_or_else(|_| "\"?\"".into()));
                self.buf.push(':');
                json_number(&mut self.buf, values[*j]);
            }
            self.buf.push('}');
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: *cid,
                    sequence: self.sequence,
                    log_time: ns,
                    publish_time: ns,
                },
                self.buf.as_bytes(),
            )
            .map_err(|e| werr(&self.file, e))?;
        }
        self.sequence = self.sequence.wrapping_add(1);
        Ok(())
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| werr(&self.file, e))?;
        }
        Ok(())
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

/// Opens a recorder by file extension (`.csv` or `.mcap`).
pub fn open(file: &Path, cols: &Columns) -> Result<Box<dyn Recorder>, RecordError> {
    match file.extension().and_then(|e| e.to_str()) {
        Some("csv") => Ok(Box::new(CsvRecorder::create(file, cols)?)),
        Some("mcap") => Ok(Box::new(McapRecorder::create(file, cols)?)),
        _ => Err(RecordError::Format {
            file: file.to_path_buf(),
        }),
    }
}

#[cfg(test)]
mod disk_full_tests {
    use super::*;

    /// A recording on a full disk names the cause (`/dev/full` answers every write with
    /// ENOSPC); the MCAP writer's own message once hid it.
    #[test]
    fn a_full_disk_is_reported_with_its_cause() {
        if !Path::new("/dev/full").exists() {
            return;
        }
        let dir = tempfile::tempdir().expect("tempdir");
        let file = dir.path().join("run.mcap");
        std::os::unix::fs::symlink("/dev/full", &file).expect("symlink");
        let cols = Columns {
            names: vec!["a.x".into()],
            instance_of: vec![0],
            instance_names: vec!["a".into()],
            ..Default::default()
        };
        let mut err = None;
        match McapRecorder::create(&file, &cols) {
            Err(e) => err = Some(e),
            Ok(mut r) => {
                for k in 0..100_000 {
                    if let Err(e) = r.sample(k as f64 * 1e-3, &[k as f64]) {
                        err = Some(e);
                        break;
                    }
                }
                if err.is_none() {
                    err = r.finish().err();
                }
            }
        }
        let e = err.expect("writing to a full disk fails").to_string();
        assert!(e.contains("No space left on device"), "{e}");
    }
}
