//! The fold behind the findings ([`nsa_campaign::findings::tally`]) against a direct count over
//! synthetic results: the limit cycles' median frequency (rank ⌊n/2⌋ after a sort), the
//! saturation and chatter counts with their worst values, the first divergence, the wins per
//! factor half and the listed factor's values. The streamed merge runs the same fold
//! (`tests/cosim/parquet_cli.rs` compares the two merges), so this test is what catches a fold
//! that counts wrong in both. Mutants it catches: the median taken at rank ⌊n/2⌋ − 1, a
//! saturation count with `>=`, the first divergence replaced by the last, a tie counted as a win.

use std::path::Path;

use nsa_campaign::findings::{tally_results, SATURATION_FINDING};
use nsa_campaign::spec::{factor_index, CampaignSpec};
use nsa_campaign::{Campaign, CaseMetrics, CaseResult};

fn campaign() -> Campaign {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/campaigns");
    let text = "experiment = \"../single-joint-sine.toml\"\ncontrollers = [\"tsm\", \"pd\"]\n\
                cases = 40\nseed = 3\nthrough = \"monolithic\"\n[factors]\n\
                link_inertia = [0.7, 1.5]\nencoder_noise = { values = [1.0, 5.0] }\n\
                first_sample_fault = { values = [false, true] }\n";
    let spec = CampaignSpec::parse(text, &models.join("test-spec.toml")).unwrap();
    Campaign::new(spec).unwrap()
}

/// A synthetic run of controller `k` on case `i`: the numbers are functions of (i, k) that
/// make ties, limit cycles, saturation above and at the threshold, and divergences.
fn run(c: &Campaign, i: usize, k: usize) -> CaseResult {
    let x = (i * 7 + k * 3) % 11;
    let lc = x.is_multiple_of(3);
    let sat = [0.0, SATURATION_FINDING, 0.05, 0.3][x % 4];
    CaseResult {
        case: i,
        controller: c.laws[k].0.clone(),
        corner: false,
        factors: serde_json::Value::Null,
        metrics: CaseMetrics {
            max_abs_error: vec![1e-3 * x as f64],
            rms_error: vec![if i.is_multiple_of(5) {
                1.0
            } else {
                1e-4 * (x + 1) as f64
            }],
            cartesian_rmse_mm: None,
            saturation_fraction: vec![sat],
            torque_hf_rms: vec![0.01 * x as f64],
            diverged: x == 5,
            diverged_at: (x == 5).then_some(i as f64 * 0.1),
            limit_cycle: lc,
            limit_cycle_joints: vec![lc],
            limit_cycle_amplitude: vec![if lc { 0.01 * (i % 4) as f64 } else { 0.0 }],
            limit_cycle_frequency_hz: vec![if lc {
                1.0 + (i % 13) as f64 * 0.25
            } else {
                0.0
            }],
            max_abs_s: None,
            failure: (x == 5).then(|| format!("case {i}")),
        },
        predicted_s_bound: None,
    }
}

#[test]
fn the_findings_fold_counts_what_a_direct_count_counts() {
    let c = campaign();
    let nc = c.laws.len();
    let results: Vec<CaseResult> = (0..c.cases.len())
        .flat_map(|i| (0..nc).map(move |k| (i, k)))
        .map(|(i, k)| run(&c, i, k))
        .collect();
    let t = tally_results(&c, &results).unwrap();
    assert_eq!(t.cases, c.cases.len());
    for (k, ct) in t.controllers.iter().enumerate() {
        let rs: Vec<&CaseResult> = results
            .iter()
            .filter(|r| r.controller == c.laws[k].0)
            .collect();
        let mut f: Vec<f64> = rs
            .iter()
            .filter(|r| r.metrics.limit_cycle)
            .map(|r| r.metrics.limit_cycle_frequency_hz[0])
            .collect();
        f.sort_by(f64::total_cmp);
        assert!(f.len() >= 4, "the synthetic runs cycle");
        assert_eq!(ct.limit_cycles, f.len());
        assert_eq!(ct.cycle_joints[0].cases, f.len());
        assert_eq!(ct.cycle_joints[0].median_frequency_hz, f[f.len() / 2]);
        let sat: Vec<f64> = rs
            .iter()
            .map(|r| r.metrics.saturation_fraction[0])
            .collect();
        assert_eq!(
            ct.saturated[0].0,
            sat.iter().filter(|s| **s > SATURATION_FINDING).count()
        );
        assert_eq!(ct.saturated[0].1, 0.3);
        let div: Vec<&&CaseResult> = rs.iter().filter(|r| r.metrics.diverged).collect();
        assert!(!div.is_empty());
        assert_eq!(ct.diverged, div.len());
        assert_eq!(ct.first_divergence.as_ref().unwrap().0, div[0].case);
        let fault = factor_index("first_sample_fault").unwrap();
        let with_fault = rs
            .iter()
            .filter(|r| r.metrics.limit_cycle && c.cases[r.case].values[fault] != 0.0)
            .count();
        assert_eq!(ct.limit_cycles_with_fault, with_fault);
    }
    // Wins: the lower score wins (a diverged run scores infinity), ties count for nobody.
    let score = |r: &CaseResult| {
        if r.metrics.diverged {
            f64::INFINITY
        } else {
            r.metrics.rms_error[0]
        }
    };
    let mut wins = vec![0; nc];
    for runs in results.chunks(nc) {
        let (a, b) = (score(&runs[0]), score(&runs[1]));
        if a < b {
            wins[0] += 1;
        } else if b < a {
            wins[1] += 1;
        }
    }
    assert_eq!(t.wins, wins);
    assert!(wins.iter().sum::<usize>() < c.cases.len(), "some ties");
    // The listed factor: per value, limit cycles or divergences of each controller.
    let (name, _, per) = t.listed.iter().find(|l| l.0 == "encoder_noise").unwrap();
    assert_eq!(*name, "encoder_noise");
    let k = factor_index("encoder_noise").unwrap();
    for (ci, values) in per.iter().enumerate() {
        for (v, bad, runs) in values {
            let rs: Vec<&CaseResult> = results
                .iter()
                .filter(|r| r.controller == c.laws[ci].0 && c.cases[r.case].values[k] == *v)
                .collect();
            assert_eq!(*runs, rs.len());
            let b = rs
                .iter()
                .filter(|r| r.metrics.limit_cycle || r.metrics.diverged)
                .count();
            assert_eq!(*bad, b);
        }
    }
}
