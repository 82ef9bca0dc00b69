//! One campaign case of a TSM law run monolithically with the inner loop's terms taken apart:
//! what binds first when a case saturates or limit-cycles (docs/src/paper/aware-law.md).
//!
//! ```sh
//! cargo run --release -p nsa-campaign --example aware_case -- \
//!     models/campaigns/robot-circle.toml tsm-aware CASE [FACTOR=VALUE ...] [--csv FILE]
//! ```
//!
//! Prints, per joint over the steady-state window: the fraction of samples with the motor at
//! its limit, the inner loop's position term in its clamp, τ_I held by the conditional
//! integration or at its bound, and |s| beyond the boundary layer; the first time after 1 s
//! at which each binds; and each term of the motor command (f τ_k*, K_p clamp(θ_r* − θ̃_r),
//! the velocity terms) with its RMS above 20 Hz (the signal less its centred 51-sample moving mean).
//! `FACTOR=VALUE` overrides a factor of the case (e.g. `encoder_noise=1`).

use anyhow::{bail, Context};
use nsa_campaign::{cases, spec, Campaign};
use nsa_plant::PlantInputs;

const TERMS: [&str; 9] = [
    "f*tau_k*",
    "Kp*pos",
    "vel",
    "acc_ff",
    "Kp*q/f",
    "Kp*phi*/f",
    "Kp*theta_r",
    "Kd*qd/f",
    "Kd*phidot*/f",
];

fn hf_rms(x: &[f64]) -> f64 {
    // The signal less its centred 51-sample moving mean (a notch of the content below
    // about 20 Hz at 1 kHz; a trend leaves no bias).
    let h = 25;
    if x.len() <= 2 * h {
        return 0.0;
    }
    let mut acc = 0.0;
    for k in h..x.len() - h {
        let mean: f64 = x[k - h..=k + h].iter().sum::<f64>() / (2 * h + 1) as f64;
        acc += (x[k] - mean).powi(2);
    }
    (acc / (x.len() - 2 * h) as f64).sqrt()
}

/// Per joint: how often and first when each element binds, and each command term's mean and
/// RMS above about 20 Hz.
fn report(counts: &[[usize; 5]], first: &[[f64; 5]], terms: &[Vec<Vec<f64>>], window: usize) {
    let names = [
        "motor at limit",
        "pos term clamped",
        "tau_I held",
        "tau_I at bound",
        "|s|>delta",
    ];
    for i in 0..counts.len() {
        println!("joint {}:", i + 1);
        for b in 0..names.len() {
            println!(
                "  {:18} {:6.2} % of the window, first after 1 s at {:.3} s",
                names[b],
                100.0 * counts[i][b] as f64 / window.max(1) as f64,
                first[i][b]
            );
        }
        for (name, v) in TERMS.iter().zip(&terms[i]) {
            let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
            println!(
                "  term {name:10} mean {mean:+.4} HF rms {:.4} N m",
                hf_rms(v)
            );
        }
    }
}

fn main() -> anyhow::Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let csv = match args.iter().position(|a| a == "--csv") {
        Some(p) => {
            let f = args.get(p + 1).context("--csv FILE")?.clone();
            args.drain(p..p + 2);
            Some(f)
        }
        None => None,
    };
    let [spec_path, law_name, case, overrides @ ..] = args.as_slice() else {
        bail!("usage: aware_case SPEC LAW CASE [FACTOR=VALUE ...] [--csv FILE]");
    };
    let c = Campaign::load(std::path::Path::new(spec_path))?;
    let mut case = c.cases[case.parse::<usize>().context("CASE")?].clone();
    for o in overrides {
        let (k, v) = o.split_once('=').context("FACTOR=VALUE")?;
        let i = spec::factor_index(k).with_context(|| format!("unknown factor {k}"))?;
        case.values[i] = v.parse().context("VALUE")?;
    }
    let exp = cases::apply(&c.base, &case)?;
    let law = exp.law(law_name)?;
    let mut ctrl = exp.controller(law)?;
    let mut plant = exp.plant()?;
    let n = exp.n_joints();
    let ts = exp.file.ts;
    let [w0, w1] = exp.file.steady_state_window;
    let inner = ctrl.config().inner;
    let fault = case.get("first_sample_fault") != 0.0;
    let mut out_csv = String::from("t");
    for i in 1..=n {
        out_csv += &format!(
            ",e{i},s{i},tau_k_star{i},tau_k{i},tau_m_u{i},tau_i{i},pos_ratio{i},ff{i},pos{i},vel{i}"
        );
    }
    out_csv.push('\n');
    let mut terms = vec![vec![Vec::new(); TERMS.len()]; n];
    let mut counts = vec![[0usize; 5]; n];
    let mut first = vec![[f64::NAN; 5]; n];
    let mut window = 0usize;
    for k in 0..exp.n_samples() {
        let t = exp.file.t0 + k as f64 * ts;
        let po = plant.outputs();
        let mut y = nsa_plant::EncoderReadings {
            n_joints: n,
            motor: std::array::from_fn(|i| po.joints[i].motor_encoder),
            link: std::array::from_fn(|i| po.joints[i].link_encoder),
        };
        if k == 0 && fault {
            y = nsa_experiment::first_sample_fault(&y);
        }
        let tau_i_prev = ctrl.state().integral_torque;
        let out = ctrl.sample(t, &y)?;
        let st = *ctrl.state();
        let d = &out.diagnostics;
        let in_window = t >= w0 && t <= w1;
        window += usize::from(in_window);
        out_csv += &format!("{t:.3}");
        for i in 0..n {
            let dr = &ctrl.model().drives[i];
            let f = dr.drive_factor;
            let kp = dr.j_eq * inner.bandwidth * inner.bandwidth;
            let kd = 2.0 * inner.damping_ratio * inner.bandwidth * dr.j_eq;
            let e_max = dr.torque_limit / kp;
            let qd = d.reference.qd[i] - d.e_dot[i];
            let raw = (y.link[i] + d.phi_star[i]) / f - y.motor[i];
            let omega_star = (qd + st.phi_star_rate[i]) / f;
            let parts = [
                f * d.tau_k_star[i],
                kp * raw.clamp(-e_max, e_max),
                dr.b_eq * omega_star + kd * (omega_star - st.motor[i].vel),
                dr.j_eq * d.reference.qdd[i] / f,
                kp * y.link[i] / f,
                kp * d.phi_star[i] / f,
                kp * y.motor[i],
                (kd + dr.b_eq) * qd / f,
                (kd + dr.b_eq) * st.phi_star_rate[i] / f,
            ];
            let delta = if let nsa_control::OuterLaw::Tsm { params, .. } = &ctrl.config().law {
                params[i].delta
            } else {
                f64::INFINITY
            };
            let lim_i = nsa_control::aware::integral_limit(dr);
            let binds = [
                d.saturated[i],
                raw.abs() >= e_max,
                st.integral_torque[i] == tau_i_prev[i] && k > 0,
                st.integral_torque[i].abs() >= lim_i,
                d.s[i].abs() > delta,
            ];
            for (b, hit) in binds.iter().enumerate() {
                if *hit && in_window {
                    counts[i][b] += 1;
                }
                if *hit && t > 1.0 && first[i][b].is_nan() {
                    first[i][b] = t;
                }
            }
            if in_window {
                for (v, p) in terms[i].iter_mut().zip(parts) {
                    v.push(p);
                }
            }
            out_csv += &format!(
                ",{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.4},{:.5e},{:.5e},{:.5e}",
                d.e[i],
                d.s[i],
                d.tau_k_star[i],
                po.joints[i].spring_torque,
                d.tau_m_unsaturated[i],
                st.integral_torque[i],
                raw / e_max,
                parts[0],
                parts[1],
                parts[2]
            );
        }
        out_csv.push('\n');
        plant.advance(
            ts,
            &PlantInputs {
                motor_torque: out.motor_torque,
                external: exp.disturbance(t),
            },
        )?;
    }
    report(&counts, &first, &terms, window);
    if let Some(f) = csv {
        std::fs::write(&f, out_csv).with_context(|| f.clone())?;
    }
    Ok(())
}
