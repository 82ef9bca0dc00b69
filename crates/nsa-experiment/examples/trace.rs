//! Print a few trace samples of one controller: `--example trace -- FILE NAME [every_ms]`.
use std::path::PathBuf;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let exp = nsa_experiment::Experiment::load(&PathBuf::from(&a[0])).expect("load");
    let law = exp.law(&a[1]).expect("law");
    let every: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(100);
    let r = exp.run(&a[1], law, true).expect("run");
    let tr = r.traces.expect("traces");
    let n = exp.n_joints();
    for k in (0..tr.t.len()).step_by(every) {
        print!("t={:7.3}", tr.t[k]);
        for i in 0..n {
            print!(
                " | q_ref={:+.4} q={:+.4} e={:+.2e} s={:+.2e} tk*={:+.3e} tk={:+.3e} tm={:+.3e}",
                tr.q_ref[k][i],
                tr.q[k][i],
                tr.e[k][i],
                tr.s[k][i],
                tr.tau_k_star[k][i],
                tr.tau_k[k][i],
                tr.tau_m[k][i]
            );
        }
        println!();
    }
    println!("{:?}", r.metrics);
}
