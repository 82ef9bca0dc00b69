//! The targets table of `tsm-aware` (docs/src/paper/aware-law.md), monolithically: a campaign
//! spec's cases for one controller, and with `--offsets` the nominal robot from 5, 10, 20 and
//! 40 mrad with and without the first-sample fault.
//!
//! ```sh
//! cargo run --release -p nsa-campaign --example aware_targets -- \
//!     models/campaigns/robot-circle.toml tsm-aware [--offsets]
//! ```

use anyhow::{bail, Context};
use nsa_campaign::spec::CampaignSpec;
use nsa_campaign::{Campaign, CaseResult, RunOptions, Through};

fn quantile(v: &[f64], p: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let k = (v.len() - 1) as f64 * p;
    let (f, c) = (k.floor() as usize, (k.ceil() as usize).min(v.len() - 1));
    v[f] + (v[c] - v[f]) * (k - f as f64)
}

fn run(c: &Campaign) -> anyhow::Result<Vec<CaseResult>> {
    let opts = RunOptions {
        threads: 2,
        through: Through::Monolithic,
        fmus: None,
    };
    Ok(c.run(&opts, &|_, _| {})?)
}

fn table(r: &[CaseResult], law: &str) {
    let r: Vec<&CaseResult> = r.iter().filter(|x| x.controller == law).collect();
    let fault = |x: &CaseResult| x.factors["first_sample_fault"].as_bool().unwrap_or(false);
    let cyc = |f: bool| {
        r.iter()
            .filter(|x| fault(x) == f && x.metrics.limit_cycle)
            .count()
    };
    let div = r.iter().filter(|x| x.metrics.diverged).count();
    let n = r.first().map_or(0, |x| x.metrics.saturation_fraction.len());
    println!(
        "{law}: {} cases; limit cycles {} without / {} with the fault; diverged {div}",
        r.len(),
        cyc(false),
        cyc(true)
    );
    for j in 0..n {
        let sat: Vec<f64> = r.iter().map(|x| x.metrics.saturation_fraction[j]).collect();
        let hf: Vec<f64> = r.iter().map(|x| x.metrics.torque_hf_rms[j]).collect();
        println!(
            "  joint {}: saturated > 2 % in {} cases, p50 {:.2} %, p95 {:.2} %; HF torque p50 {:.4} N m",
            j + 1,
            sat.iter().filter(|s| **s > 0.02).count(),
            100.0 * quantile(&sat, 0.5),
            100.0 * quantile(&sat, 0.95),
            quantile(&hf, 0.5)
        );
    }
    let rmse: Vec<f64> = r
        .iter()
        .filter_map(|x| x.metrics.cartesian_rmse_mm)
        .collect();
    if !rmse.is_empty() {
        println!(
            "  RMSE p50 {:.3} mm, p95 {:.3} mm, max {:.2} mm",
            quantile(&rmse, 0.5),
            quantile(&rmse, 0.95),
            rmse.iter().copied().fold(f64::NAN, f64::max)
        );
    }
    if r.len() == 1 {
        println!(
            "  residual (the detector's amplitude) {:?} rad",
            r[0].metrics.limit_cycle_amplitude
        );
    }
    for x in r.iter().filter(|x| x.metrics.limit_cycle) {
        println!(
            "  cycle: case {} amplitude {:?} factors {}",
            x.case, x.metrics.limit_cycle_amplitude, x.factors
        );
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let offsets = args.iter().any(|a| a == "--offsets");
    let pos: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let [spec, law] = pos.as_slice() else {
        bail!("usage: aware_targets SPEC LAW [--offsets]");
    };
    let path = std::path::Path::new(spec.as_str());
    let mut c = Campaign::load(path)?;
    c.laws.retain(|(name, _)| name == law.as_str());
    if c.laws.is_empty() {
        bail!("{law} is not a controller of {spec}");
    }
    table(&run(&c)?, law);
    if offsets {
        let dir = path.parent().context("spec directory")?;
        for offset in [0.005, 0.01, 0.02, 0.04] {
            for fault in [false, true] {
                let text = format!(
                    "experiment = \"../robot-circle.toml\"\ncontrollers = [\"{law}\"]\n\
                     cases = 1\nseed = 2\nthrough = \"monolithic\"\ncorners = false\n[factors]\n\
                     initial_offset = {{ values = [{offset}] }}\n\
                     first_sample_fault = {{ values = [{fault}] }}\n"
                );
                let s = CampaignSpec::parse(&text, &dir.join("offsets.toml"))?;
                let r = run(&Campaign::new(s)?)?;
                let m = &r[0].metrics;
                println!(
                    "offset {offset} fault {fault}: cycle {} diverged {} residual {:?} rad, \
                     RMSE {:?} mm, saturation {:?}, HF torque {:?}",
                    m.limit_cycle,
                    m.diverged,
                    m.limit_cycle_amplitude,
                    m.cartesian_rmse_mm,
                    m.saturation_fraction,
                    m.torque_hf_rms
                );
            }
        }
    }
    Ok(())
}
