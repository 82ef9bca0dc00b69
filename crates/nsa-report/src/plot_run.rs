//! `nsa-cosim plot RUN.csv|RUN.mcap --y VAR... [--out FILE.png]`: the recorded variables of a
//! user's own run (`nsa-cosim cosim --out`) against time, one panel per variable, drawn with
//! the report's plotting code ([`crate::plots`]).
//!
//! Variables are named as the recording names them, `instance.variable` (`plant.q_l[1]`), or by
//! the variable alone when only one instance has it (`q_l[1]`). Units come from the recording:
//! the MCAP metadata record `units` (written by the master from the FMUs' modelDescription.xml)
//! or a CSV header cell of the form `name [unit]`. The master's CSV header carries no units (its
//! bytes are part of the reproduction's digests), so a CSV's panels say so.

use crate::plots::{self, palette, Figure, Panel, Series};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The largest recording read (bytes): 1 GiB.
pub const MAX_BYTES: u64 = 1 << 30;
/// The most variables in one plot.
pub const MAX_VARIABLES: usize = 16;
/// Points drawn per panel at most (min/max decimation, [`plots::decimate`]).
const MAX_POINTS: usize = 4000;

/// Errors reading a recording or plotting it; each names the file and, where it applies, the
/// variable as the user wrote it.
#[derive(Debug, thiserror::Error)]
pub enum PlotRunError {
    #[error("{file}: {message}")]
    Read { file: PathBuf, message: String },
    #[error("{file}: unknown recording format (expected .csv or .mcap)")]
    Format { file: PathBuf },
    #[error("{file}: {size} bytes is more than the {max} bytes `plot` reads")]
    TooLarge { file: PathBuf, size: u64, max: u64 },
    #[error("{file}: line {line}: {message}")]
    Csv {
        file: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{file}: no variable '{variable}' (available: {available})")]
    UnknownVariable {
        file: PathBuf,
        variable: String,
        available: String,
    },
    #[error("{file}: '{variable}' is ambiguous: {candidates}; write it as instance.variable")]
    Ambiguous {
        file: PathBuf,
        variable: String,
        candidates: String,
    },
    #[error("no variable to plot: give at least one --y VAR")]
    NoVariables,
    #[error("{count} variables: plot takes at most {max} at a time")]
    TooManyVariables { count: usize, max: usize },
    #[error(transparent)]
    Plot(#[from] plots::PlotError),
}

/// One recorded variable: its samples (t, value) and its unit, if the recording has one.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Variable {
    pub unit: Option<String>,
    pub points: Vec<(f64, f64)>,
}

/// A recording read back: every variable by its `instance.variable` name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    pub variables: BTreeMap<String, Variable>,
    /// Where the units come from, for the figure ("MCAP metadata", "CSV header").
    pub units_from: &'static str,
}

impl Recording {
    /// The recorded name a user's `var` means: itself, or the one `instance.var`.
    pub fn resolve(&self, file: &Path, var: &str) -> Result<String, PlotRunError> {
        if self.variables.contains_key(var) {
            return Ok(var.to_string());
        }
        let hits: Vec<&String> = self
            .variables
            .keys()
            .filter(|n| n.split_once('.').is_some_and(|(_, v)| v == var))
            .collect();
        match hits.as_slice() {
            [one] => Ok((*one).clone()),
            [] => Err(PlotRunError::UnknownVariable {
                file: file.to_path_buf(),
                variable: var.to_string(),
                available: self
                    .variables
                    .keys()
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", "),
            }),
            many => Err(PlotRunError::Ambiguous {
                file: file.to_path_buf(),
                variable: var.to_string(),
                candidates: many
                    .iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            }),
        }
    }
}

fn read_err(file: &Path, e: impl std::fmt::Display) -> PlotRunError {
    PlotRunError::Read {
        file: file.to_path_buf(),
        message: e.to_string(),
    }
}

/// The bytes of `file`, refusing more than [`MAX_BYTES`].
fn read_bounded(file: &Path) -> Result<Vec<u8>, PlotRunError> {
    let size = std::fs::metadata(file)
        .map_err(|e| read_err(file, e))?
        .len();
    if size > MAX_BYTES {
        return Err(PlotRunError::TooLarge {
            file: file.to_path_buf(),
            size,
            max: MAX_BYTES,
        });
    }
    std::fs::read(file).map_err(|e| read_err(file, e))
}

/// Reads a `.csv` or `.mcap` recording.
pub fn read(file: &Path) -> Result<Recording, PlotRunError> {
    match file.extension().and_then(|e| e.to_str()) {
        Some("csv") => read_csv(file),
        Some("mcap") => read_mcap(file),
        _ => Err(PlotRunError::Format {
            file: file.to_path_buf(),
        }),
    }
}

/// `name [unit]` → (name, Some(unit)); `name` → (name, None).
fn split_unit(cell: &str) -> (String, Option<String>) {
    let c = cell.trim();
    if let Some(open) = c.rfind(" [") {
        if let Some(unit) = c[open + 2..].strip_suffix(']') {
            return (c[..open].trim().to_string(), Some(unit.trim().to_string()));
        }
    }
    (c.to_string(), None)
}

/// A CSV with the header `time,<name>,...` (the master's `CsvRecorder`), numbers in any form
/// Rust parses (`NaN`, `inf` included).
fn read_csv(file: &Path) -> Result<Recording, PlotRunError> {
    let bytes = read_bounded(file)?;
    let text = String::from_utf8(bytes).map_err(|e| read_err(file, e))?;
    let mut lines = text.lines().enumerate();
    let csv_err = |line: usize, message: String| PlotRunError::Csv {
        file: file.to_path_buf(),
        line: line + 1,
        message,
    };
    let (_, header) = lines
        .next()
        .ok_or_else(|| read_err(file, "empty file (no header line)"))?;
    let cells: Vec<(String, Option<String>)> = header.split(',').map(split_unit).collect();
    if cells.len() < 2 || cells[0].0 != "time" {
        return Err(csv_err(
            0,
            format!("the header must be `time,<variable>,...`, found `{header}`"),
        ));
    }
    let mut series: Vec<Vec<(f64, f64)>> = vec![Vec::new(); cells.len() - 1];
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != cells.len() {
            return Err(csv_err(
                i,
                format!("{} fields, the header has {}", fields.len(), cells.len()),
            ));
        }
        let num = |k: usize| -> Result<f64, PlotRunError> {
            fields[k].trim().parse::<f64>().map_err(|_| {
                csv_err(
                    i,
                    format!("column '{}': '{}' is not a number", cells[k].0, fields[k]),
                )
            })
        };
        let t = num(0)?;
        for (k, s) in series.iter_mut().enumerate() {
            s.push((t, num(k + 1)?));
        }
    }
    let variables = cells
        .into_iter()
        .skip(1)
        .zip(series)
        .map(|((name, unit), points)| (name, Variable { unit, points }))
        .collect();
    Ok(Recording {
        variables,
        units_from: "CSV header",
    })
}

/// An MCAP of the master's `McapRecorder`: one channel per instance, JSON messages
/// `{"time": t, "<variable>": value, ...}`, units in the metadata record `units`.
fn read_mcap(file: &Path) -> Result<Recording, PlotRunError> {
    let bytes = read_bounded(file)?;
    let mut units: BTreeMap<String, String> = BTreeMap::new();
    for rec in mcap::read::LinearReader::new(&bytes).map_err(|e| read_err(file, e))? {
        match rec {
            Ok(mcap::records::Record::Metadata(m)) if m.name == nsa_master::record::MCAP_UNITS => {
                units.extend(m.metadata);
            }
            Ok(_) => {}
            // A recording cut short (a killed run) still has its messages up to there.
            Err(_) => break,
        }
    }
    let mut variables: BTreeMap<String, Variable> = BTreeMap::new();
    for msg in mcap::MessageStream::new(&bytes).map_err(|e| read_err(file, e))? {
        let msg = match msg {
            Ok(m) => m,
            Err(_) => break,
        };
        let topic = &msg.channel.topic;
        let obj: serde_json::Map<String, serde_json::Value> = serde_json::from_slice(&msg.data)
            .map_err(|e| {
                read_err(
                    file,
                    format!("a message on '{topic}' is not a JSON object: {e}"),
                )
            })?;
        let t = obj.get("time").and_then(|v| v.as_f64()).ok_or_else(|| {
            read_err(file, format!("a message on '{topic}' has no number 'time'"))
        })?;
        for (k, v) in obj.iter().filter(|(k, _)| *k != "time") {
            let name = format!("{topic}.{k}");
            let var = variables.entry(name).or_insert_with_key(|n| Variable {
                unit: units.get(n).cloned(),
                points: Vec::new(),
            });
            var.points.push((t, v.as_f64().unwrap_or(f64::NAN)));
        }
    }
    if variables.is_empty() {
        return Err(read_err(file, "no recorded messages"));
    }
    Ok(Recording {
        variables,
        units_from: "MCAP metadata",
    })
}

/// The PNG next to the recording when `--out` is not given: `RUN.png`.
pub fn default_output(recording: &Path) -> PathBuf {
    recording.with_extension("png")
}

/// Plots the variables `ys` of the recording `file` against time into `out` (PNG), one panel
/// per variable, each labelled with its unit.
pub fn plot(file: &Path, ys: &[String], out: &Path) -> Result<PathBuf, PlotRunError> {
    if ys.is_empty() {
        return Err(PlotRunError::NoVariables);
    }
    if ys.len() > MAX_VARIABLES {
        return Err(PlotRunError::TooManyVariables {
            count: ys.len(),
            max: MAX_VARIABLES,
        });
    }
    let rec = read(file)?;
    // Every name checked before anything is drawn.
    let names = ys
        .iter()
        .map(|y| rec.resolve(file, y))
        .collect::<Result<Vec<_>, _>>()?;
    let colours = [palette::TSM, palette::PD, palette::PAPER, palette::BOUND];
    let panels = names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let var = &rec.variables[name];
            let unit = match &var.unit {
                Some(u) if !u.is_empty() => format!("[{u}]"),
                _ => format!("(no unit in the {})", rec.units_from),
            };
            Panel {
                title: format!("{name} {unit}"),
                x_label: "time [s]".into(),
                y_label: format!("{name} {unit}"),
                series: vec![Series::line(
                    name.clone(),
                    colours[k % colours.len()],
                    plots::decimate(&var.points, MAX_POINTS),
                )],
                ..Default::default()
            }
        })
        .collect::<Vec<_>>();
    let rows = panels.len();
    let fig = Figure {
        title: file.file_name().map_or(file.display().to_string(), |n| {
            n.to_string_lossy().to_string()
        }),
        width: 1400,
        height: (120 + 320 * rows as u32).min(4000),
        rows,
        cols: 1,
        panels,
    };
    plots::render(&fig, out)?;
    Ok(out.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_units_and_names() {
        assert_eq!(
            split_unit("plant.q_l[1] [rad]"),
            ("plant.q_l[1]".into(), Some("rad".into()))
        );
        assert_eq!(split_unit("plant.q_l[1]"), ("plant.q_l[1]".into(), None));
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("r.csv");
        std::fs::write(&f, "time,a.x [m],b.x,a.y\n0,1,2,3\n0.5,4,NaN,6\n").unwrap();
        let r = read(&f).unwrap();
        assert_eq!(r.variables["a.x"].unit.as_deref(), Some("m"));
        assert_eq!(r.variables["a.x"].points, vec![(0.0, 1.0), (0.5, 4.0)]);
        assert!(r.variables["b.x"].points[1].1.is_nan());
        assert_eq!(r.resolve(&f, "y").unwrap(), "a.y");
        let amb = r.resolve(&f, "x").unwrap_err().to_string();
        assert!(amb.contains("'x' is ambiguous: a.x, b.x"), "{amb}");
        let unknown = r.resolve(&f, "zeta").unwrap_err().to_string();
        assert!(
            unknown.contains("no variable 'zeta'") && unknown.contains("a.x, a.y, b.x"),
            "{unknown}"
        );
    }

    #[test]
    fn malformed_csvs_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("r.csv");
        for (text, want) in [
            ("", "empty file"),
            ("t,a\n", "line 1: the header must be"),
            ("time,a\n0,1,2\n", "line 2: 3 fields, the header has 2"),
            (
                "time,a\n0,1\n1,x\n",
                "line 3: column 'a': 'x' is not a number",
            ),
        ] {
            std::fs::write(&f, text).unwrap();
            let e = read(&f).unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
        }
        let e = read(&dir.path().join("r.txt")).unwrap_err().to_string();
        assert!(e.contains("unknown recording format"), "{e}");
        let e = plot(&f, &[], &dir.path().join("o.png"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("at least one --y"), "{e}");
    }
}
