//! The actuator-aware TSM (`tsm-aware`) against the paper's (`tsm`) on small robot campaigns,
//! monolithically: the targets the law meets in the shipped campaigns
//! (docs/src/paper/aware-law.md) asserted on cases that neither tuned nor judged it.
//!
//! * the nominal robot from every offset of 5, 10, 20 and 40 mrad, with and without the
//!   first-sample fault: `tsm` ends in the joint-2 limit cycle from 20 and 40 mrad (so the
//!   detector sees the failure this test guards against), `tsm-aware` recovers from all:
//!   no limit cycle, no divergence, every joint's residual error below 5 mrad, Cartesian
//!   RMSE below `tsm`'s nominal 1.08 mm, torque above 20 Hz at most half of `tsm`'s on
//!   joint 1 (fails with the second velocity stage's weight forced to 0 in
//!   `nsa_control::aware::second_stage_weight`), and without the fault joint 1's motor at its
//!   limit at most 2 % of the window (`tsm`: 11 %);
//! * the nominal robot with three times the payload, which the controller's model does not
//!   know: `tsm-aware`'s RMSE below 2 mm where `tsm`'s is above 5 mm (fails with
//!   `nsa_control::aware::INTEGRAL_RATIO` = 0: no integral action);
//! * six sampled cases of the shipped robot campaign's ranges drawn with seed 11 (the
//!   shipped campaign uses 2, the hold-out tuning 7): no limit cycle, no divergence;
//! * a light arm (link inertia 0.82, damping and friction 0.6) with the motor inertia at 1.2,
//!   the hysteresis at 2 and five times the encoder noise, a point inside the campaign's
//!   ranges where the integral used to wind up under the inner loop's clamp: joint 2's
//!   residual oscillation below 15 mrad and no limit cycle (20 mrad and a limit cycle with
//!   the position-term hold removed from `nsa_control::aware::integrate`).

use std::path::{Path, PathBuf};

use nsa_campaign::spec::CampaignSpec;
use nsa_campaign::{Campaign, CaseResult, RunOptions, Through};

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/campaigns")
}

fn run(text: &str) -> Vec<CaseResult> {
    let spec = CampaignSpec::parse(text, &models().join("aware-test.toml")).expect("spec");
    let c = Campaign::new(spec).expect("campaign");
    let opts = RunOptions {
        threads: 2,
        through: Through::Monolithic,
        fmus: None,
    };
    c.run(&opts, &|_, _| {}).expect("runs")
}

fn of<'a>(r: &'a [CaseResult], law: &str) -> Vec<&'a CaseResult> {
    r.iter().filter(|x| x.controller == law).collect()
}

fn nominal(offset: f64, fault: bool, payload: f64) -> Vec<CaseResult> {
    run(&format!(
        "experiment = \"../robot-circle.toml\"\ncontrollers = [\"tsm\", \"tsm-aware\"]\n\
         cases = 1\nseed = 2\nthrough = \"monolithic\"\ncorners = false\n[factors]\n\
         initial_offset = {{ values = [{offset}] }}\n\
         first_sample_fault = {{ values = [{fault}] }}\n\
         payload = {{ values = [{payload}] }}\n"
    ))
}

#[test]
fn the_aware_law_recovers_where_the_paper_law_limit_cycles() {
    let tsm_nominal = 1.09;
    for offset in [0.005, 0.01, 0.02, 0.04] {
        for fault in [false, true] {
            let r = nominal(offset, fault, 1.0);
            let (tsm, aware) = (of(&r, "tsm")[0], of(&r, "tsm-aware")[0]);
            let at = format!("offset {offset}, fault {fault}");
            assert_eq!(
                tsm.metrics.limit_cycle_joints[1],
                offset >= 0.02,
                "{at}: tsm {:?}",
                tsm.metrics
            );
            let m = &aware.metrics;
            assert!(!m.diverged && !m.limit_cycle, "{at}: {m:?}");
            assert!(
                m.limit_cycle_amplitude.iter().all(|a| *a < 5e-3),
                "{at}: {m:?}"
            );
            let rmse = m.cartesian_rmse_mm.expect("robot");
            assert!(rmse <= tsm_nominal, "{at}: RMSE {rmse} mm");
            assert!(
                m.torque_hf_rms[0] <= 0.5 * tsm.metrics.torque_hf_rms[0],
                "{at}: {:?} against {:?}",
                m.torque_hf_rms,
                tsm.metrics.torque_hf_rms
            );
            if !fault {
                assert!(
                    m.saturation_fraction[0] <= 0.02 && tsm.metrics.saturation_fraction[0] > 0.05,
                    "{at}: {:?} against {:?}",
                    m.saturation_fraction,
                    tsm.metrics.saturation_fraction
                );
            }
        }
    }
}

#[test]
fn the_aware_law_holds_an_unmodelled_payload() {
    let r = nominal(0.0, false, 3.0);
    let rmse = |law: &str| of(&r, law)[0].metrics.cartesian_rmse_mm.expect("robot");
    assert!(
        rmse("tsm-aware") < 2.0 && rmse("tsm") > 5.0,
        "tsm-aware {} mm, tsm {} mm",
        rmse("tsm-aware"),
        rmse("tsm")
    );
}

#[test]
fn the_aware_law_holds_cases_it_was_neither_tuned_nor_judged_on() {
    let text = std::fs::read_to_string(models().join("robot-circle.toml")).expect("spec");
    let factors = &text[text.find("[factors]").expect("factors")..];
    let r = run(&format!(
        "experiment = \"../robot-circle.toml\"\ncontrollers = [\"tsm-aware\"]\ncases = 6\n\
         seed = 11\nthrough = \"monolithic\"\ncorners = false\n{factors}"
    ));
    assert_eq!(r.len(), 6);
    for x in &r {
        let m = &x.metrics;
        assert!(!m.diverged && !m.limit_cycle, "case {}: {m:?}", x.case);
    }
}

#[test]
fn the_integral_does_not_wind_up_under_the_inner_clamp_on_a_light_arm() {
    let r = run(
        "experiment = \"../robot-circle.toml\"\ncontrollers = [\"tsm-aware\"]\ncases = 1\n\
         seed = 2\nthrough = \"monolithic\"\ncorners = false\n[factors]\n\
         link_inertia = { values = [0.82] }\nlink_damping = { values = [0.6] }\n\
         friction = { values = [0.6] }\nmotor_inertia = { values = [1.2] }\n\
         hysteresis = { values = [2.0] }\nencoder_noise = { values = [5.0] }\n",
    );
    let m = &r[0].metrics;
    assert!(
        !m.diverged && !m.limit_cycle && m.limit_cycle_amplitude[1] < 15e-3,
        "{m:?}"
    );
}
