//! The claims table on the monolithic traces, printed (a quick look, not a test):
//! `cargo run --release -p nsa-verification --example claims_quick -- [CASES]`.
fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(40);
    let dir = std::env::temp_dir().join("nsa-claims-quick");
    let opts = nsa_verification::claims::VerifyOptions {
        cases: n,
        seed: 2022,
        threads: 0,
        models: std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models"),
        fmus: None,
        scratch: dir.join("scratch"),
        robot: false,
        full_joint_cases: nsa_verification::full_joint::DEFAULT_CASES,
        progress: Default::default(),
    };
    match nsa_verification::claims::verify(&opts) {
        Ok(r) => {
            for c in &r.checks {
                println!(
                    "{:32} {:22} exp {:24} pred {:>10.4e} meas {:>10.4e} tight {:>8.3} {} | {}",
                    c.id,
                    format!("{:?}", c.verdict),
                    format!("{:?}", c.expected),
                    c.predicted,
                    c.measured,
                    c.tightness,
                    c.units,
                    c.detail.chars().take(600).collect::<String>()
                );
            }
            println!("failed {}", r.failed_checks);
        }
        Err(e) => println!("error: {e}"),
    }
}
