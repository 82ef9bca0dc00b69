//! Declared-model prediction against the full single joint for variants of experiment 1
//! (a measurement, not a test).
use nsa_experiment::Experiment;
use nsa_verification::traces::*;
fn main() {
    let base = Experiment::load(std::path::Path::new("models/single-joint-sine.toml")).unwrap();
    let p0 = match base.law("tsm").unwrap() {
        nsa_control::OuterLaw::Tsm { params, .. } => params[0],
        _ => panic!(),
    };
    for alpha in [20.0, 40.0, 75.0] {
        for (jf, bf, kf) in [(1.0, 1.0, 1.0), (1.1, 1.5, 0.95), (1.2, 0.8, 1.05)] {
            let exp = with_mismatch(&base, jf, bf, kf);
            let g = nsa_control::tsm::TsmParams { alpha, ..p0 };
            let spec = RunSpec {
                law: "tsm".into(),
                reaching: None,
                offset: 0.0,
                duration: 12.0,
                tsm: Some(g),
            };
            let tr = monolithic(&exp, &spec).unwrap();
            let m =
                tr.t.iter()
                    .zip(&tr.e_true)
                    .filter(|(t, _)| **t >= 2.0)
                    .fold(0.0f64, |a, (_, e)| a.max(e.abs()));
            let (pr, _) = declared_model_error_with(&exp, "tsm", Some(g)).unwrap();
            println!("alpha {alpha} J {jf} b {bf} k {kf}: measured {m:.3e} predicted {pr:.3e} ratio {:.2} fail {:?}", m / pr, tr.failure);
        }
    }
}
