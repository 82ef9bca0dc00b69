//! Measured/predicted of the reduced-loop checks over generated cases (a measurement, not a
//! test): `cargo run --release -p nsa-verification --example tightness -- [CASES] [SEED]`.

use nsa_verification::property::case_at;
use nsa_verification::reduced::ReducedLoop;

fn quantiles(mut v: Vec<f64>) -> String {
    if v.is_empty() {
        return "none".into();
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    format!(
        "n={} min={:.3} p10={:.3} p50={:.3} p90={:.3} max={:.3}",
        v.len(),
        q(0.0),
        q(0.1),
        q(0.5),
        q(0.9),
        q(1.0)
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(300);
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2022);
    let lp = ReducedLoop::nominal().expect("loop");
    let (mut nolag_err, mut small_err) = (0, 0);
    let (mut d, mut reach, mut lower, mut band, mut errs, mut viol) =
        (vec![], vec![], vec![], vec![], 0, 0);
    for i in 0..n {
        let c = case_at(seed, i);
        match lp.check(&c) {
            Ok(r) => {
                let k = &r.checks;
                if !k.violations.is_empty() {
                    viol += 1;
                    if viol <= 5 {
                        println!("case {i}: {:?}", k.violations);
                    }
                }
                d.push(k.d_measured_max / k.bound.d_max);
                if k.s0.abs() > k.band.target {
                    if let Some(t) = k.reach_measured {
                        reach.push(t / k.reach_predicted);
                        if t > 0.0 {
                            lower.push(k.reach_lower / t);
                        }
                    }
                }
                if let Some(s) = k.s_max_after {
                    band.push(s / k.band.target);
                }
            }
            Err(e) => {
                errs += 1;
                if c.lag == 0.0 {
                    nolag_err += 1;
                }
                if c.lag == 0.0 && c.dist_amplitude < 0.1 {
                    small_err += 1;
                }
                if errs <= 5 {
                    println!("case {i}: error {e}");
                }
            }
        }
    }
    println!("cases {n}, violations {viol}, uncovered {errs} (without lag {nolag_err}, of which disturbance < 0.1 N·m {small_err})");
    println!("d measured/predicted: {}", quantiles(d));
    println!("reach measured/upper: {}", quantiles(reach));
    println!("reach lower/measured: {}", quantiles(lower));
    println!("band max|s| after/target: {}", quantiles(band));
}
