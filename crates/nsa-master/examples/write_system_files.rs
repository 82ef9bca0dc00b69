//! Writes the co-simulation system files `models/{single-joint,robot-circle}-{tsm,pd}.system.toml`
//! from the experiment files (`models/single-joint-sine.toml`, `models/robot-circle.toml`), so
//! that the FMU parameters are always those of the monolithic experiment:
//!
//! `cargo run --release -p nsa-master --example write_system_files`
//!
//! (tests/master_models.rs checks the written files against the monolithic runs.)

use nsa_control::{OuterLawSpec, ReachingLaw, ReferenceSpec, TsmMode};
use nsa_experiment::Experiment;
use nsa_plant::PlantParams;
use std::fmt::Write as _;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for (experiment, stem, paper) in [
        (
            "single-joint-sine",
            "single-joint",
            "Experiment 1 (paper §5.2)",
        ),
        ("robot-circle", "robot-circle", "Experiment 2 (paper §5.3)"),
    ] {
        let exp = Experiment::load(&root.join("models").join(format!("{experiment}.toml")))?;
        for label in ["tsm", "pd"] {
            let name = format!("{stem}-{label}");
            let text = system_file(&exp, experiment, label, paper, &name)?;
            let out = root.join("models").join(format!("{name}.system.toml"));
            std::fs::write(&out, text)?;
            println!("{}", out.display());
        }
    }
    Ok(())
}

fn system_file(
    exp: &Experiment,
    experiment: &str,
    label: &str,
    paper: &str,
    name: &str,
) -> Result<String, Box<dyn std::error::Error>> {
    let n = exp.n_joints();
    let f = &exp.file;
    let entry = f
        .controllers
        .iter()
        .find(|c| c.name == label)
        .ok_or_else(|| format!("{experiment}: no controller '{label}'"))?;
    let single = matches!(exp.nominal, PlantParams::SingleJoint(_));
    let cfg = if single { 0 } else { 1 };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# {paper} as a co-simulation of the two FMUs, controller \"{label}\".\n\
         # GENERATED from models/{experiment}.toml by\n\
         #   cargo run --release -p nsa-master --example write_system_files\n\
         # (do not edit by hand; regenerate after changing the experiment file). Run:\n\
         #   cargo run --release -- fmu && cargo run --release -- cosim models/{name}.system.toml --out run.csv\n"
    );
    let mut conns = Vec::new();
    for j in 1..=n {
        conns.push(format!("  \"plant.enc_l[{j}] -> controller.enc_l[{j}]\","));
        conns.push(format!("  \"plant.enc_m[{j}] -> controller.enc_m[{j}]\","));
        conns.push(format!("  \"controller.tau_m[{j}] -> plant.tau_m[{j}]\","));
    }
    let _ = writeln!(s, "connections = [\n{}\n]\n", conns.join("\n"));
    let _ = writeln!(
        s,
        "[instances.controller]\nfmu = \"../target/fmu/NsaController.fmu\"\n\n[instances.controller.start]"
    );
    let _ = writeln!(
        s,
        "configuration = {cfg}            # set first: selects the nominal model"
    );
    let _ = writeln!(s, "Ts = {:?}", f.ts);
    match &entry.law {
        OuterLawSpec::Tsm {
            joints,
            mode,
            reaching,
        } => {
            let law = if *mode == TsmMode::PaperLiteral { 2 } else { 0 };
            let r = if *reaching == ReachingLaw::Power {
                1
            } else {
                0
            };
            let _ = writeln!(
                s,
                "law = {law}                      # 0 = TSM, Eq. (13)-(16)"
            );
            let _ = writeln!(
                s,
                "reaching = {r}                 # 0 = saturated, Eq. (16)"
            );
            for (j, p) in joints.iter().enumerate() {
                let k = j + 1;
                for (name, v) in [
                    ("alpha", p.alpha),
                    ("beta", p.beta),
                    ("chi", p.chi),
                    ("gamma", p.gamma),
                    ("alpha_t", p.alpha_t),
                    ("beta_t", p.beta_t),
                    ("rho", p.rho),
                    ("delta", p.delta),
                ] {
                    let _ = writeln!(s, "\"{name}[{k}]\" = {v:?}");
                }
            }
        }
        OuterLawSpec::Pd { joints } => {
            let _ = writeln!(s, "law = 1                      # PD");
            for (j, g) in joints.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "\"kp[{}]\" = {:?}\n\"kd[{}]\" = {:?}",
                    j + 1,
                    g.kp,
                    j + 1,
                    g.kd
                );
            }
        }
    }
    let _ = writeln!(s, "inner_bandwidth = {:?}", f.inner.bandwidth);
    let _ = writeln!(s, "inner_damping_ratio = {:?}", f.inner.damping_ratio);
    let _ = writeln!(
        s,
        "deflection_rate_cutoff = {:?}",
        f.inner.deflection_rate_cutoff_hz
    );
    let _ = writeln!(s, "link_velocity_cutoff = {:?}", f.estimator.link_cutoff_hz);
    let _ = writeln!(
        s,
        "motor_velocity_cutoff = {:?}",
        f.estimator.motor_cutoff_hz
    );
    match &f.reference {
        ReferenceSpec::JointSine {
            amplitude,
            omega,
            phase,
            offset,
        } => {
            let _ = writeln!(s, "reference = 0                # joint sines");
            for j in 0..n {
                let k = j + 1;
                let _ = writeln!(s, "\"ref_amplitude[{k}]\" = {:?}", amplitude[j]);
                let _ = writeln!(s, "\"ref_omega[{k}]\" = {:?}", omega[j]);
                let _ = writeln!(
                    s,
                    "\"ref_phase[{k}]\" = {:?}",
                    phase.get(j).copied().unwrap_or(0.0)
                );
                let _ = writeln!(
                    s,
                    "\"ref_offset[{k}]\" = {:?}",
                    offset.get(j).copied().unwrap_or(0.0)
                );
            }
        }
        ReferenceSpec::CartesianCircle {
            centre,
            radius,
            period,
            u,
            v,
            start_angle,
            ramp_time,
        } => {
            let _ = writeln!(s, "reference = 1                # Cartesian circle");
            for j in 0..3 {
                let k = j + 1;
                let _ = writeln!(s, "\"circle_centre[{k}]\" = {:?}", centre[j]);
                let _ = writeln!(s, "\"circle_u[{k}]\" = {:?}", u[j]);
                let _ = writeln!(s, "\"circle_v[{k}]\" = {:?}", v[j]);
            }
            let _ = writeln!(s, "circle_radius = {radius:?}\ncircle_period = {period:?}");
            let _ = writeln!(
                s,
                "circle_start_angle = {start_angle:?}\ncircle_ramp_time = {ramp_time:?}"
            );
        }
    }
    let _ = writeln!(
        s,
        "\n[instances.plant]\nfmu = \"../target/fmu/NsaRobot.fmu\"\n\n[instances.plant.start]"
    );
    let _ = writeln!(s, "configuration = {cfg}");
    let q0 = exp
        .reference
        .sample(f.t0)
        .map_err(|e| format!("{experiment}: reference at t0: {e}"))?
        .q;
    for (j, q) in q0.iter().enumerate().take(n) {
        let _ = writeln!(s, "\"q0[{}]\" = {q:?}             # reference at t0", j + 1);
    }
    let m = f.mismatch;
    let _ = writeln!(s, "mismatch_link_inertia = {:?}", m.link_inertia);
    let _ = writeln!(s, "mismatch_link_damping = {:?}", m.link_damping);
    let _ = writeln!(s, "mismatch_stiffness = {:?}", m.stiffness);
    let _ = writeln!(s, "mismatch_motor_inertia = {:?}", m.motor_inertia);
    for j in 0..n {
        let d = exp.disturbance(f.t0)[j];
        if d != 0.0 || f.disturbance.is_some() {
            return Err(format!(
                "{experiment}: time-varying disturbances have no system-file equivalent"
            )
            .into());
        }
        let _ = writeln!(
            s,
            "\"tau_ext[{}]\" = 0.0             # no disturbance in the experiment",
            j + 1
        );
    }
    let _ = writeln!(
        s,
        "\n[simulation]\nstart = {:?}\nstop = {:?}\nstep = {:?}\n\
         # Jacobi: both FMUs step t_k -> t_k+1 on the values of t_k, exactly the monolithic loop\n\
         # y_k = plant(t_k); u_k = C(y_k); plant.advance(h, u_k). (The controller commits its sample\n\
         # in fmi2DoStep; with Gauss-Seidel it would commit on the plant output of t_k+1.)\n\
         algorithm = \"jacobi\"\noutput_interval = {:?}",
        f.t0,
        f.t0 + f.duration,
        f.ts,
        f.ts * 10.0
    );
    let mut rec = Vec::new();
    for j in 1..=n {
        for v in [
            "plant.q_l",
            "controller.q_exp",
            "controller.e",
            "controller.s",
            "controller.tau_m",
        ] {
            rec.push(format!("  \"{v}[{j}]\","));
        }
    }
    if !single {
        for j in 1..=3 {
            rec.push(format!("  \"plant.p_ee[{j}]\","));
        }
    }
    let _ = writeln!(s, "record = [\n{}\n]", rec.join("\n"));
    Ok(s)
}
