//! Model files refuse values outside their range (so that no file makes a run loop for ever
//! or take unbounded memory), naming the file, the key and the allowed range: `ts`,
//! `duration` in an experiment file, `integrator.max_substep` in a plant file.

use nsa_experiment::{Experiment, ExperimentError};
use std::path::PathBuf;

fn model(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models")
        .join(name)
}

/// Writes the single-joint experiment and its plant file, each with one replacement, into a
/// fresh directory and loads it.
fn load_variant(
    exp_from: &str,
    exp_to: &str,
    plant_from: &str,
    plant_to: &str,
) -> (Result<Experiment, ExperimentError>, PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!(
        "nsa-exp-range-{}-{}",
        std::process::id(),
        exp_to.len() * 1000 + plant_to.len()
    ));
    std::fs::create_dir_all(&dir).expect("dir");
    let exp = std::fs::read_to_string(model("single-joint-sine.toml")).expect("read");
    let plant = std::fs::read_to_string(model("nsa-joint.toml")).expect("read");
    assert!(exp.contains(exp_from) && plant.contains(plant_from));
    let (e, p) = (dir.join("exp.toml"), dir.join("nsa-joint.toml"));
    std::fs::write(&e, exp.replacen(exp_from, exp_to, 1)).expect("write");
    std::fs::write(&p, plant.replacen(plant_from, plant_to, 1)).expect("write");
    let r = Experiment::load(&e);
    let _ = std::fs::remove_dir_all(&dir);
    (r, e, p)
}

#[test]
fn model_file_values_outside_their_range_are_refused_naming_file_key_and_range() {
    let cases = [
        ("ts = 0.001", "ts = 1e-12", "", "", "`ts`", "[1e-6, 1e0] s"),
        (
            "duration = 12.0",
            "duration = 1e12",
            "",
            "",
            "`duration`",
            "[1e-3, 1e5] s",
        ),
        (
            "",
            "",
            "max_substep = 2.5e-4",
            "max_substep = 1e-12",
            "`integrator.max_substep`",
            "[1e-6, inf) s",
        ),
    ];
    for (ef, et, pf, pt, key, range) in cases {
        let (r, exp, plant) = load_variant(ef, et, pf, pt);
        let t = match r {
            Ok(_) => panic!("{et}{pt}: accepted"),
            Err(e) => e.to_string(),
        };
        let file = if pf.is_empty() { exp } else { plant };
        assert!(
            t.contains(&file.display().to_string()) && t.contains(key) && t.contains(range),
            "{t}"
        );
    }
    // The committed values load.
    let (r, _, _) = load_variant("ts = 0.001", "ts = 0.001", "", "");
    r.expect("the committed experiment loads");
}
