//! Small C FMUs for tests and benchmarks: `csrc/test_fmu.c`, a scalar linear block
//! `dx/dt = a x + b u, y = c x + d u`, compiled with the system C compiler (`$CC` or `cc`) and
//! zipped with a generated `modelDescription.xml`. Not used by the importer itself.

use std::io::Write;
use std::path::Path;
use std::process::Command;

/// The C source of the fixture FMU.
pub const TEST_FMU_C: &str = include_str!("../csrc/test_fmu.c");

/// What to build.
#[derive(Debug, Clone)]
pub struct LinearFmu {
    pub model_identifier: String,
    pub guid: String,
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub d: f64,
    pub x0: f64,
    /// Declares canGetAndSetFMUstate / canSerializeFMUstate (the binary always supports both).
    pub can_get_and_set_state: bool,
    /// Declares canHandleVariableCommunicationStepSize.
    pub variable_step: bool,
    /// Compiles without `fmi2CancelStep` (for the missing-symbol test).
    pub omit_cancel_step: bool,
    /// Unit of u and y (none if `None`).
    pub unit: Option<String>,
    /// Every successful `fmi2DoStep` returns fmi2Warning (with a logged message).
    pub warn_every_step: bool,
}

impl LinearFmu {
    /// An integrator `y = x, dx/dt = u` (no direct feedthrough).
    pub fn integrator(id: &str) -> Self {
        Self {
            model_identifier: id.to_string(),
            guid: format!("{{{id}-0001}}"),
            a: 0.0,
            b: 1.0,
            c: 1.0,
            d: 0.0,
            x0: 0.0,
            can_get_and_set_state: true,
            variable_step: true,
            omit_cancel_step: false,
            unit: None,
            warn_every_step: false,
        }
    }

    /// A gain `y = d u` (direct feedthrough, no state).
    pub fn gain(id: &str, d: f64) -> Self {
        Self {
            a: 0.0,
            b: 0.0,
            c: 0.0,
            d,
            ..Self::integrator(id)
        }
    }

    /// The `modelDescription.xml` of this block.
    pub fn model_description(&self) -> String {
        let id = &self.model_identifier;
        let unit = self
            .unit
            .as_ref()
            .map(|u| format!(r#" unit="{u}""#))
            .unwrap_or_default();
        let units = self
            .unit
            .as_ref()
            .map(|u| format!("  <UnitDefinitions><Unit name=\"{u}\"/></UnitDefinitions>\n"))
            .unwrap_or_default();
        let st = self.can_get_and_set_state;
        let deps = if self.d != 0.0 { "1" } else { "" };
        format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{id}" guid="{guid}" generationTool="nsa-fmi2 fixture" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{id}" canHandleVariableCommunicationStepSize="{vs}" canGetAndSetFMUstate="{st}" canSerializeFMUstate="{st}" canBeInstantiatedOnlyOncePerProcess="false"/>
{units}  <LogCategories><Category name="logAll"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <VendorAnnotations><Tool name="nsa"><fixture kind="linear"/></Tool></VendorAnnotations>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"{unit}/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real{unit}/></ScalarVariable>
    <ScalarVariable name="a" valueReference="2" causality="parameter" variability="fixed" initial="exact"><Real start="{a:?}"/></ScalarVariable>
    <ScalarVariable name="b" valueReference="3" causality="parameter" variability="fixed" initial="exact"><Real start="{b:?}"/></ScalarVariable>
    <ScalarVariable name="c" valueReference="4" causality="parameter" variability="fixed" initial="exact"><Real start="{c:?}"/></ScalarVariable>
    <ScalarVariable name="d" valueReference="5" causality="parameter" variability="fixed" initial="exact"><Real start="{d:?}"/></ScalarVariable>
    <ScalarVariable name="x0" valueReference="6" causality="parameter" variability="fixed" initial="exact"><Real start="{x0:?}"/></ScalarVariable>
    <ScalarVariable name="discard_after" valueReference="7" causality="parameter" variability="fixed" initial="exact"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="8" causality="local" variability="continuous" initial="calculated"><Real/><Annotations><Tool name="nsa"><state/></Tool></Annotations></ScalarVariable>
    <ScalarVariable name="steps" valueReference="0" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="flag" valueReference="0" causality="parameter" variability="tunable" initial="exact"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="0" causality="parameter" variability="tunable" initial="exact"><String start="none"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="{deps}"/>
      <Unknown index="10" dependencies=""/>
    </Outputs>
    <InitialUnknowns/>
  </ModelStructure>
</fmiModelDescription>
"#,
            guid = self.guid,
            vs = self.variable_step,
            a = self.a,
            b = self.b,
            c = self.c,
            d = self.d,
            x0 = self.x0,
        )
    }

    /// Compiles the binary into `dir` and writes the FMU to `dir/<modelIdentifier>.fmu`,
    /// returning its path; panics naming the fixture if that fails (for tests).
    pub fn build_in(&self, dir: &Path) -> std::path::PathBuf {
        let out = dir.join(format!("{}.fmu", self.model_identifier));
        self.build(dir, &out)
            .unwrap_or_else(|e| panic!("building fixture FMU {}: {e}", self.model_identifier));
        out
    }

    /// Compiles the binary into `work` and writes the FMU to `out`.
    pub fn build(&self, work: &Path, out: &Path) -> Result<(), String> {
        let so = work.join(format!("{}.so", self.model_identifier));
        compile_defines(
            work,
            &self.guid,
            self.omit_cancel_step,
            &[self.a, self.b, self.c, self.d, self.x0],
            &so,
            if self.warn_every_step {
                &["-DWARN_EVERY_STEP"]
            } else {
                &[]
            },
        )?;
        let binary = std::fs::read(&so).map_err(|e| format!("{}: {e}", so.display()))?;
        write_fmu(
            out,
            &[
                (
                    "modelDescription.xml",
                    self.model_description().into_bytes(),
                ),
                (
                    &format!(
                        "binaries/{}/{}.so",
                        nsa_fmi2::import::platform_dir(),
                        self.model_identifier
                    ),
                    binary,
                ),
            ],
        )
    }
}

/// Compiles `test_fmu.c` into the shared library `so` with the default start values.
pub fn compile(work: &Path, guid: &str, omit_cancel_step: bool, so: &Path) -> Result<(), String> {
    compile_with(work, guid, omit_cancel_step, &[0.0, 1.0, 1.0, 0.0, 0.0], so)
}

/// Compiles `test_fmu.c` with the start values `[a, b, c, d, x0]`.
pub fn compile_with(
    work: &Path,
    guid: &str,
    omit_cancel_step: bool,
    starts: &[f64; 5],
    so: &Path,
) -> Result<(), String> {
    compile_defines(work, guid, omit_cancel_step, starts, so, &[])
}

fn compile_defines(
    work: &Path,
    guid: &str,
    omit_cancel_step: bool,
    starts: &[f64; 5],
    so: &Path,
    defines: &[&str],
) -> Result<(), String> {
    let src = work.join("test_fmu.c");
    std::fs::write(&src, TEST_FMU_C).map_err(|e| format!("{}: {e}", src.display()))?;
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".to_string());
    let mut cmd = Command::new(&cc);
    cmd.args(["-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-o"])
        .arg(so)
        .arg(&src)
        .arg(format!("-DFMU_GUID=\"{guid}\""));
    for (name, v) in ["P_A", "P_B", "P_C", "P_D", "P_X0"].iter().zip(starts) {
        cmd.arg(format!("-D{name}=({v:?})"));
    }
    if omit_cancel_step {
        cmd.arg("-DOMIT_CANCEL_STEP");
    }
    cmd.args(defines);
    cmd.arg("-lm");
    let out = cmd.output().map_err(|e| format!("cannot run {cc}: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "{cc} failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(())
}

/// Writes a zip with the given entries (name, bytes).
pub fn write_fmu(out: &Path, entries: &[(&str, Vec<u8>)]) -> Result<(), String> {
    let f = std::fs::File::create(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut z = zip::ZipWriter::new(f);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    for (name, bytes) in entries {
        z.start_file(*name, opts).map_err(|e| e.to_string())?;
        z.write_all(bytes).map_err(|e| e.to_string())?;
    }
    z.finish().map_err(|e| e.to_string())?;
    Ok(())
}
