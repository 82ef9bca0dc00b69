//! A fixed-step Jacobi master written over the `fmi` crate, an FMI 2.0 importer that shares no
//! code with ours: its own unzip, its own `modelDescription.xml` reader (`fmi-schema`), its
//! own C bindings (bindgen over the standard's headers). It reads a project system file
//! (`models/*.system.toml`) and runs it as `nsa-cosim cosim` does for `algorithm = "jacobi"`:
//!
//! * every instance is instantiated, `fmi2SetupExperiment(t0)` is called, the start values are
//!   set in the file's order (the FMUs' `configuration` comes first: it selects the nominal
//!   model the other parameters belong to), then initialization mode is entered and left;
//! * at every communication point t_k = t0 + k h the connections are propagated, first those
//!   whose source output depends on no input directly (per the FMU's ModelStructure), then
//!   the others, so the controller sees the plant's y(t_k) before its u(t_k) is read; the
//!   recorded variables are read every `output_interval / h` points and at the last one;
//! * then every FMU steps from t_k to t_k + h.
//!
//! The result is compared with the CSV of `nsa-cosim cosim` by the crate's test.

use std::collections::HashSet;
use std::fmt;
use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::fmi2::schema::{Fmi2ModelDescription, ScalarVariableElement};
use fmi::traits::FmiImport;

/// What went wrong, in words naming the file, instance or variable.
#[derive(Debug)]
pub struct Error(pub String);

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

fn err(msg: impl Into<String>) -> Error {
    Error(msg.into())
}

/// A recorded run: the CSV header (`time`, then the recorded `instance.variable`s) and one row
/// of values per recorded communication point.
#[derive(Debug)]
pub struct Recording {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

/// One FMU instance. The instance is declared before the import so that it is freed
/// (`fmi2FreeInstance`) before the import's unpack directory is removed.
struct Slave {
    name: String,
    instance: InstanceCS,
    import: Fmi2Import,
    /// Outputs that depend directly on an input (a non-empty dependency list).
    feedthrough: HashSet<String>,
}

impl Slave {
    fn description(&self) -> &Fmi2ModelDescription {
        self.import.model_description()
    }

    fn variable(&self, var: &str) -> Result<(u32, &ScalarVariableElement), Error> {
        self.description()
            .model_variables
            .variables
            .iter()
            .find(|v| v.name == var)
            .map(|v| (v.value_reference, &v.elem))
            .ok_or_else(|| err(format!("instance '{}' has no variable '{var}'", self.name)))
    }

    fn real_vr(&self, var: &str) -> Result<u32, Error> {
        match self.variable(var)? {
            (vr, ScalarVariableElement::Real(_)) => Ok(vr),
            _ => Err(err(format!("'{}.{var}' is not a Real", self.name))),
        }
    }
}

fn check(what: &str, r: Result<impl fmt::Debug, impl fmt::Debug>) -> Result<(), Error> {
    r.map(|_| ()).map_err(|e| err(format!("{what}: {e:?}")))
}

fn split_ref(r: &str) -> Result<(&str, &str), Error> {
    r.trim()
        .split_once('.')
        .ok_or_else(|| err(format!("'{r}' is not 'instance.variable'")))
}

/// The strings of the array `key` of `table` (none when the key is absent).
fn strings<'a>(table: &'a toml::Table, key: &str) -> Result<Vec<&'a str>, Error> {
    table
        .get(key)
        .and_then(|v| v.as_array())
        .into_iter()
        .flatten()
        .map(|v| {
            v.as_str()
                .ok_or_else(|| err(format!("an entry of '{key}' is not a string")))
        })
        .collect()
}

fn open(name: &str, fmu: &Path, start: Option<&toml::Table>, t0: f64) -> Result<Slave, Error> {
    let import: Fmi2Import = fmi::import::from_path(fmu).map_err(|e| {
        err(format!(
            "{}: the fmi crate cannot import it: {e}",
            fmu.display()
        ))
    })?;
    let mut instance = import
        .instantiate_cs(name, false, false)
        .map_err(|e| err(format!("{name}: fmi2Instantiate failed: {e}")))?;
    let md = import.model_description();
    let vars = &md.model_variables.variables;
    let feedthrough = md
        .model_structure
        .outputs
        .unknowns
        .iter()
        .filter(|u| !u.dependencies.is_empty())
        .filter_map(|u| vars.get(u.index as usize - 1).map(|v| v.name.clone()))
        .collect();
    check(
        &format!("{name}: fmi2SetupExperiment"),
        Common::setup_experiment(&mut instance, None, t0, None),
    )?;
    let mut slave = Slave {
        name: name.to_string(),
        instance,
        import,
        feedthrough,
    };
    for (var, value) in start.into_iter().flatten() {
        let (vr, elem) = slave.variable(var)?;
        let what = format!("{name}: start value {var} = {value}");
        let r = match (elem, value) {
            (ScalarVariableElement::Real(_), toml::Value::Float(x)) => {
                slave.instance.set_real(&[vr], &[*x])
            }
            (ScalarVariableElement::Real(_), toml::Value::Integer(x)) => {
                slave.instance.set_real(&[vr], &[*x as f64])
            }
            (ScalarVariableElement::Integer(_), toml::Value::Integer(x)) => {
                let x = i32::try_from(*x).map_err(|_| err(format!("{what}: out of range")))?;
                slave.instance.set_integer(&[vr], &[x])
            }
            (ScalarVariableElement::Boolean(_), toml::Value::Boolean(b)) => {
                slave.instance.set_boolean(&[vr], &[i32::from(*b)])
            }
            _ => return Err(err(format!("{what}: unsupported type"))),
        };
        check(&what, r)?;
    }
    check(
        &format!("{name}: fmi2EnterInitializationMode"),
        Common::enter_initialization_mode(&mut slave.instance),
    )?;
    check(
        &format!("{name}: fmi2ExitInitializationMode"),
        Common::exit_initialization_mode(&mut slave.instance),
    )?;
    Ok(slave)
}

fn get_real(slaves: &mut [Slave], (i, vr): (usize, u32)) -> Result<f64, Error> {
    let mut v = [0.0];
    let name = slaves[i].name.clone();
    check(
        &format!("{name}: fmi2GetReal({vr})"),
        slaves[i].instance.get_real(&[vr], &mut v),
    )?;
    Ok(v[0])
}

/// Runs `system` (a `models/*.system.toml`; its FMU paths are relative to its directory) up
/// to `stop` seconds (the file's stop time when `None`).
pub fn run_system(system: &Path, stop: Option<f64>) -> Result<Recording, Error> {
    let text =
        std::fs::read_to_string(system).map_err(|e| err(format!("{}: {e}", system.display())))?;
    let doc: toml::Table = text
        .parse()
        .map_err(|e| err(format!("{}: {e}", system.display())))?;
    let dir = system.parent().unwrap_or(Path::new("."));
    let key = |t: &toml::Table, k: &str| -> Result<toml::Value, Error> {
        t.get(k)
            .cloned()
            .ok_or_else(|| err(format!("{}: no key '{k}'", system.display())))
    };
    let float = |v: toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64));
    let sim = key(&doc, "simulation")?;
    let sim = sim
        .as_table()
        .ok_or_else(|| err("[simulation] is not a table"))?;
    if sim.get("algorithm").and_then(|a| a.as_str()) != Some("jacobi") {
        return Err(err(format!(
            "{}: only algorithm = \"jacobi\" is run here",
            system.display()
        )));
    }
    let t0 = sim.get("start").cloned().and_then(float).unwrap_or(0.0);
    let h = float(key(sim, "step")?).ok_or_else(|| err("step is not a number"))?;
    let stop = match stop {
        Some(s) => s,
        None => float(key(sim, "stop")?).ok_or_else(|| err("stop is not a number"))?,
    };
    let every = sim
        .get("output_interval")
        .cloned()
        .and_then(float)
        .map_or(1, |dt| ((dt / h).round() as usize).max(1));

    let mut slaves = Vec::new();
    let instances = key(&doc, "instances")?;
    for (name, inst) in instances.as_table().into_iter().flatten() {
        let fmu = inst
            .get("fmu")
            .and_then(|f| f.as_str())
            .ok_or_else(|| err(format!("instance '{name}' has no fmu")))?;
        let path: PathBuf = dir.join(fmu);
        let start = inst.get("start").and_then(|s| s.as_table());
        slaves.push(open(name, &path, start, t0)?);
    }
    let find = |slaves: &[Slave], r: &str| -> Result<(usize, u32, bool), Error> {
        let (inst, var) = split_ref(r)?;
        let i = slaves
            .iter()
            .position(|s| s.name == inst)
            .ok_or_else(|| err(format!("no instance '{inst}' (in '{r}')")))?;
        Ok((
            i,
            slaves[i].real_vr(var)?,
            slaves[i].feedthrough.contains(var),
        ))
    };
    let mut connections = Vec::new();
    for c in strings(&doc, "connections")? {
        let (from, to) = c
            .split_once("->")
            .ok_or_else(|| err(format!("connection '{c}' has no '->'")))?;
        let (si, svr, through) = find(&slaves, from)?;
        let (di, dvr, _) = find(&slaves, to)?;
        connections.push((through, (si, svr), (di, dvr)));
    }
    // Sources without direct feedthrough first (a stable sort keeps the file's order within).
    connections.sort_by_key(|c| c.0);
    let mut header = vec!["time".to_string()];
    let mut columns = Vec::new();
    for r in strings(sim, "record")? {
        let (i, vr, _) = find(&slaves, r)?;
        header.push(r.to_string());
        columns.push((i, vr));
    }

    let mut rows = Vec::new();
    let n = ((stop - t0) / h).round() as usize;
    for k in 0..=n {
        let t = t0 + k as f64 * h;
        for &(_, src, (di, dvr)) in &connections {
            let v = get_real(&mut slaves, src)?;
            let name = slaves[di].name.clone();
            check(
                &format!("{name}: fmi2SetReal({dvr})"),
                slaves[di].instance.set_real(&[dvr], &[v]),
            )?;
        }
        if k % every == 0 || k == n {
            let mut row = vec![t];
            for &c in &columns {
                row.push(get_real(&mut slaves, c)?);
            }
            rows.push(row);
        }
        if k == n {
            break;
        }
        for s in &mut slaves {
            check(
                &format!("{}: fmi2DoStep at t = {t}", s.name),
                s.instance.do_step(t, h, true),
            )?;
        }
    }
    for s in &mut slaves {
        check(
            &format!("{}: fmi2Terminate", s.name),
            Common::terminate(&mut s.instance),
        )?;
    }
    Ok(Recording { header, rows })
}

/// Reads a CSV that `nsa-cosim cosim --out` wrote (a header line, then numbers).
pub fn read_csv(path: &Path) -> Result<Recording, Error> {
    let text =
        std::fs::read_to_string(path).map_err(|e| err(format!("{}: {e}", path.display())))?;
    let mut lines = text.lines();
    let header = lines
        .next()
        .ok_or_else(|| err(format!("{}: empty", path.display())))?
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .enumerate()
        .map(|(i, line)| {
            line.split(',')
                .map(|x| {
                    x.parse::<f64>()
                        .map_err(|e| err(format!("{}:{}: '{x}': {e}", path.display(), i + 2)))
                })
                .collect()
        })
        .collect::<Result<_, _>>()?;
    Ok(Recording { header, rows })
}

/// The first difference between two recordings, compared bit for bit (`f64::to_bits`), as
/// text naming the row, the time and the column; `None` when they are identical.
pub fn first_difference(ours: &Recording, theirs: &Recording) -> Option<String> {
    if ours.header != theirs.header {
        return Some(format!(
            "headers differ: {:?} vs {:?}",
            ours.header, theirs.header
        ));
    }
    if ours.rows.len() != theirs.rows.len() {
        return Some(format!(
            "{} rows vs {} rows",
            ours.rows.len(),
            theirs.rows.len()
        ));
    }
    for (k, (a, b)) in ours.rows.iter().zip(&theirs.rows).enumerate() {
        if a.len() != b.len() {
            return Some(format!("row {k}: {} vs {} columns", a.len(), b.len()));
        }
        for (j, (x, y)) in a.iter().zip(b).enumerate() {
            if x.to_bits() != y.to_bits() {
                return Some(format!(
                    "row {k} (t = {}), column '{}': {x:e} vs {y:e}",
                    a[0], ours.header[j]
                ));
            }
        }
    }
    None
}
