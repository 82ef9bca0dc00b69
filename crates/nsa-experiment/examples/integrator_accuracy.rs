//! Accuracy and cost of the plant's integrators on both experiments (TSM, 12 s at 1 ms), the
//! stiffest eigenvalue of the plant along the run, and which part of the model limits the step.
//!
//! `cargo run --release -p nsa-experiment --example integrator_accuracy [-- --variants |
//! --criterion [N]]`
//!
//! Reference: RK4 with a 10× finer substep than the 4 substeps per 1 ms of `Integrator::Rk4`
//! in the model files (25 µs). For each candidate integrator: (a) closed loop — the whole
//! experiment run again, max |q − q_ref| of the link positions over all 12 000 samples, and
//! the run's own max |e| and RMSE (steady-state window) beside the reference's; (b) open loop —
//! the reference run's motor-torque sequence replayed into a plant with the candidate
//! integrator (no encoder feedback, so no quantisation flips), same max error, and the
//! right-hand-side evaluations, events and fallbacks per 1 ms step. With `--variants` the
//! robot study is repeated with parts of the model switched off (friction of the links or
//! motors, hysteresis) to see which part limits the step. Prints numbers only.
//!
//! **The closed-loop criterion** (`--criterion [N]`, N seeds, default 16; 0: (c) alone). Column (a) compares
//! two closed loops whose encoders turn any difference in the last bits into a whole count:
//! from the first flipped count on, the runs differ by the loop's response to that flip, not
//! by the integrators' errors, so (a) measures the loop's sensitivity as much as integration
//! error. The criterion that measures integration error, fixed before it was measured:
//!
//! * (c) the **idealised-sensor loop**: the same experiment with every encoder's noise 0 and
//!   its resolution 2^40 counts per revolution (a quantum of 5.7e-12 rad, 5.7e-12 · r m on
//!   the cable joint's pulley), so that the loop is a continuous function of the plant state.
//!   It is not the rig (whose encoders quantise and jitter); it is the loop in which a
//!   difference of plant states stays a difference of the same size. max |q − q_ref| over the
//!   12 000 samples against RK4 n = 40 in the same idealised loop.
//! * (d) the **real loop over N noise seeds**: the encoder seeds replaced by N other seeds
//!   (the reference and the candidate with the same ones), and the median over the seeds of
//!   max |q − q_ref| (with the smallest and largest beside it): a single seed's value is one
//!   draw of where the first flip falls.
//!
//! An integrator is at least as accurate as RK4 n = 4 closed loop when, in every column
//! (experiment × joint), its (c) and its median (d) are at most RK4 n = 4's; max |e| and RMSE
//! of the real loop are printed beside, as in (a).

use std::path::PathBuf;

use nalgebra::SMatrix;
use nsa_experiment::{Experiment, Traces};
use nsa_plant::encoder::{splitmix64, Encoder};
use nsa_plant::friction::Friction;
use nsa_plant::hysteresis::BoucWen;
use nsa_plant::integrate::Integrator;
use nsa_plant::{Plant, PlantInputs, PlantParams};

fn rk4(n: usize) -> Integrator {
    Integrator::Rk4 {
        max_substep: 1e-3 / n as f64,
    }
}

fn events(segments: usize, band: f64, band_substeps: usize) -> Integrator {
    let Integrator::Rk4Events {
        max_events,
        fallback_substeps,
        ..
    } = Integrator::RK4_EVENTS
    else {
        unreachable!()
    };
    Integrator::Rk4Events {
        max_step: 1e-3 / segments as f64,
        max_events,
        fallback_substeps,
        band,
        band_substeps,
    }
}

/// Every encoder of the real plant.
fn encoders(p: &mut PlantParams) -> Vec<&mut Encoder> {
    match p {
        PlantParams::SingleJoint(s) => vec![&mut s.joint.encoder],
        PlantParams::Robot3dof(r) => vec![
            &mut r.joint1.encoder,
            &mut r.joint2.encoder,
            &mut r.joint3.encoder,
        ],
    }
}

/// The idealised-sensor loop: no encoder noise, 2^40 counts per revolution.
fn idealised(exp: &Experiment) -> Experiment {
    let mut exp = exp.clone();
    for e in encoders(&mut exp.actual) {
        e.noise_counts = 0.0;
        e.motor_counts_per_rev = 2f64.powi(40);
        e.link_counts_per_rev = 2f64.powi(40);
    }
    exp
}

/// The real loop with the encoder seeds replaced by seeds drawn from `draw`.
fn reseeded(exp: &Experiment, draw: u64) -> Experiment {
    let mut exp = exp.clone();
    for (j, e) in encoders(&mut exp.actual).into_iter().enumerate() {
        e.seed = splitmix64(draw.wrapping_mul(31).wrapping_add(j as u64));
    }
    exp
}

/// The closed loop of `exp` with integrator `integ`: its traces and metrics.
fn closed_loop(
    exp: &Experiment,
    integ: Integrator,
) -> Result<(Traces, nsa_experiment::RunMetrics), Box<dyn std::error::Error>> {
    let mut exp = exp.clone();
    exp.actual.set_integrator(integ);
    let run = exp.run("tsm", exp.law("tsm")?, true)?;
    Ok((run.traces.ok_or("traces")?, run.metrics))
}

/// max |a − b| per joint over the samples.
fn max_diff(a: &[[f64; 3]], b: &[[f64; 3]], n: usize) -> [f64; 3] {
    let mut d = [0.0f64; 3];
    for (x, y) in a.iter().zip(b) {
        for j in 0..n {
            d[j] = d[j].max((x[j] - y[j]).abs());
        }
    }
    d
}

/// The median of `v` (the mean of the two middle values for an even count).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len().is_multiple_of(2) {
        0.5 * (v[m - 1] + v[m])
    } else {
        v[m]
    }
}

/// The closed-loop criterion of the module doc: (c) the idealised-sensor loop and (d) the
/// real loop over `seeds` noise seeds, for RK4 n = 4 and the event-locating RK4.
fn criterion(label: &str, exp: &Experiment, seeds: u64) -> Result<(), Box<dyn std::error::Error>> {
    let n = exp.n_joints();
    let candidates = [("rk4 n=4", rk4(4)), ("rk4-events", Integrator::RK4_EVENTS)];
    println!("{label}: closed-loop criterion (reference RK4 n=40 in the same loop)");
    let ideal = idealised(exp);
    let (reference, rm) = closed_loop(&ideal, rk4(40))?;
    println!(
        "  (c) idealised sensors, reference max|e| {}  RMSE {}",
        fmt(&rm.max_abs_error),
        fmt(&rm.rms_error)
    );
    // Besides the two integrators, the event-locating RK4 with 2 and 4 steps per 1 ms
    // between events and RK4 with 2 substeps: where the idealised loop's error comes from.
    let more = [
        ("rk4 n=2", rk4(2)),
        ("rk4-events 2/ms", events(2, 1.0, 2)),
        ("rk4-events 4/ms", events(4, 1.0, 2)),
    ];
    for (name, integ) in candidates.iter().chain(&more) {
        let (tr, m) = closed_loop(&ideal, *integ)?;
        let (_, cost) = open_loop(&ideal, &reference, *integ)?;
        println!(
            "  (c) {name:16} max|dq| {}  rhs/step {:.2}  max|e| {}  RMSE {}",
            fmt(&max_diff(&tr.q, &reference.q, n)[..n]),
            cost[0],
            fmt(&m.max_abs_error),
            fmt(&m.rms_error)
        );
    }
    let mut per: Vec<Vec<[f64; 3]>> = vec![Vec::new(); candidates.len()];
    for draw in 1..=seeds {
        let real = reseeded(exp, draw);
        let (reference, _) = closed_loop(&real, rk4(40))?;
        for (c, (_, integ)) in candidates.iter().enumerate() {
            let (tr, _) = closed_loop(&real, *integ)?;
            per[c].push(max_diff(&tr.q, &reference.q, n));
        }
    }
    // (d) with 0 seeds: not run.
    for (c, (name, _)) in candidates.iter().enumerate().filter(|_| seeds > 0) {
        let (mut med, mut lo, mut hi) = ([0.0; 3], [0.0; 3], [0.0; 3]);
        for j in 0..n {
            let mut v: Vec<f64> = per[c].iter().map(|d| d[j]).collect();
            med[j] = median(&mut v);
            lo[j] = v[0];
            hi[j] = v[v.len() - 1];
        }
        println!(
            "  (d) {name:12} over {seeds} seeds: median max|dq| {}  smallest {}  largest {}",
            fmt(&med[..n]),
            fmt(&lo[..n]),
            fmt(&hi[..n])
        );
    }
    Ok(())
}

fn fmt(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.2e}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Open-loop replay of the reference's torques: max |q − q_ref| per joint and the mean
/// evaluations, events and fallbacks per step.
fn open_loop(
    exp: &Experiment,
    r: &Traces,
    integ: Integrator,
) -> Result<([f64; 3], [f64; 3]), Box<dyn std::error::Error>> {
    let mut exp = exp.clone();
    exp.actual.set_integrator(integ);
    let mut plant = exp.plant()?;
    let n = exp.n_joints();
    let mut open = [0.0f64; 3];
    let mut cost = [0.0f64; 3];
    for (k, tau) in r.tau_m.iter().enumerate() {
        let q = plant.outputs();
        for (j, o) in open.iter_mut().enumerate().take(n) {
            *o = o.max((q.joints[j].link_position - r.q[k][j]).abs());
        }
        let inputs = PlantInputs {
            motor_torque: *tau,
            external: exp.disturbance(r.t[k]),
        };
        let s = plant.advance_with_stats(exp.file.ts, &inputs)?;
        cost[0] += s.evaluations as f64;
        cost[1] += s.events as f64;
        cost[2] += s.fallbacks as f64;
    }
    let steps = r.tau_m.len() as f64;
    Ok((open, [cost[0] / steps, cost[1] / steps, cost[2]]))
}

/// The eigenvalues of ∂f/∂x (central differences) at every 10th state of the reference
/// replay: the largest |λ|, the most negative and the largest Re λ (positive where the
/// Stribeck friction's falling branch is a negative damping), and the largest |R(λh)| over the
/// modes with Re λ ≤ 0 of RK4's stability function R(z) = 1 + z + z²/2 + z³/6 + z⁴/24 at
/// h = 1 ms (≤ 1: one RK4 step per 1 ms is stable on every decaying mode).
fn stiffness(exp: &Experiment, r: &Traces) -> Result<[f64; 4], Box<dyn std::error::Error>> {
    let mut plant: Plant = exp.plant()?;
    let (mut big, mut re_min, mut re_max, mut amp) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let h = exp.file.ts;
    for (k, tau) in r.tau_m.iter().enumerate() {
        let inputs = PlantInputs {
            motor_torque: *tau,
            external: exp.disturbance(r.t[k]),
        };
        if k % 10 == 0 {
            let mut x = [0.0; 15];
            x[..plant.state_len() - 1].copy_from_slice(&plant.state()[1..]);
            let nx = plant.state_len() - 1;
            let mut jac = SMatrix::<f64, 15, 15>::zeros();
            for c in 0..nx {
                let d = 1e-7 * (1.0 + x[c].abs());
                let (mut xp, mut xm) = (x, x);
                xp[c] += d;
                xm[c] -= d;
                let (mut fp, mut fm) = ([0.0; 15], [0.0; 15]);
                plant.derivative(&xp, &inputs, &mut fp);
                plant.derivative(&xm, &inputs, &mut fm);
                for row in 0..nx {
                    jac[(row, c)] = (fp[row] - fm[row]) / (2.0 * d);
                }
            }
            for l in jac.complex_eigenvalues().iter() {
                big = big.max(l.norm());
                re_min = re_min.min(l.re);
                let z = *l * h;
                let rz = 1.0 + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0;
                if l.re <= 0.0 {
                    amp = amp.max(rz.norm());
                }
                re_max = re_max.max(l.re);
            }
        }
        plant.advance(h, &inputs)?;
    }
    Ok([big, re_min, re_max, amp])
}

fn study(
    label: &str,
    exp: &mut Experiment,
    candidates: &[(&str, Integrator)],
    eigen: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let n = exp.n_joints();
    let law = exp.law("tsm")?;
    exp.actual.set_integrator(rk4(40));
    let reference = exp.run("tsm", law, true)?;
    let rm = reference.metrics;
    let reference = reference.traces.ok_or("traces")?;
    println!("{label}");
    println!(
        "  reference RK4 n=40: max|e| {}  RMSE {}",
        fmt(&rm.max_abs_error),
        fmt(&rm.rms_error)
    );
    if eigen {
        let [big, re, re_max, amp] = stiffness(exp, &reference)?;
        println!(
            "  stiffest eigenvalue |λ| = {big:.0} 1/s (Re λ from {re:.0} to {re_max:.0} 1/s), max |R(λh)| of RK4 at 1 ms over Re λ <= 0: {amp:.4}"
        );
    }
    for (name, integ) in candidates {
        exp.actual.set_integrator(*integ);
        let run = exp.run("tsm", law, true)?;
        let tr = run.traces.ok_or("traces")?;
        let mut closed = [0.0f64; 3];
        for (a, b) in tr.q.iter().zip(&reference.q) {
            for j in 0..n {
                closed[j] = closed[j].max((a[j] - b[j]).abs());
            }
        }
        let (open, cost) = open_loop(exp, &reference, *integ)?;
        println!(
            "  {name:22} closed {}  open {}  rhs/step {:.2} events/step {:.3} fallbacks {}  max|e| {}  RMSE {}",
            fmt(&closed[..n]),
            fmt(&open[..n]),
            cost[0],
            cost[1],
            cost[2],
            fmt(&run.metrics.max_abs_error),
            fmt(&run.metrics.rms_error),
        );
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let args: Vec<String> = std::env::args().collect();
    let variants_too = args.iter().any(|a| a == "--variants");
    if let Some(i) = args.iter().position(|a| a == "--criterion") {
        let seeds = match args.get(i + 1) {
            Some(s) => s
                .parse::<u64>()
                .map_err(|e| format!("--criterion {s}: {e}"))?,
            None => 16,
        };
        for file in ["models/single-joint-sine.toml", "models/robot-circle.toml"] {
            criterion(file, &Experiment::load(&root.join(file))?, seeds)?;
        }
        return Ok(());
    }
    println!("max |q - q_ref| over 12 000 samples, joints 1, 2 [rad], 3 [m]; reference RK4 n = 40");
    let candidates = [
        ("rk4 n=4", rk4(4)),
        ("rk4 n=2", rk4(2)),
        ("rk4 n=1", rk4(1)),
        ("rk4-events (default)", Integrator::RK4_EVENTS),
        ("rk4-events, no band", events(1, 0.0, 1)),
        ("rk4-events, band 2/2", events(1, 2.0, 2)),
        ("rk4-events, band 1/4", events(1, 1.0, 4)),
    ];
    for file in ["models/single-joint-sine.toml", "models/robot-circle.toml"] {
        let mut exp = Experiment::load(&root.join(file))?;
        study(file, &mut exp, &candidates, true)?;
    }
    if !variants_too {
        return Ok(());
    }
    let base = Experiment::load(&root.join("models/robot-circle.toml"))?;
    type Change = fn(&mut nsa_plant::RobotParams);
    let variants: [(&str, Change); 4] = [
        ("no link friction", |p| {
            p.joint1.link_friction = Friction::NONE;
            p.joint2.link_friction = Friction::NONE;
            p.joint3.link_friction = Friction::NONE;
        }),
        ("no motor friction", |p| {
            p.joint1.motor.friction = Friction::NONE;
            p.joint2.motor.friction = Friction::NONE;
            p.joint3.motor.friction = Friction::NONE;
        }),
        ("no hysteresis", |p| {
            p.joint1.hysteresis = BoucWen::NONE;
            p.joint2.hysteresis = BoucWen::NONE;
        }),
        ("no friction, no hysteresis", |p| {
            for f in [
                &mut p.joint1.link_friction,
                &mut p.joint2.link_friction,
                &mut p.joint3.link_friction,
                &mut p.joint1.motor.friction,
                &mut p.joint2.motor.friction,
                &mut p.joint3.motor.friction,
            ] {
                *f = Friction::NONE;
            }
            p.joint1.hysteresis = BoucWen::NONE;
            p.joint2.hysteresis = BoucWen::NONE;
        }),
    ];
    for (label, change) in variants {
        let mut exp = base.clone();
        if let PlantParams::Robot3dof(p) = &mut exp.actual {
            change(p);
        }
        study(label, &mut exp, &candidates, false)?;
    }
    Ok(())
}
