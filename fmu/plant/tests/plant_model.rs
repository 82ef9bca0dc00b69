//! The plant FMU's model at the Rust level (no C boundary; the FMI functions are tested in
//! fmu/controller/tests): the step response of the single-joint rig, a state written with
//! `write_state` and read back into a fresh model continuing bitwise as the original, and
//! parameter validation naming the FMU variable, and the book's page of the variables.
//! Variables are reached by their FMU names through the model's own variable table.

use nsa_fmi2::export::table::Accessor;
use nsa_fmi2::export::{build_table, CoSimModel, StateReader, StateWriter, VariableTable};
use nsa_plant_fmu::{RobotFmu, CONFIG_ROBOT, CONFIG_SINGLE_JOINT};

type Table = VariableTable<RobotFmu>;

fn table() -> Table {
    build_table::<RobotFmu>().expect("the plant's variable table")
}

fn set_real(t: &Table, m: &mut RobotFmu, name: &str, v: f64) -> Result<(), String> {
    let var = t
        .by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"));
    match &var.accessor {
        Accessor::Real { set: Some(set), .. } => set(m, v),
        _ => panic!("{name} is not a settable Real"),
    }
}

fn set_integer(t: &Table, m: &mut RobotFmu, name: &str, v: i32) -> Result<(), String> {
    let var = t
        .by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"));
    match &var.accessor {
        Accessor::Integer { set: Some(set), .. } => set(m, v),
        _ => panic!("{name} is not a settable Integer"),
    }
}

fn get_real(t: &Table, m: &mut RobotFmu, name: &str) -> f64 {
    m.calculate_values().expect("outputs");
    match &t
        .by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .accessor
    {
        Accessor::Real { get, .. } => get(m),
        _ => panic!("{name} is not a Real"),
    }
}

/// The single-joint rig, initialised at t = 0.
fn rig(t: &Table) -> RobotFmu {
    let mut m = RobotFmu::default();
    set_integer(t, &mut m, "configuration", CONFIG_SINGLE_JOINT).unwrap();
    m.enter_initialization(0.0).unwrap();
    m.exit_initialization().unwrap();
    m
}

/// Steps `n` communication steps of 1 ms from `t0`.
fn steps(m: &mut RobotFmu, t0: f64, n: usize) {
    for k in 0..n {
        m.do_step(t0 + k as f64 * 1e-3, 1e-3).expect("do_step");
    }
}

const OUTPUTS: [&str; 6] = [
    "q_l[1]", "qd_l[1]", "q_m[1]", "qd_m[1]", "phi[1]", "tau_k[1]",
];

#[test]
fn rig_at_rest_stays_at_rest_without_torque() {
    let t = table();
    let mut m = rig(&t);
    steps(&mut m, 0.0, 500);
    for name in OUTPUTS {
        let v = get_real(&t, &mut m, name);
        assert!(v.abs() < 1e-9, "{name} = {v} after 0.5 s without torque");
    }
}

#[test]
fn constant_motor_torque_turns_the_link_its_way() {
    let t = table();
    let mut m = rig(&t);
    set_real(&t, &mut m, "tau_m[1]", 0.05).unwrap();
    let mut last = get_real(&t, &mut m, "q_l[1]");
    for k in 0..20 {
        steps(&mut m, k as f64 * 0.1, 100);
        let q = get_real(&t, &mut m, "q_l[1]");
        assert!(
            q > last,
            "q_l[1] = {q} did not increase past {last} by t = {}",
            (k + 1) as f64 * 0.1
        );
        last = q;
    }
    // The README's FMPy snippet: 2 s of 0.05 N·m from rest (FMPy's default step 1 ms).
    assert_eq!(format!("{last:.4}"), "29.8782");
    assert_eq!(format!("{:.4}", get_real(&t, &mut m, "tau_k[1]")), "1.5490");
    // The opposite torque mirrors the response exactly (the rig is symmetric).
    let mut n = rig(&t);
    set_real(&t, &mut n, "tau_m[1]", -0.05).unwrap();
    steps(&mut n, 0.0, 2000);
    assert_eq!(get_real(&t, &mut n, "q_l[1]"), -last);
}

#[test]
fn state_round_trip_continues_bitwise() {
    let t = table();
    for (configuration, integrator) in [
        (CONFIG_SINGLE_JOINT, 0),
        (CONFIG_ROBOT, 0),
        (CONFIG_SINGLE_JOINT, 1),
        (CONFIG_ROBOT, 1),
    ] {
        let mut m = RobotFmu::default();
        set_integer(&t, &mut m, "configuration", configuration).unwrap();
        set_integer(&t, &mut m, "integrator", integrator).unwrap();
        m.enter_initialization(0.0).unwrap();
        m.exit_initialization().unwrap();
        set_real(&t, &mut m, "tau_m[1]", 0.03).unwrap();
        steps(&mut m, 0.0, 100);
        let mut w = StateWriter::new();
        m.write_state(&mut w);
        let bytes = w.into_bytes();
        steps(&mut m, 0.1, 100);

        let mut r = RobotFmu::default();
        r.read_state(&mut StateReader::new(&bytes))
            .expect("read_state");
        steps(&mut r, 0.1, 100);
        for name in OUTPUTS {
            let (a, b) = (get_real(&t, &mut m, name), get_real(&t, &mut r, name));
            assert_eq!(
                a.to_bits(),
                b.to_bits(),
                "configuration {configuration}, integrator {integrator}: {name}"
            );
        }

        // A truncated state is an error, not a panic, and leaves nothing half-read running.
        let mut bad = RobotFmu::default();
        let cut = &bytes[..bytes.len() - 3];
        assert!(bad.read_state(&mut StateReader::new(cut)).is_err());
    }
}

#[test]
fn invalid_parameters_are_errors_naming_the_variable() {
    let t = table();
    let mut m = RobotFmu::default();
    let e = set_real(&t, &mut m, "max_substep", 0.0).unwrap_err();
    assert!(e.contains("max_substep"), "{e}");
    let e = set_real(&t, &mut m, "max_substep", f64::NAN).unwrap_err();
    assert!(e.contains("max_substep"), "{e}");

    // The configuration's bounds are declared for the layer's fmi2SetInteger check.
    let c = t.by_name("configuration").unwrap();
    assert_eq!((c.min, c.max), (Some(0.0), Some(1.0)));

    // A payload factor on the rig, which has no tool: refused at initialization.
    let mut m = RobotFmu::default();
    set_integer(&t, &mut m, "configuration", CONFIG_SINGLE_JOINT).unwrap();
    set_real(&t, &mut m, "mismatch_payload", 2.0).unwrap();
    m.enter_initialization(0.0).unwrap();
    let e = m.exit_initialization().unwrap_err().to_string();
    assert!(e.contains("mismatch_payload"), "{e}");

    // A non-physical inertia is refused before the plant runs.
    let mut m = RobotFmu::default();
    set_integer(&t, &mut m, "configuration", CONFIG_SINGLE_JOINT).unwrap();
    match set_real(&t, &mut m, "link_inertia", -1.0) {
        Err(e) => assert!(e.contains("link_inertia"), "{e}"),
        Ok(()) => {
            m.enter_initialization(0.0).unwrap();
            let e = m.exit_initialization().unwrap_err().to_string();
            assert!(e.contains("inertia"), "{e}");
        }
    }
}

/// `integrator` selects the plant's integrator: with 1 the FMU steps bitwise as a plant built
/// directly with `Integrator::RK4_EVENTS` (the same parameters and mismatch factors), with 0
/// (the default) bitwise as one with RK4 of `max_substep`; the two differ, so the parameter is
/// not ignored (mutant: `nominal_params` always building RK4 fails the first comparison). A
/// code outside {0, 1} is refused naming the variable and its codes, and the bounds are
/// declared for the layer's `fmi2SetInteger`/`fmi3SetInt32` check.
#[test]
fn integrator_selects_rk4_or_the_event_locating_rk4_bitwise() {
    use nsa_plant::integrate::Integrator;
    use nsa_plant::{Plant, PlantInputs};
    let t = table();
    for configuration in [CONFIG_SINGLE_JOINT, CONFIG_ROBOT] {
        let n = if configuration == CONFIG_ROBOT { 3 } else { 1 };
        let mut q_end = Vec::new();
        for (code, integrator) in [
            (
                None,
                Integrator::Rk4 {
                    max_substep: 2.5e-4,
                },
            ),
            (
                Some(0),
                Integrator::Rk4 {
                    max_substep: 2.5e-4,
                },
            ),
            (Some(1), Integrator::RK4_EVENTS),
        ] {
            let mut m = RobotFmu::default();
            set_integer(&t, &mut m, "configuration", configuration).unwrap();
            if let Some(c) = code {
                set_integer(&t, &mut m, "integrator", c).unwrap();
            }
            assert_eq!(m.nominal_params().integrator(), integrator, "code {code:?}");
            let mut params = m.plant_params();
            params.set_integrator(integrator);
            let mut plant = Plant::new(&params).expect("plant");
            let q0 = [0.0, 0.0, 0.1];
            plant.set_rest_configuration(0.0, &q0[..n]).expect("rest");
            m.enter_initialization(0.0).unwrap();
            m.exit_initialization().unwrap();
            for k in 0..400 {
                // Reversing torques: the friction and the hysteresis switch in the run.
                let tau = 0.04 * (k as f64 * 0.02).sin();
                let mut inputs = PlantInputs::default();
                for j in 0..n {
                    set_real(&t, &mut m, &format!("tau_m[{}]", j + 1), tau).unwrap();
                    inputs.motor_torque[j] = tau;
                }
                m.do_step(k as f64 * 1e-3, 1e-3).expect("do_step");
                plant.advance(1e-3, &inputs).expect("advance");
            }
            let o = plant.outputs();
            for j in 0..n {
                for (name, want) in [
                    ("q_l", o.joints[j].link_position),
                    ("qd_m", o.joints[j].motor_velocity),
                    ("enc_l", o.joints[j].link_encoder),
                ] {
                    let got = get_real(&t, &mut m, &format!("{name}[{}]", j + 1));
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "configuration {configuration}, integrator {code:?}: {name}[{}]",
                        j + 1
                    );
                }
            }
            q_end.push(get_real(&t, &mut m, "qd_m[1]"));
        }
        assert_eq!(q_end[0].to_bits(), q_end[1].to_bits(), "0 is the default");
        assert_ne!(
            q_end[1].to_bits(),
            q_end[2].to_bits(),
            "configuration {configuration}: rk4-events steps as RK4"
        );
    }
    let mut m = RobotFmu::default();
    let e = set_integer(&t, &mut m, "integrator", 2).unwrap_err();
    assert!(
        e.starts_with("integrator = 2 is not one of 0 = rk4") && e.contains("1 = rk4-events"),
        "{e}"
    );
    let v = t.by_name("integrator").unwrap();
    assert_eq!((v.min, v.max), (Some(0.0), Some(1.0)));

    // The bound on one step's work counts the integrator's own units: RK4 substeps of
    // max_substep, or 1 ms segments of the event-locating RK4.
    let e = m.check_step(0.0, 300.0).unwrap_err();
    assert!(e.contains("RK4 substeps of max_substep"), "{e}");
    set_integer(&t, &mut m, "integrator", 1).unwrap();
    assert!(m.check_step(0.0, 300.0).is_ok());
    let e = m.check_step(0.0, 2000.0).unwrap_err();
    assert!(e.contains("segments of the event-locating RK4"), "{e}");
}

/// The book's page of the plant's variables is what the variable table renders (the same model
/// description the FMU's XML is written from), so the committed page cannot drift.
#[test]
fn variables_page_is_the_committed_one() {
    let page = nsa_fmi2::export::doc::variables_markdown(table().model_description());
    assert!(page.contains("`tau_m[1]`") && page.contains("## Inputs"));
    nsa_fmi2_testing::assert_generated_page(&page, "docs/src/reference/variables/NsaRobot.md");
}
