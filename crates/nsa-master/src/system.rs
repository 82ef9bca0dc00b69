//! The system: which FMUs, their start values, how they are connected, how to simulate — the
//! one [`SystemSpec`] that reading a TOML or SSP file produces ([`crate::load`](mod@crate::load)) and that
//! checking ([`crate::check`](mod@crate::check)), running ([`crate::run`]) and exporting as SSP
//! ([`crate::ssp`]) take. Plain data: this module reads no file and imports no other module
//! of the crate. The TOML form of a system file:
//!
//! ```toml
//! [instances.controller]
//! fmu = "../target/fmu/NsaController.fmu"   # relative to this file
//! start = { kp = 2.0, mode = "tsm" }
//!
//! [instances.plant]
//! fmu = "../target/fmu/NsaPlant.fmu"
//!
//! connections = [                            # (top level, before the tables in a real file)
//!   "controller.tau_1 -> plant.tau_1",
//!   "plant.q_1 -> controller.q_1",
//! ]
//!
//! [simulation]
//! start = 0.0
//! stop = 10.0
//! step = 1e-3
//! algorithm = "gauss-seidel"   # jacobi | gauss-seidel | adaptive
//! output_interval = 1e-2       # default: every step
//! record = ["plant.q_1"]        # default: every output of every instance
//! ```
//!
//! **Sources** (time-varying inputs). An input that is not connected can be driven by a signal
//! of time instead of a constant start value; `sources` is a top-level array (like
//! `connections`), written inline or as `[[sources]]` tables:
//!
//! ```toml
//! sources = [
//!   { to = "plant.tau_ext[1]", kind = "sine", amplitude = 0.05, frequency_hz = 0.5, phase = 0.0, offset = 0.0 },
//!   { to = "plant.tau_ext[2]", kind = "constant", value = 0.1 },
//!   { to = "plant.tau_ext[3]", kind = "step", time = 1.0, before = 0.0, after = 0.2 },
//!   { to = "controller.r_1", kind = "table", time = [0.0, 1.0, 2.0], value = [0.0, 1.0, 0.0] },
//! ]
//! ```
//!
//! * `sine`: `offset + amplitude·sin(2π·frequency_hz·t + phase)` (`phase` in rad and `offset`
//!   default to 0; evaluated as `offset + amplitude * (TAU * frequency_hz * t + phase).sin()`,
//!   the formula of nsa-experiment's disturbance, so a co-simulated disturbance is bitwise the
//!   monolithic one);
//! * `constant`: `value`;
//! * `step`: `before` for `t < time`, `after` from `t >= time` on;
//! * `table`: piecewise linear through the points (`time` strictly increasing, as many
//!   `value`s), held at the first/last value outside them.
//!
//! The master evaluates every source at each communication point (`t_k = t0 + k·h` for the
//! fixed-step algorithms, the accepted or retried time for `adaptive`) and sets the inputs
//! before the connections are propagated and the FMUs step, so the input is held constant over
//! each macro step (zero-order hold, like a connection). The check requires the target to be an
//! input of type Real that no connection and no other source feeds; a start value on it is
//! allowed (it applies during initialisation, the source from `t0` on). SSP export refuses a
//! system with sources (SSD 1.0 has no element for a signal generator; see `ssp`).

use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A start value as written in the file; converted to the variable's type by `check`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum StartValue {
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
}

impl std::fmt::Display for StartValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Bool(b) => write!(f, "{b}"),
            Self::Int(i) => write!(f, "{i}"),
            Self::Float(x) => write!(f, "{x:?}"),
            Self::Str(s) => write!(f, "{s:?}"),
        }
    }
}

impl StartValue {
    /// Parses a command-line value: `true`/`false`, an integer, a real, else a string.
    pub fn parse_cli(text: &str) -> Self {
        let t = text.trim();
        if t == "true" {
            Self::Bool(true)
        } else if t == "false" {
            Self::Bool(false)
        } else if let Ok(i) = t.parse::<i64>() {
            Self::Int(i)
        } else if let Ok(x) = t.parse::<f64>() {
            Self::Float(x)
        } else {
            Self::Str(t.to_string())
        }
    }
}

/// Start values in the order they are written: they are applied to the FMU in that order,
/// which matters for FMUs with structural parameters (e.g. a `configuration` switch that
/// loads a different default parameter set must come before the parameters it affects).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StartValues(pub Vec<(String, StartValue)>);

impl StartValues {
    /// Sets (or replaces, keeping its position) a value.
    pub fn insert(&mut self, name: String, v: StartValue) {
        match self.0.iter_mut().find(|(n, _)| *n == name) {
            Some(e) => e.1 = v,
            None => self.0.push((name, v)),
        }
    }
    /// The value of a variable, if given.
    pub fn get(&self, name: &str) -> Option<&StartValue> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    pub fn iter(&self) -> impl Iterator<Item = (&String, &StartValue)> {
        self.0.iter().map(|(n, v)| (n, v))
    }
}

impl std::ops::Index<&str> for StartValues {
    type Output = StartValue;
    fn index(&self, name: &str) -> &StartValue {
        match self.get(name) {
            Some(v) => v,
            None => panic!("no start value for '{name}'"),
        }
    }
}

impl<'de> Deserialize<'de> for StartValues {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = StartValues;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a table of start values")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut m: A,
            ) -> Result<StartValues, A::Error> {
                // The toml deserializer hands out keys sorted; their spans give the file order.
                let mut entries: Vec<(usize, String, StartValue)> = Vec::new();
                while let Some((k, v)) = m.next_entry::<toml::Spanned<String>, StartValue>()? {
                    let pos = k.span().start;
                    entries.push((pos, k.into_inner(), v));
                }
                entries.sort_by_key(|e| e.0);
                Ok(StartValues(
                    entries.into_iter().map(|(_, k, v)| (k, v)).collect(),
                ))
            }
        }
        d.deserialize_map(V)
    }
}

/// One FMU instance of the system.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InstanceSpec {
    /// Path of the `.fmu`, relative to the system file.
    pub fmu: PathBuf,
    /// Start values by variable name, applied in file order.
    #[serde(default)]
    pub start: StartValues,
}

/// The co-simulation algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    Jacobi,
    #[default]
    GaussSeidel,
    Adaptive,
}

impl Algorithm {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Jacobi => "jacobi",
            Self::GaussSeidel => "gauss-seidel",
            Self::Adaptive => "adaptive",
        }
    }
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "jacobi" => Self::Jacobi,
            "gauss-seidel" | "gauss_seidel" | "gs" => Self::GaussSeidel,
            "adaptive" => Self::Adaptive,
            _ => return None,
        })
    }
}

/// `[simulation]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    #[serde(default)]
    pub start: f64,
    pub stop: f64,
    /// Macro (communication) step; for `adaptive`, the initial and maximum step.
    pub step: f64,
    #[serde(default)]
    pub algorithm: Algorithm,
    /// Recording interval (a multiple of `step` for fixed-step runs); default: every step.
    #[serde(default)]
    pub output_interval: Option<f64>,
    /// Recorded variables `instance.variable`; default: every output of every instance.
    #[serde(default)]
    pub record: Option<Vec<String>>,
    /// Adaptive: relative tolerance on the coupling signals.
    #[serde(default = "default_rtol")]
    pub rtol: f64,
    /// Adaptive: absolute tolerance on the coupling signals.
    #[serde(default = "default_atol")]
    pub atol: f64,
    /// Adaptive: smallest step.
    #[serde(default)]
    pub min_step: Option<f64>,
}

fn default_rtol() -> f64 {
    1e-3
}
fn default_atol() -> f64 {
    1e-6
}

/// One time-varying input (see the module doc, "Sources").
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct SourceSpec {
    /// The driven input, `instance.variable`.
    pub to: String,
    /// The signal.
    #[serde(flatten)]
    pub signal: Signal,
}

/// A signal of time, evaluated by [`Signal::eval`] at each communication point.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Signal {
    /// `value`.
    Constant { value: f64 },
    /// `offset + amplitude·sin(2π·frequency_hz·t + phase)`.
    Sine {
        amplitude: f64,
        frequency_hz: f64,
        #[serde(default)]
        phase: f64,
        #[serde(default)]
        offset: f64,
    },
    /// `before` for `t < time`, else `after`.
    Step { time: f64, before: f64, after: f64 },
    /// Linear interpolation through `(time[i], value[i])`, held outside.
    Table { time: Vec<f64>, value: Vec<f64> },
}

impl Signal {
    /// The `kind` as written in the file.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Constant { .. } => "constant",
            Self::Sine { .. } => "sine",
            Self::Step { .. } => "step",
            Self::Table { .. } => "table",
        }
    }

    /// Why the parameters cannot give a signal (non-finite numbers, a bad table), if so.
    pub fn validate(&self) -> Result<(), String> {
        let finite = |name: &str, x: f64| {
            if x.is_finite() {
                Ok(())
            } else {
                Err(format!("{name} = {x} is not finite"))
            }
        };
        match self {
            Self::Constant { value } => finite("value", *value),
            Self::Sine {
                amplitude,
                frequency_hz,
                phase,
                offset,
            } => {
                finite("amplitude", *amplitude)?;
                finite("frequency_hz", *frequency_hz)?;
                finite("phase", *phase)?;
                finite("offset", *offset)
            }
            Self::Step {
                time,
                before,
                after,
            } => {
                finite("time", *time)?;
                finite("before", *before)?;
                finite("after", *after)
            }
            Self::Table { time, value } => {
                if time.is_empty() || time.len() != value.len() {
                    return Err(format!(
                        "needs as many values as times, at least one ({} times, {} values)",
                        time.len(),
                        value.len()
                    ));
                }
                for (i, (t, v)) in time.iter().zip(value).enumerate() {
                    finite(&format!("time[{i}]"), *t)?;
                    finite(&format!("value[{i}]"), *v)?;
                }
                if let Some(i) = time.windows(2).position(|w| w[1] <= w[0]) {
                    return Err(format!(
                        "time must be strictly increasing (time[{}] = {} after time[{i}] = {})",
                        i + 1,
                        time[i + 1],
                        time[i]
                    ));
                }
                Ok(())
            }
        }
    }

    /// The value at time `t` (no allocation; a table is searched by bisection).
    #[inline]
    pub fn eval(&self, t: f64) -> f64 {
        match self {
            Self::Constant { value } => *value,
            // The formula of nsa-experiment's disturbance, b + a sin(2π f t), term for term.
            Self::Sine {
                amplitude,
                frequency_hz,
                phase,
                offset,
            } => offset + amplitude * (std::f64::consts::TAU * frequency_hz * t + phase).sin(),
            Self::Step {
                time,
                before,
                after,
            } => {
                if t < *time {
                    *before
                } else {
                    *after
                }
            }
            Self::Table { time, value } => {
                // First index with time[i] > t.
                let i = time.partition_point(|x| *x <= t);
                if i == 0 {
                    value.first().copied().unwrap_or(0.0)
                } else if i >= time.len() {
                    value.last().copied().unwrap_or(0.0)
                } else {
                    let (t0, t1, v0, v1) = (time[i - 1], time[i], value[i - 1], value[i]);
                    v0 + (v1 - v0) * ((t - t0) / (t1 - t0))
                }
            }
        }
    }
}

/// A system as read from its file, names unresolved (see `check` for the resolved form).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemSpec {
    pub instances: BTreeMap<String, InstanceSpec>,
    #[serde(default)]
    pub connections: Vec<String>,
    /// Time-varying inputs (see the module doc, "Sources").
    #[serde(default)]
    pub sources: Vec<SourceSpec>,
    pub simulation: Settings,
    /// Start values `instance.variable = value` given outside the file (the CLI's `--set`),
    /// applied after the file's; errors about them name them as `--set instance.variable`.
    #[serde(skip)]
    pub start_overrides: Vec<(String, StartValue)>,
    /// The file it was read from (set by the loader; FMU paths are relative to its folder).
    #[serde(skip)]
    pub source: PathBuf,
    /// For a spec read from an `.ssp`: the unpacked archive its FMU paths point into.
    #[serde(skip)]
    pub unpacked: Unpacked,
}

/// Keeps an unpacked `.ssp` alive as long as a spec refers to its FMUs.
#[derive(Debug, Clone, Default)]
pub struct Unpacked(pub Option<Arc<tempfile::TempDir>>);

impl PartialEq for Unpacked {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// What the caller gives outside the file (the CLI's `--step`, `--stop`, `--algorithm` and
/// `--set`); it wins over the file. For an `.ssp` the step and stop time are applied while it
/// is read, so a file written by another tool that lacks them can still run (see `ssp`,
/// "Import").
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    pub step: Option<f64>,
    pub stop: Option<f64>,
    pub algorithm: Option<Algorithm>,
    /// `instance.variable = value`, applied after the file's start values.
    pub starts: Vec<(String, StartValue)>,
}

impl Overrides {
    /// Puts the given step and stop time into `s`.
    pub fn apply_settings(&self, s: &mut Settings) {
        if let Some(h) = self.step {
            s.step = h;
        }
        if let Some(t) = self.stop {
            s.stop = t;
        }
    }
}

/// Errors reading a system file.
#[derive(Debug, thiserror::Error)]
pub enum SystemError {
    #[error("{file}: cannot read: {cause}")]
    Io {
        file: PathBuf,
        cause: std::io::Error,
    },
    #[error("{file}: invalid system file: {message}")]
    Toml { file: PathBuf, message: String },
    #[error("{file}: {message}")]
    Ssp { file: PathBuf, message: String },
    #[error("{file}: unsupported system file extension (expected .toml or .ssp)")]
    Extension { file: PathBuf },
}

impl SystemSpec {
    /// Puts the caller's settings, algorithm and start values into the spec.
    pub fn apply(&mut self, o: &Overrides) {
        o.apply_settings(&mut self.simulation);
        if let Some(a) = o.algorithm {
            self.simulation.algorithm = a;
        }
        self.start_overrides.extend(o.starts.iter().cloned());
    }

    /// The start values of instance `name` as they apply: the file's, in file order, with
    /// [`Self::start_overrides`] on top (replacing a value in its place, or appended).
    pub fn start_values(&self, name: &str) -> StartValues {
        let mut starts = self
            .instances
            .get(name)
            .map(|i| i.start.clone())
            .unwrap_or_default();
        for (r, v) in &self.start_overrides {
            if let Some((i, var)) = split_ref(r) {
                if i == name {
                    starts.insert(var.to_string(), v.clone());
                }
            }
        }
        starts
    }

    /// The FMU path of an instance, resolved against the system file's folder.
    pub fn fmu_path(&self, inst: &InstanceSpec) -> PathBuf {
        if inst.fmu.is_absolute() {
            inst.fmu.clone()
        } else {
            self.source
                .parent()
                .unwrap_or_else(|| Path::new("."))
                .join(&inst.fmu)
        }
    }
}

/// `instance.variable` split at the first dot (variable names may contain dots).
pub fn split_ref(text: &str) -> Option<(&str, &str)> {
    let (i, v) = text.trim().split_once('.')?;
    if i.is_empty() || v.is_empty() {
        None
    } else {
        Some((i, v))
    }
}

/// A connection `a.x -> b.y` split into its two ends.
pub fn split_connection(text: &str) -> Option<(&str, &str)> {
    let (from, to) = text.split_once("->")?;
    Some((from.trim(), to.trim()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_system_file() {
        let text = r#"
connections = ["a.y -> b.u"]
[instances.a]
fmu = "a.fmu"
start = { x = 0.5, k = 2, on = true, s = "hi" }
[instances.b]
fmu = "/abs/b.fmu"
[simulation]
stop = 1.0
step = 0.01
algorithm = "jacobi"
"#;
        let s = SystemSpec::from_toml(text, Path::new("/sys/x.toml")).expect("parse");
        assert_eq!(s.simulation.algorithm, Algorithm::Jacobi);
        let a = &s.instances["a"];
        assert_eq!(a.start["k"], StartValue::Int(2));
        assert_eq!(a.start["x"], StartValue::Float(0.5));
        let order: Vec<&str> = a.start.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(order, ["x", "k", "on", "s"], "file order is kept");
        assert_eq!(s.fmu_path(a), PathBuf::from("/sys/a.fmu"));
        assert_eq!(s.fmu_path(&s.instances["b"]), PathBuf::from("/abs/b.fmu"));
        assert_eq!(split_connection(&s.connections[0]), Some(("a.y", "b.u")));
        assert_eq!(split_ref("plant.arm.q_1"), Some(("plant", "arm.q_1")));
    }

    #[test]
    fn unknown_keys_and_missing_settings_are_errors() {
        let e = SystemSpec::from_toml(
            "[simulation]\nstop=1\nstep=0.1\nfoo=1\n[instances]\n",
            Path::new("s.toml"),
        )
        .expect_err("unknown key");
        assert!(e.to_string().contains("foo"), "{e}");
        assert!(SystemSpec::from_toml("[instances]\n", Path::new("s.toml")).is_err());
    }

    #[test]
    fn parses_and_evaluates_sources() {
        let text = r#"
sources = [
  { to = "p.a", kind = "sine", amplitude = 2.0, frequency_hz = 0.5, phase = 0.25 },
  { to = "p.b", kind = "constant", value = -1.5 },
  { to = "p.c", kind = "step", time = 1.0, before = 0.0, after = 3.0 },
  { to = "p.d", kind = "table", time = [0.0, 1.0, 3.0], value = [1.0, 3.0, -1.0] },
]
[instances.p]
fmu = "p.fmu"
[simulation]
stop = 1.0
step = 0.01
"#;
        let s = SystemSpec::from_toml(text, Path::new("s.toml")).expect("parse");
        assert_eq!(s.sources.len(), 4);
        let kinds: Vec<&str> = s.sources.iter().map(|x| x.signal.kind()).collect();
        assert_eq!(kinds, ["sine", "constant", "step", "table"]);
        assert_eq!(s.sources[0].to, "p.a");
        let sine = &s.sources[0].signal;
        let t = 0.3;
        let want = 0.0 + 2.0 * (std::f64::consts::TAU * 0.5 * t + 0.25).sin();
        assert_eq!(sine.eval(t).to_bits(), want.to_bits());
        assert_eq!(s.sources[1].signal.eval(7.0), -1.5);
        let step = &s.sources[2].signal;
        assert_eq!((step.eval(0.999), step.eval(1.0)), (0.0, 3.0));
        let table = &s.sources[3].signal;
        for (t, v) in [
            (-1.0, 1.0),
            (0.0, 1.0),
            (0.5, 2.0),
            (1.0, 3.0),
            (2.0, 1.0),
            (3.0, -1.0),
            (9.0, -1.0),
        ] {
            assert_eq!(table.eval(t), v, "table at {t}");
        }
        for s in &s.sources {
            s.signal.validate().expect("valid");
        }

        // [[sources]] tables alone.
        let tables = "[instances.p]\nfmu = \"p.fmu\"\n[[sources]]\nto = \"p.c\"\nkind = \"step\"\ntime = 1.0\nbefore = 0.0\nafter = 3.0\n[simulation]\nstop = 1.0\nstep = 0.01\n";
        let s = SystemSpec::from_toml(tables, Path::new("s.toml")).expect("tables");
        assert_eq!(s.sources[0].signal.kind(), "step");

        // Unknown kinds and unknown or missing fields are errors naming them.
        for (bad, word) in [
            (r#"{ to = "p.a", kind = "ramp", value = 1.0 }"#, "ramp"),
            (
                r#"{ to = "p.a", kind = "constant", value = 1.0, gain = 2.0 }"#,
                "gain",
            ),
            (
                r#"{ to = "p.a", kind = "sine", amplitude = 1.0 }"#,
                "frequency_hz",
            ),
        ] {
            let t =
                format!("sources = [{bad}]\n[instances]\n[simulation]\nstop = 1.0\nstep = 0.1\n");
            let e = SystemSpec::from_toml(&t, Path::new("s.toml")).expect_err(bad);
            assert!(e.to_string().contains(word), "{bad}: {e}");
        }
        let bad_tables = [
            Signal::Table {
                time: vec![],
                value: vec![],
            },
            Signal::Table {
                time: vec![0.0, 1.0],
                value: vec![1.0],
            },
            Signal::Table {
                time: vec![0.0, 0.0],
                value: vec![1.0, 2.0],
            },
            Signal::Constant { value: f64::NAN },
        ];
        for b in bad_tables {
            assert!(b.validate().is_err(), "{b:?}");
        }
    }
}
