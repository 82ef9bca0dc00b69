//! Sources (time-varying inputs) on real FMU binaries (the C fixture of nsa-fmi2): evaluated at
//! t_k = t0 + k·h and set before the connections are propagated, held over the step; checked
//! like connections; refused by the SSP export.

use nsa_fmi2_testing::fixture::LinearFmu;
use nsa_master::check::CheckError;
use nsa_master::system::Signal;
use nsa_master::{run_file, MasterError, RunOptions};
use std::path::{Path, PathBuf};

struct Env {
    dir: tempfile::TempDir,
}

impl Env {
    fn new() -> Self {
        let env = Self {
            dir: tempfile::tempdir().expect("tempdir"),
        };
        for spec in [LinearFmu::integrator("I"), LinearFmu::gain("G", 2.0)] {
            spec.build_in(env.dir.path());
        }
        env
    }
    fn system(&self, name: &str, text: &str) -> PathBuf {
        let p = self.dir.path().join(name);
        std::fs::write(&p, text).expect("write system");
        p
    }
    fn run(&self, sys: &Path) -> Result<nsa_master::RunResult, MasterError> {
        let opts = RunOptions {
            keep_traces: true,
            unpack_in: Some(self.dir.path().to_path_buf()),
            ..Default::default()
        };
        run_file(sys, &opts, &mut |_| {})
    }
}

const SINE: &str = r#"{ to = "a.u", kind = "sine", amplitude = 1.5, frequency_hz = 2.0, phase = 0.3, offset = 0.25 }"#;
const TABLE: &str =
    r#"{ to = "g.u", kind = "table", time = [0.0, 0.1, 0.25], value = [1.0, -1.0, 0.5] }"#;

fn two_chains(alg: &str, h: f64, stop: f64) -> String {
    format!(
        r#"connections = ["g.y -> b.u"]
sources = [
  {SINE},
  {TABLE},
]
[instances.a]
fmu = "I.fmu"
[instances.g]
fmu = "G.fmu"
[instances.b]
fmu = "I.fmu"
[simulation]
stop = {stop:?}
step = {h:?}
algorithm = "{alg}"
record = ["a.u", "a.y", "g.u", "g.y", "b.y"]
"#
    )
}

#[test]
fn sources_drive_inputs_at_every_communication_point() {
    let env = Env::new();
    let (h, n) = (0.01, 40);
    let sine = Signal::Sine {
        amplitude: 1.5,
        frequency_hz: 2.0,
        phase: 0.3,
        offset: 0.25,
    };
    let table = Signal::Table {
        time: vec![0.0, 0.1, 0.25],
        value: vec![1.0, -1.0, 0.5],
    };
    for alg in ["jacobi", "gauss-seidel"] {
        let sys = env.system(&format!("s-{alg}.toml"), &two_chains(alg, h, h * n as f64));
        let r = env.run(&sys).expect("run");
        assert!(
            !r.warnings.iter().any(|w| w.contains("not connected")),
            "a driven input is not 'unconnected': {:?}",
            r.warnings
        );
        let col = |c: &str| r.traces.column(c).expect(c).to_vec();
        let (au, ay, gu, gy, by) = (col("a.u"), col("a.y"), col("g.u"), col("g.y"), col("b.y"));
        assert_eq!(au.len(), n + 1);
        // Monolithic recurrence: explicit Euler of the held input of t_k = k h.
        let (mut xa, mut xb) = (0.0f64, 0.0f64);
        for k in 0..=n {
            let t = k as f64 * h;
            assert_eq!(r.traces.time[k], t, "{alg}: time {k}");
            // The input at t_k is the signal at t_k, bitwise (same formula, same t_k).
            assert_eq!(au[k].to_bits(), sine.eval(t).to_bits(), "{alg}: a.u[{k}]");
            assert_eq!(gu[k].to_bits(), table.eval(t).to_bits(), "{alg}: g.u[{k}]");
            // Sources are set before the propagation: g's feedthrough output is of the same t_k.
            assert_eq!(gy[k], 2.0 * table.eval(t), "{alg}: g.y[{k}]");
            for (what, got, want) in [("a.y", ay[k], xa), ("b.y", by[k], xb)] {
                assert!(
                    (got - want).abs() <= 1e-12 * want.abs().max(1e-3),
                    "{alg}: {what}[{k}] = {got}, recurrence {want}"
                );
            }
            xa += h * sine.eval(t);
            xb += h * 2.0 * table.eval(t);
        }
        // The table was crossed: both slopes and the hold after the last point were used.
        assert!(gu.iter().any(|&v| v < -0.9) && gu[n] == 0.5, "{gu:?}");
    }
}

#[test]
fn adaptive_step_sets_sources_at_its_own_points() {
    let env = Env::new();
    let sys = env.system(
        "adaptive.toml",
        r#"sources = [{ to = "a.u", kind = "step", time = 0.5, before = 0.0, after = 1.0 }]
[instances.a]
fmu = "I.fmu"
[simulation]
stop = 1.0
step = 0.01
algorithm = "adaptive"
record = ["a.u", "a.y"]
"#,
    );
    let r = env.run(&sys).expect("run");
    assert_eq!(r.algorithm, nsa_master::Algorithm::Adaptive);
    assert_eq!(r.stats.end_time, 1.0);
    let y = r.final_values["a.y"];
    // ∫ step = 0.5; the switch lands within one step of 0.5.
    assert!((y - 0.5).abs() <= 0.0101, "{y}");
    for (t, u) in r
        .traces
        .time
        .iter()
        .zip(r.traces.column("a.u").expect("a.u"))
    {
        assert_eq!(u, if *t < 0.5 { 0.0 } else { 1.0 }, "u at {t}");
    }
}

fn expect_check(env: &Env, name: &str, text: &str) -> CheckError {
    let sys = env.system(name, text);
    match env.run(&sys) {
        Err(MasterError::Check(e)) => *e,
        other => panic!("{name}: expected a check error, got {other:?}"),
    }
}

#[test]
fn bad_sources_are_rejected_before_running() {
    let env = Env::new();
    let tail = "[instances.a]\nfmu = \"I.fmu\"\n[instances.g]\nfmu = \"G.fmu\"\n[simulation]\nstop = 1.0\nstep = 0.1\n";
    let with = |conn: &str, src: &str| format!("connections = [{conn}]\nsources = [{src}]\n{tail}");
    let c = r#"{ kind = "constant", value = 1.0, to = "#;

    let e = expect_check(&env, "v.toml", &with("", &format!(r#"{c}"a.nope" }}"#)));
    assert!(
        matches!(&e, CheckError::UnknownVariable { instance, variable, .. } if instance == "a" && variable == "nope"),
        "{e}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("v.toml") && msg.contains("source 1 (constant)"),
        "{msg}"
    );

    let e = expect_check(&env, "o.toml", &with("", &format!(r#"{c}"a.y" }}"#)));
    assert!(
        matches!(&e, CheckError::Causality { variable, found: "output", .. } if variable == "y"),
        "{e}"
    );
    let e = expect_check(&env, "p.toml", &with("", &format!(r#"{c}"a.x0" }}"#)));
    assert!(
        matches!(
            &e,
            CheckError::Causality {
                found: "parameter",
                ..
            }
        ),
        "{e}"
    );

    let e = expect_check(
        &env,
        "cs.toml",
        &with(r#""a.y -> g.u""#, &format!(r#"{c}"g.u" }}"#)),
    );
    assert!(
        matches!(&e, CheckError::MultipleSources { instance, variable, first, .. }
            if instance == "g" && variable == "u" && first == "connection from a.y"),
        "{e}"
    );
    let e = expect_check(
        &env,
        "ss.toml",
        &with("", &format!(r#"{c}"g.u" }}, {c}"g.u" }}"#)),
    );
    assert!(
        matches!(&e, CheckError::MultipleSources { first, second, .. }
            if first == "source 1 (constant)" && second == "source 2 (constant)"),
        "{e}"
    );

    let e = expect_check(
        &env,
        "tb.toml",
        &with(
            "",
            r#"{ to = "a.u", kind = "table", time = [0.0, 2.0, 1.0], value = [0.0, 1.0, 2.0] }"#,
        ),
    );
    assert!(
        matches!(&e, CheckError::Source { index: 1, kind: "table", instance, variable, .. }
            if instance == "a" && variable == "u"),
        "{e}"
    );
    assert!(e.to_string().contains("strictly increasing"), "{e}");
    let e = expect_check(
        &env,
        "nan.toml",
        &with("", r#"{ to = "a.u", kind = "constant", value = nan }"#),
    );
    assert!(matches!(&e, CheckError::Source { .. }), "{e}");
}

#[test]
fn a_source_drives_real_inputs_only() {
    // Only the model description is read by the check: an FMU with a Boolean input and no
    // binary suffices.
    let env = Env::new();
    let xml = LinearFmu::integrator("B").model_description().replace(
        r#"name="flag" valueReference="0" causality="parameter" variability="tunable" initial="exact""#,
        r#"name="flag" valueReference="0" causality="input" variability="discrete""#,
    );
    assert!(xml.contains(r#"name="flag" valueReference="0" causality="input""#));
    nsa_fmi2_testing::fixture::write_fmu(
        &env.dir.path().join("B.fmu"),
        &[("modelDescription.xml", xml.into_bytes())],
    )
    .expect("zip");
    let e = expect_check(
        &env,
        "bool.toml",
        "sources = [{ to = \"b.flag\", kind = \"step\", time = 0.5, before = 0.0, after = 1.0 }]\n[instances.b]\nfmu = \"B.fmu\"\n[simulation]\nstop = 1.0\nstep = 0.1\n",
    );
    assert!(
        matches!(&e, CheckError::Source { index: 1, kind: "step", instance, variable, .. }
            if instance == "b" && variable == "flag"),
        "{e}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("bool.toml") && msg.contains("Boolean"),
        "{msg}"
    );
}

#[test]
fn ssp_export_refuses_sources_naming_them() {
    let env = Env::new();
    let sys = env.system("s.toml", &two_chains("jacobi", 0.01, 0.1));
    let spec = nsa_master::SystemSpec::load(&sys).expect("load");
    let out = env.dir.path().join("s.ssp");
    let e = nsa_master::ssp::export_ssp(&spec, &out).expect_err("exported");
    let msg = e.to_string();
    assert!(msg.contains("source 'a.u' (sine) and 1 more"), "{msg}");
    assert!(msg.contains("SSD 1.0"), "{msg}");
    assert!(!out.exists(), "no archive is written");
}
