//! Test support shared by every test that drives an FMU binary through its raw C functions
//! (`crates/nsa-fmi2/tests`, `fmu/controller/tests`, `crates/nsa-master/tests`): building the
//! binaries with cargo, loading them through the importer's own raw loader
//! ([`nsa_fmi2::import::RawLibrary`], the table the safe importer calls), looking up value
//! references in each binary's own XML, and a logger that records the messages of each
//! instance.
//!
//! The tests call the C functions directly on purpose (to check how the export layer handles
//! misuse), so this crate is test code: it panics with a message on anything unexpected.
//!
//! The logger is a non-variadic `extern "C"` function transmuted to the variadic
//! `fmi2CallbackLogger` type: Rust cannot define C-variadic functions on stable, and the
//! export layer always calls the logger as `(env, name, status, category, "%s", message)`,
//! which passes the same registers either way on the x86-64 System V and AArch64 Linux ABIs.
//! (The importer itself formats through a C shim instead, see `nsa_fmi2::import::LogSink`;
//! the recording logger here also checks that the layer really passes `"%s"`.)

#![allow(non_snake_case)]
#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]

/// Builders of small C FMUs for tests and benchmarks (needs `cc` on `PATH`); moved here from
/// the importer's public API (`nsa_fmi2_testing::fixture`), since nothing but tests uses them.
pub mod fixture;
pub mod fmi3;

use std::collections::HashMap;
use std::ffi::{c_char, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use nsa_fmi2::import::RawLibrary;
use nsa_fmi2::types::*;

/// The workspace root (this crate is `crates/nsa-fmi2/testing`).
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../..")
}

/// Builds the workspace's libraries once per test binary
/// ([`nsa_fmi2::export::package::build_workspace_libraries`]: the same feature resolution as
/// `cargo build --release --workspace`, so nothing is compiled a second time), checks that
/// the libraries of `packages` are there, and returns the release directory that holds them.
pub fn build_release(packages: &[&str]) -> PathBuf {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    let release = BUILT
        .get_or_init(|| {
            nsa_fmi2::export::package::build_workspace_libraries(&workspace_root())
                .unwrap_or_else(|e| panic!("{e}"))
        })
        .clone();
    for p in packages {
        let so = release.join(format!("lib{}.so", p.replace('-', "_")));
        assert!(so.exists(), "{p}: {} was not built", so.display());
    }
    release
}

/// One log message: status, category, text.
#[derive(Debug, Clone, PartialEq)]
pub struct Msg {
    pub status: fmi2Status,
    pub category: String,
    pub text: String,
}

/// The per-instance log (pointed to by `componentEnvironment`).
#[derive(Default, Debug)]
pub struct Log {
    pub msgs: Mutex<Vec<Msg>>,
}

impl Log {
    pub fn take(&self) -> Vec<Msg> {
        std::mem::take(&mut *self.msgs.lock().unwrap())
    }
    /// Asserts that some message contains `needle` (and returns the log for inspection).
    pub fn expect(&self, needle: &str) -> Vec<Msg> {
        let msgs = self.take();
        assert!(
            msgs.iter().any(|m| m.text.contains(needle)),
            "no log message contains {needle:?}; got {msgs:#?}"
        );
        msgs
    }
}

unsafe extern "C" fn record(
    env: fmi2ComponentEnvironment,
    _name: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    format: fmi2String,
    arg: *const c_char,
) {
    // SAFETY: `env` is the `componentEnvironment` of `callbacks`, a `&Log` that the test keeps
    // alive while the instance lives (FMI 2.0 §2.1.5: the FMU passes it back unchanged).
    let log = unsafe { &*(env as *const Log) };
    // SAFETY: the export layer passes NUL-terminated strings for format, message and category.
    let fmt = unsafe { CStr::from_ptr(format) }.to_string_lossy();
    assert_eq!(fmt, "%s", "the layer must log with format \"%s\"");
    // SAFETY: with format "%s" (checked above) the one variadic argument is a C string.
    let text = unsafe { CStr::from_ptr(arg) }
        .to_string_lossy()
        .into_owned();
    // SAFETY: as for `format`.
    let category = unsafe { CStr::from_ptr(category) }
        .to_string_lossy()
        .into_owned();
    log.msgs.lock().unwrap().push(Msg {
        status,
        category,
        text,
    });
}

type Fixed = unsafe extern "C" fn(
    fmi2ComponentEnvironment,
    fmi2String,
    fmi2Status,
    fmi2String,
    fmi2String,
    *const c_char,
);

/// The recording logger as a `fmi2CallbackLogger`.
pub fn logger() -> fmi2CallbackLogger {
    let f: Fixed = record;
    // SAFETY: see the module comment (same register assignment for this call shape); a
    // non-null function pointer and `Option` of one have the same layout.
    unsafe { std::mem::transmute::<Fixed, fmi2CallbackLogger>(f) }
}

/// Callbacks whose environment is `log` (the recording logger if `with_logger`, else none).
/// Keep `log` and the box alive as long as the instance.
pub fn callbacks(log: &Log, with_logger: bool) -> Box<fmi2CallbackFunctions> {
    Box::new(fmi2CallbackFunctions {
        logger: if with_logger { logger() } else { None },
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: log as *const Log as *mut c_void,
    })
}

/// `fmi2Instantiate(name, ty, guid, NULL, callbacks, visible = false, loggingOn = false)`.
pub fn instantiate(
    api: &RawLibrary,
    name: &str,
    guid: &str,
    ty: fmi2Type,
    callbacks: &fmi2CallbackFunctions,
) -> fmi2Component {
    let name = CString::new(name).unwrap();
    let guid = CString::new(guid).unwrap();
    // SAFETY: `api` is an FMI 2.0 binary; name and GUID are NUL-terminated and alive across the
    // call, the resource location may be NULL, `callbacks` outlives the call (the FMU keeps a
    // copy of the struct, FMI 2.0 §2.1.5).
    unsafe {
        (api.fmi2Instantiate)(
            name.as_ptr(),
            ty,
            guid.as_ptr(),
            std::ptr::null(),
            callbacks,
            FMI2_FALSE,
            FMI2_FALSE,
        )
    }
}

/// A library built with `nsa_fmi2::export` (which also exports `nsa_fmu_model_description`),
/// loaded raw, with its XML, GUID and value references.
pub struct Lib {
    pub api: RawLibrary,
    pub xml: String,
    pub guid: String,
    vrs: HashMap<String, fmi2ValueReference>,
}

impl Lib {
    /// Loads the library at `path` (panics with the importer's error if that fails).
    pub fn load(path: &Path) -> Lib {
        let api = RawLibrary::load(path).unwrap_or_else(|e| panic!("{e}"));
        // SAFETY: `nsa_fmu_model_description` is defined by `export_fmu!` with exactly this
        // signature; `describe` is used only while `api` is loaded (here).
        let describe: unsafe extern "C" fn() -> *const c_char = unsafe {
            api.symbol("nsa_fmu_model_description")
                .unwrap_or_else(|e| panic!("{e}"))
        };
        // SAFETY: no arguments; it returns a pointer to a static string (or NULL, checked).
        let p = unsafe { describe() };
        assert!(
            !p.is_null(),
            "{}: nsa_fmu_model_description returned NULL",
            path.display()
        );
        // SAFETY: non-NULL (checked above), NUL-terminated, static in the loaded library.
        let xml = unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
        let md = nsa_fmi2::xml_read::parse_model_description(&xml).expect("own XML parses");
        let vrs = md
            .model_variables
            .iter()
            .map(|v| (v.name.clone(), v.value_reference))
            .collect();
        Lib {
            api,
            guid: md.guid.clone(),
            xml,
            vrs,
        }
    }

    /// The value reference of `name` (panics with the name if unknown: a test bug).
    pub fn vr(&self, name: &str) -> fmi2ValueReference {
        *self
            .vrs
            .get(name)
            .unwrap_or_else(|| panic!("no variable {name}"))
    }
}

/// The export layer's oscillator fixture, built once and packaged as `Oscillator.fmu` in a
/// directory kept for the whole test binary.
pub fn oscillator_fmu() -> &'static Path {
    static FMU: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &FMU.get_or_init(|| package_oscillator(nsa_fmi2::export::package::FmiVersion::V2))
        .1
}

/// The oscillator fixture packaged as an FMI 3.0 archive (`Oscillator.fmu` with
/// `binaries/x86_64-linux/`; the same library, built once), in its own directory kept for the
/// whole test binary.
pub fn oscillator_fmu3() -> &'static Path {
    static FMU: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &FMU.get_or_init(|| package_oscillator(nsa_fmi2::export::package::FmiVersion::V3))
        .1
}

fn package_oscillator(
    version: nsa_fmi2::export::package::FmiVersion,
) -> (tempfile::TempDir, PathBuf) {
    let so =
        build_release(&["nsa-fmi2-fixture-oscillator"]).join("libnsa_fmi2_fixture_oscillator.so");
    let dir = tempfile::tempdir().expect("tempdir");
    let fmu = nsa_fmi2::export::package::package_library_as(&so, dir.path(), version)
        .unwrap_or_else(|e| panic!("{e}"));
    (dir, fmu)
}

/// Checks that every declaration of an FMU's variable table (name, description, unit,
/// display unit, min, max) is in its `modelDescription.xml` as the import side reads it back
/// (the property the table builder guarantees by construction, checked for each FMU's own
/// table); returns the parsed description for the FMU's own assertions.
pub fn assert_declarations_reach_xml<M>(
    table: &nsa_fmi2::export::table::VariableTable<M>,
) -> nsa_fmi2::description::ModelDescription {
    use nsa_fmi2::description::VariableType;
    let md = nsa_fmi2::xml_read::parse_model_description(table.xml().expect("XML written"))
        .expect("XML parses");
    assert_eq!(md.model_variables.len(), table.variables().len());
    for (v, x) in table.variables().iter().zip(&md.model_variables) {
        assert_eq!(v.name, x.name);
        assert_eq!(
            Some(v.description.as_str()),
            x.description.as_deref(),
            "{}",
            v.name
        );
        let (unit, min, max) = match &x.kind {
            VariableType::Real { unit, min, max, .. } => (unit.clone(), *min, *max),
            VariableType::Integer { min, max, .. } => {
                (None, min.map(f64::from), max.map(f64::from))
            }
            _ => (None, None, None),
        };
        assert_eq!(v.unit, unit, "{}: unit", v.name);
        assert_eq!(v.min, min, "{}: min", v.name);
        assert_eq!(v.max, max, "{}: max", v.name);
        assert_eq!(
            v.display_unit.as_deref(),
            x.kind.display_unit(),
            "{}: display unit",
            v.name
        );
    }
    md
}

/// The display-unit checks both NSA FMUs share (FMI 2.0 §2.2.2, §2.2.7): every declaration
/// reaches the XML ([`assert_declarations_reach_xml`]); each `(variable, unit, display unit)`
/// of `expected` is what the XML declares; the XML defines deg = 180/π · rad and
/// mm = 1000 · m; and the documentation page shows both.
pub fn assert_deg_and_mm_display_units<M>(
    table: &nsa_fmi2::export::table::VariableTable<M>,
    expected: &[(&str, &str, Option<&str>)],
) {
    let md = assert_declarations_reach_xml(table);
    for &(name, unit, display) in expected {
        let v = md.variable(name).unwrap_or_else(|| panic!("{name}"));
        assert_eq!(
            (
                md.unit_of(v).unwrap_or_default(),
                v.kind.display_unit().map(str::to_string)
            ),
            (unit.to_string(), display.map(str::to_string)),
            "{name}"
        );
    }
    let deg = md
        .unit_definition("rad")
        .and_then(|u| u.display_unit("deg"))
        .expect("rad has deg");
    assert_eq!(deg.factor, 180.0 / std::f64::consts::PI);
    assert_eq!(deg.display(std::f64::consts::PI), 180.0);
    let mm = md
        .unit_definition("m")
        .and_then(|u| u.display_unit("mm"))
        .expect("m has mm");
    assert_eq!((mm.factor, mm.offset), (1000.0, 0.0));
    let html = table
        .html_c()
        .expect("page written")
        .to_str()
        .expect("UTF-8");
    assert!(html.contains("<th>display unit</th>"), "{html}");
    assert!(html.contains("deg (= 57.29577951308232 · rad)"), "{html}");
    assert!(html.contains("mm (= 1000 · m)"), "{html}");
}

/// Set to `1`, [`assert_generated_page`] writes the rendered page instead of comparing it.
pub const WRITE_DOCS_ENV: &str = "NSA_WRITE_DOCS";

/// The first line in which `committed` and `rendered` differ, as text naming the line and
/// quoting both; `None` when the two are the same text.
pub fn first_line_difference(committed: &str, rendered: &str) -> Option<String> {
    if committed == rendered {
        return None;
    }
    let (mut a, mut b) = (committed.split('\n'), rendered.split('\n'));
    for line in 1.. {
        match (a.next(), b.next()) {
            (Some(x), Some(y)) if x == y => {}
            (x, y) => {
                return Some(format!(
                    "line {line}: committed {:?}, rendered {:?}",
                    x.unwrap_or("<end of file>"),
                    y.unwrap_or("<end of file>")
                ))
            }
        }
    }
    unreachable!("two different texts differ in some line")
}

/// Checks that the committed generated page at `path` (relative to the workspace root) is
/// `rendered`, so that a generated page cannot drift from its source; with
/// `NSA_WRITE_DOCS=1` ([`WRITE_DOCS_ENV`]) writes `rendered` there instead.
pub fn assert_generated_page(rendered: &str, path: &str) {
    let file = workspace_root().join(path);
    if std::env::var(WRITE_DOCS_ENV).as_deref() == Ok("1") {
        std::fs::write(&file, rendered).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        return;
    }
    let committed = std::fs::read_to_string(&file)
        .unwrap_or_else(|e| panic!("{}: {e} (write it with {WRITE_DOCS_ENV}=1)", file.display()));
    if let Some(d) = first_line_difference(&committed, rendered) {
        panic!(
            "{path} is not what the variable table renders ({d}); if the table is right, \
             rewrite the page with {WRITE_DOCS_ENV}=1 and commit it"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::first_line_difference;

    #[test]
    fn a_changed_added_or_removed_line_is_a_difference() {
        let page = "# P\n\n| a | rad |\n";
        assert_eq!(first_line_difference(page, page), None);
        let d = first_line_difference(page, "# P\n\n| a | deg |\n").expect("changed");
        assert!(
            d.starts_with("line 3:") && d.contains("rad") && d.contains("deg"),
            "{d}"
        );
        let d = first_line_difference(page, "# P\n\n| a | rad |\n| b | m |\n").expect("added");
        assert!(d.starts_with("line 4:") && d.contains("| b | m |"), "{d}");
        let d = first_line_difference(page, "# P\n").expect("removed");
        assert!(
            d.starts_with("line 3:") && d.contains("<end of file>"),
            "{d}"
        );
        let d = first_line_difference(page, "# P\n\n| a | rad |").expect("no final newline");
        assert!(
            d.starts_with("line 4:") && d.contains("<end of file>"),
            "{d}"
        );
    }
}
