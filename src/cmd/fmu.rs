//! `nsa-cosim fmu --out DIR`: builds both FMU cdylibs and packages them as FMI 2.0 FMUs.
//!
//! Like `cargo fmi bundle`, the packager does not link the FMU crates (their exported C symbols
//! would clash with each other): it runs `cargo build --release -p nsa-controller-fmu -p
//! nsa-plant-fmu`, loads each built `.so`, asks it for its `modelDescription.xml`
//! (`nsa_fmu_model_description`) and documentation page (`nsa_fmu_documentation_html`),
//! both generated from the FMU's one variable table, and writes `DIR/<modelIdentifier>.fmu`:
//!
//! ```text
//! modelDescription.xml
//! binaries/linux64/<modelIdentifier>.so
//! documentation/index.html
//! ```

use std::ffi::{c_char, CStr};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use anyhow::{bail, Context};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Directory to write the .fmu files to (created if missing).
    #[arg(long, default_value = "target/fmu")]
    pub out: PathBuf,
}

/// The FMU crates: (cargo package, library file stem).
pub const FMU_CRATES: [(&str, &str); 2] = [
    ("nsa-controller-fmu", "nsa_controller_fmu"),
    ("nsa-plant-fmu", "nsa_plant_fmu"),
];

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    for p in package_all(&args.out)? {
        println!("{}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Builds both FMU crates (release) and packages them into `out`; returns the .fmu paths.
pub fn package_all(out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let root = workspace_root();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let mut cmd = Command::new(&cargo);
    cmd.current_dir(&root).args(["build", "--release"]);
    for (pkg, _) in FMU_CRATES {
        cmd.args(["-p", pkg]);
    }
    let status = cmd
        .status()
        .with_context(|| format!("running `{cargo} build --release` for the FMU crates"))?;
    if !status.success() {
        bail!("`{cargo} build --release` of the FMU crates failed ({status})");
    }
    let release = target_dir(&cargo, &root)?.join("release");
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    FMU_CRATES
        .iter()
        .map(|(_, stem)| package_library(&release.join(format!("lib{stem}.so")), out))
        .collect()
}

/// The workspace root: where this crate's manifest is.
fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `CARGO_TARGET_DIR`, else `target_directory` of `cargo metadata`.
fn target_dir(cargo: &str, root: &Path) -> anyhow::Result<PathBuf> {
    if let Some(d) = std::env::var_os("CARGO_TARGET_DIR") {
        let d = PathBuf::from(d);
        return Ok(if d.is_absolute() { d } else { root.join(d) });
    }
    let out = Command::new(cargo)
        .current_dir(root)
        .args(["metadata", "--format-version", "1", "--no-deps"])
        .output()
        .context("running `cargo metadata`")?;
    if !out.status.success() {
        bail!(
            "`cargo metadata` failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).context("parsing `cargo metadata` output")?;
    let dir = v
        .get("target_directory")
        .and_then(|d| d.as_str())
        .context("`cargo metadata` has no target_directory")?;
    Ok(PathBuf::from(dir))
}

/// Reads a NUL-terminated static string that `symbol` of `lib` returns.
fn ask(lib: &libloading::Library, so: &Path, symbol: &str) -> anyhow::Result<Option<String>> {
    let name = format!("{symbol}\0");
    // SAFETY: the FMU crates export these symbols as `extern "C" fn() -> *const c_char`
    // returning NULL or a static NUL-terminated string (nsa_fmi2::export_fmu!).
    unsafe {
        let f = lib
            .get::<unsafe extern "C" fn() -> *const c_char>(name.as_bytes())
            .with_context(|| format!("{} does not export {symbol}", so.display()))?;
        let p = f();
        if p.is_null() {
            return Ok(None);
        }
        Ok(Some(CStr::from_ptr(p).to_string_lossy().into_owned()))
    }
}

/// Packages one built FMU library as `out/<modelIdentifier>.fmu`.
pub fn package_library(so: &Path, out: &Path) -> anyhow::Result<PathBuf> {
    if !so.exists() {
        bail!("{} does not exist (was the FMU crate built?)", so.display());
    }
    // SAFETY: loading our own FMU library; its initialisers are Rust statics only.
    let lib = unsafe { libloading::Library::new(so) }
        .with_context(|| format!("loading {}", so.display()))?;
    let xml = match ask(&lib, so, "nsa_fmu_model_description")? {
        Some(x) => x,
        None => {
            let why = ask(&lib, so, "nsa_fmu_table_error")?.unwrap_or_default();
            bail!("{}: the FMU's variable table is invalid: {why}", so.display());
        }
    };
    let html = ask(&lib, so, "nsa_fmu_documentation_html")?.unwrap_or_default();
    drop(lib);
    let md = nsa_fmi2::xml_read::parse_model_description(&xml)
        .with_context(|| format!("{}: its own modelDescription.xml", so.display()))?;
    let id = md
        .co_simulation
        .as_ref()
        .map(|c| c.model_identifier.clone())
        .with_context(|| format!("{}: no <CoSimulation> element", so.display()))?;
    let binary = std::fs::read(so).with_context(|| format!("reading {}", so.display()))?;
    let path = out.join(format!("{id}.fmu"));
    let file =
        std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let entries: [(String, &[u8], u32); 3] = [
        ("modelDescription.xml".into(), xml.as_bytes(), 0o644),
        (format!("binaries/linux64/{id}.so"), &binary, 0o755),
        ("documentation/index.html".into(), html.as_bytes(), 0o644),
    ];
    for (name, bytes, mode) in entries {
        zip.start_file(name.as_str(), opts.unix_permissions(mode))
            .with_context(|| format!("{}: adding {name}", path.display()))?;
        zip.write_all(bytes)
            .with_context(|| format!("{}: writing {name}", path.display()))?;
    }
    zip.finish()
        .with_context(|| format!("finishing {}", path.display()))?;
    Ok(path)
}
