//! `nsa-cosim campaign`: through the packaged FMUs (instances reused across cases) the results
//! are bitwise the monolithic ones, for the rig and the robot, with every kind of factor; the
//! `--out` files; a bad spec is refused with the file, the key and the range.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn cli() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nsa-cosim"))
}

fn spec(dir: &Path, name: &str, experiment: &str, controllers: &str, factors: &str) -> PathBuf {
    let p = dir.join(name);
    let exp = root().join("models").join(experiment);
    std::fs::write(
        &p,
        format!(
            "experiment = {:?}\ncontrollers = {controllers}\ncases = 2\nseed = 3\n[factors]\n{factors}",
            exp.display().to_string()
        ),
    )
    .unwrap();
    p
}

fn campaign_json(spec: &Path, extra: &[&str]) -> serde_json::Value {
    let out = cli()
        .arg("campaign")
        .arg(spec)
        .arg("--json")
        .args(extra)
        .output()
        .expect("run nsa-cosim campaign");
    assert!(
        out.status.success(),
        "campaign {extra:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

#[test]
fn through_the_fmus_the_results_are_bitwise_the_monolithic_ones() {
    let dir = tempfile::tempdir().unwrap();
    let fmus = dir.path().join("fmu");
    let out = cli()
        .args(["fmu", "--out"])
        .arg(&fmus)
        .output()
        .expect("run nsa-cosim fmu");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rig = spec(
        dir.path(),
        "rig.toml",
        "single-joint-sine.toml",
        r#"["tsm", "pd-cascade"]"#,
        "link_inertia = [0.7, 1.5]\nfriction = [0.5, 3.0]\nhysteresis = [1.0, 2.0]\nencoder_noise = [1.0, 5.0]\nlink_damping = 2.0\nspring_stiffness = 0.9\nmotor_inertia = 1.1\ndisturbance_amplitude = [0.0, 0.4]\ndisturbance_frequency_hz = 2.0\ninitial_offset = { values = [0.05] }\nfirst_sample_fault = { values = [false, true] }\n",
    );
    let robot = spec(
        dir.path(),
        "robot.toml",
        "robot-circle.toml",
        r#"["tsm", "pd-cascade"]"#,
        "payload = [1.0, 3.0]\nlink_inertia = [0.9, 1.2]\nfriction = 2.0\ndisturbance_amplitude = 0.2\ndisturbance_frequency_hz = 1.0\nfirst_sample_fault = { values = [true] }\n",
    );
    plant_refuses_a_payload_on_the_rig(&fmus.join("NsaRobot.fmu"));
    let fmu_dir = fmus.to_str().unwrap();
    for s in [&rig, &robot] {
        // Two threads through the FMUs: each worker reuses its instances for several cases.
        let a = campaign_json(
            s,
            &["--through", "fmu", "--fmus", fmu_dir, "--threads", "2"],
        );
        let b = campaign_json(s, &["--through", "monolithic", "--threads", "1"]);
        assert_eq!(a["spec"]["through"], "fmu");
        assert_eq!(b["spec"]["through"], "monolithic");
        let (ra, rb) = (
            a["results"].as_array().unwrap(),
            b["results"].as_array().unwrap(),
        );
        assert_eq!(ra.len(), 4, "2 cases x 2 controllers");
        assert_eq!(ra, rb, "{}: FMU and monolithic results differ", s.display());
        assert_eq!(a["summary"], b["summary"]);
        // The factors changed the runs (no two cases alike).
        assert_ne!(ra[0]["rms_error"], ra[2]["rms_error"]);
    }
}

#[test]
fn out_dir_gets_results_summary_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let s = spec(
        dir.path(),
        "rig.toml",
        "single-joint-sine.toml",
        r#"["tsm", "pd-cascade"]"#,
        "link_inertia = [0.7, 1.5]\nfriction = [0.5, 3.0]\n",
    );
    let out = dir.path().join("out");
    let doc = campaign_json(
        &s,
        &[
            "--through",
            "monolithic",
            "--out",
            out.to_str().unwrap(),
            "--cases",
            "3",
        ],
    );
    assert_eq!(doc["cases"], 3);
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 3 * 2,
        "header + one row per case and controller"
    );
    assert!(csv.lines().next().unwrap().contains("torque_hf_rms_1"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["summary"], doc["summary"]);
    assert!(summary["findings"]
        .as_array()
        .is_some_and(|f| !f.is_empty()));
    for png in [
        "cdf_max_abs_error.png",
        "robustness_map.png",
        "worst_cases.png",
        "s_vs_bound.png",
    ] {
        let p = out.join("plots").join(png);
        assert!(
            std::fs::metadata(&p)
                .map(|m| m.len() > 1000)
                .unwrap_or(false),
            "{}",
            p.display()
        );
    }
}

#[test]
fn a_bad_spec_is_refused_naming_file_key_and_range() {
    let dir = tempfile::tempdir().unwrap();
    let s = spec(
        dir.path(),
        "bad.toml",
        "single-joint-sine.toml",
        r#"["tsm"]"#,
        "friction = [0.5, 30.0]\n",
    );
    let out = cli().arg("campaign").arg(&s).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("factors.friction") && err.contains("[0.1, 10]"),
        "{err}"
    );
}

/// The plant FMU's `mismatch_payload` applies to the robot's tool: on the rig
/// (configuration 0) anything but 1 is refused at initialisation, naming the variable.
fn plant_refuses_a_payload_on_the_rig(fmu: &Path) {
    use nsa_fmi2::import::{Fmu, InstanceOptions};
    let f = Fmu::open(fmu).expect("open NsaRobot.fmu");
    let vr = |name: &str| {
        f.description()
            .model_variables
            .iter()
            .find(|v| v.name == name)
            .unwrap_or_else(|| panic!("no {name}"))
            .value_reference
    };
    for (payload, ok) in [(1.0, true), (2.0, false)] {
        let opts = InstanceOptions {
            logging_on: true,
            ..Default::default()
        };
        let inst = f.instantiate("plant", &opts).unwrap();
        inst.set_integer(&[vr("configuration")], &[0]).unwrap();
        inst.set_real(&[vr("mismatch_payload")], &[payload])
            .unwrap();
        inst.setup_experiment(None, 0.0, Some(1.0)).unwrap();
        inst.enter_initialization_mode().unwrap();
        let r = inst.exit_initialization_mode();
        assert_eq!(r.is_ok(), ok, "payload {payload}: {r:?}");
        if !ok {
            let log: String = inst.log().iter().map(|m| m.message.clone()).collect();
            let err = format!("{} {log}", r.unwrap_err());
            assert!(err.contains("mismatch_payload = 2"), "{err}");
        }
    }
}
