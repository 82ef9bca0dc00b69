//! The master imports FMI 3.0 archives: the single-joint TSM system on the FMI 3.0 FMUs
//! (`nsa-cosim fmu --fmi-version both`, DIR/fmi3/), and on a mixed pair (FMI 3.0 controller,
//! FMI 2.0 plant), writes byte for byte the CSV of the FMI 2.0 pair, with Jacobi, Gauss–Seidel
//! and the adaptive algorithm (which rolls back through fmi3GetFMUState/SetFMUState). The FMI
//! 3.0 archives carry only `binaries/x86_64-linux/`, so nothing of FMI 2.0 is called for them.
//! The two experiments as committed (single joint and robot circle, 12 s, Jacobi) give the FMI
//! 2.0 pair's CSV byte for byte on the FMI 3.0 pair as well.

use std::path::{Path, PathBuf};
use std::process::Command;

fn cli() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nsa-cosim"))
}

fn run_ok(cmd: &mut Command, what: &str) {
    let out = cmd.output().unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(
        out.status.success(),
        "{what} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The system file of models/single-joint-tsm.system.toml with the controller and plant
/// archives taken from `controller` and `plant`.
fn system(dir: &Path, name: &str, controller: &Path, plant: &Path) -> PathBuf {
    system_of("single-joint-tsm", dir, name, controller, plant)
}

/// The system file models/`model`.system.toml with the controller and plant archives taken
/// from `controller` and `plant`.
fn system_of(model: &str, dir: &Path, name: &str, controller: &Path, plant: &Path) -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join(format!("models/{model}.system.toml")))
        .expect("read the system file");
    let text = text
        .replace(
            "\"../target/fmu/NsaController.fmu\"",
            &format!("{:?}", controller.display().to_string()),
        )
        .replace(
            "\"../target/fmu/NsaRobot.fmu\"",
            &format!("{:?}", plant.display().to_string()),
        );
    assert!(
        !text.contains("target/fmu/"),
        "the FMU paths were not replaced"
    );
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write the system file");
    path
}

/// `nsa-cosim fmu --fmi-version both` into `dir/fmu`: the FMI 2.0 controller and plant, then
/// the FMI 3.0 ones.
fn package_both(dir: &Path) -> [PathBuf; 4] {
    let fmus = dir.join("fmu");
    run_ok(
        cli()
            .args(["fmu", "--fmi-version", "both", "--out"])
            .arg(&fmus),
        "nsa-cosim fmu",
    );
    [
        fmus.join("NsaController.fmu"),
        fmus.join("NsaRobot.fmu"),
        fmus.join("fmi3/NsaController.fmu"),
        fmus.join("fmi3/NsaRobot.fmu"),
    ]
}

#[test]
fn fmi3_and_mixed_pairs_write_the_fmi2_csv_bitwise() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let [c2, p2, c3, p3] = package_both(tmp.path());
    let md = |p: &Path| {
        let f = std::fs::File::open(p).expect("open the FMU");
        let mut z = zip::ZipArchive::new(f).expect("zip");
        let names: Vec<String> = (0..z.len())
            .map(|i| {
                z.by_index(i)
                    .expect("entry")
                    .name()
                    .expect("entry name")
                    .to_string()
            })
            .collect();
        let mut s = String::new();
        std::io::Read::read_to_string(&mut z.by_name("modelDescription.xml").expect("md"), &mut s)
            .expect("read md");
        (names, s)
    };
    for p in [&c3, &p3] {
        let (names, xml) = md(p);
        assert!(xml.contains("fmiVersion=\"3.0\""), "{}", p.display());
        assert!(
            !names.iter().any(|n| n.starts_with("binaries/linux64/")),
            "{}: an FMI 3.0 archive with an FMI 2.0 binary folder: {names:?}",
            p.display()
        );
    }
    let systems = [
        ("fmi2", system(tmp.path(), "s2.toml", &c2, &p2)),
        ("fmi3", system(tmp.path(), "s3.toml", &c3, &p3)),
        ("mixed", system(tmp.path(), "sm.toml", &c3, &p2)),
    ];
    for algorithm in ["jacobi", "gauss-seidel", "adaptive"] {
        let csv: Vec<(&str, Vec<u8>)> = systems
            .iter()
            .map(|(name, sys)| {
                let out = tmp.path().join(format!("{name}-{algorithm}.csv"));
                run_ok(
                    cli()
                        .arg("cosim")
                        .arg(sys)
                        .args(["--algorithm", algorithm, "--stop", "2", "--out"])
                        .arg(&out),
                    &format!("cosim {name} {algorithm}"),
                );
                (*name, std::fs::read(&out).expect("read the CSV"))
            })
            .collect();
        assert!(
            csv[0].1.iter().filter(|&&b| b == b'\n').count() > 100,
            "{algorithm}: too short a CSV"
        );
        for (name, bytes) in &csv[1..] {
            assert!(
                *bytes == csv[0].1,
                "{algorithm}: the {name} CSV differs from the FMI 2.0 one"
            );
        }
    }
}

#[test]
fn both_experiments_over_12_s_on_the_fmi3_pair_write_the_fmi2_csv_bitwise() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let [c2, p2, c3, p3] = package_both(tmp.path());
    for model in ["single-joint-tsm", "robot-circle-tsm"] {
        let csv: Vec<Vec<u8>> = [("2", &c2, &p2), ("3", &c3, &p3)]
            .iter()
            .map(|(v, c, p)| {
                let sys = system_of(model, tmp.path(), &format!("{model}-{v}.toml"), c, p);
                let out = tmp.path().join(format!("{model}-{v}.csv"));
                run_ok(
                    cli().arg("cosim").arg(&sys).arg("--out").arg(&out),
                    &format!("cosim {model} FMI {v}"),
                );
                std::fs::read(&out).expect("read the CSV")
            })
            .collect();
        let rows = csv[0].iter().filter(|&&b| b == b'\n').count();
        // 12 s every 10 ms, the header and t = 0.
        assert_eq!(rows, 1202, "{model}: the FMI 2.0 CSV has {rows} lines");
        assert!(
            csv[1] == csv[0],
            "{model}: the FMI 3.0 pair's CSV differs from the FMI 2.0 pair's"
        );
    }
}
