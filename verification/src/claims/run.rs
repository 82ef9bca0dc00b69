//! `verify`: runs the analyses and builds the claims table, section by section in the order
//! of the table; [`add_certificates`] appends the rows of the interval certificates.

use nsa_experiment::Experiment;

use super::catalogue;
use super::context::{single_joint_runs, Ctx, Runner, VerifyOptions};
use super::model::{ClaimsReport, Verdict};
use super::sections::{
    certificates, cosim, eq15, exp1, exp2, full_joint, full_plant, reaching, robot, robustness,
    sliding,
};
use crate::certify::Certificate;
use crate::error::VerifyError;
use crate::property::{run_cases_with_progress, PropertySummary};
use crate::reduced::ReducedLoop;
use crate::traces::TraceSource;

/// Run everything and build the table.
pub fn verify(opts: &VerifyOptions) -> Result<ClaimsReport, VerifyError> {
    let prop = run_cases_with_progress(opts.cases, opts.seed, opts.threads, &opts.progress)?;
    verify_with_cases(opts, prop)
}

/// [`verify`] with the generated cases' summary `prop` already computed (the merge of shards,
/// [`crate::shard`]); everything else runs as in [`verify`].
pub fn verify_with_cases(
    opts: &VerifyOptions,
    prop: PropertySummary,
) -> Result<ClaimsReport, VerifyError> {
    let mut notes = vec![
        catalogue::NOTE_A_PRIORI.to_string(),
        catalogue::NOTE_INFORMATIONAL.to_string(),
    ];
    let source = if opts.fmus.is_some() {
        TraceSource::Cosimulation
    } else {
        notes.push(catalogue::NOTE_MONOLITHIC.into());
        TraceSource::Monolithic
    };
    let src = match source {
        TraceSource::Cosimulation => "co-simulation (2 FMUs, nsa-master)",
        TraceSource::Monolithic => "monolithic (nsa-experiment)",
    };
    let mut checks = Vec::new();
    let mut plots = Vec::new();

    let lp = ReducedLoop::nominal()?;
    let exp_path = opts.models.join("single-joint-sine.toml");
    let exp = Experiment::load(&exp_path).map_err(|e| VerifyError::Setup(format!("{e}")))?;
    let ctx = Ctx {
        opts,
        runner: Runner {
            opts,
            source,
            runs: std::cell::Cell::new(0),
        },
        source,
        src,
        prop,
        lp,
        exp,
    };
    let runs = single_joint_runs(&ctx, &mut notes, &mut plots)?;
    checks.extend(cosim::cosim_check(&ctx, &runs)?);
    eq15::eq15_checks(&ctx, &runs, &mut checks)?;
    reaching::reaching_checks(&ctx, &runs, &mut checks)?;
    reaching::eq23_cases_check(&ctx, &mut checks)?;
    sliding::boundary_layer_and_sliding_checks(&ctx, &runs, &mut checks)?;
    robustness::robustness_checks(&ctx, &mut checks)?;
    full_plant::full_plant_trace_checks(&ctx, &runs, &mut checks);
    full_joint::full_joint_checks(&ctx, &mut checks)?;
    let reports = vec![runs.rep_sat, runs.rep_pow, runs.rep_slide];
    exp1::exp1_checks(&ctx, &mut checks)?;
    if opts.robot {
        exp2::exp2_checks(&ctx, &mut checks)?;
        checks.extend(robot::generated_rows(
            &opts.models,
            opts.seed,
            opts.threads,
            crate::robot::CASES_PER_JOINT,
        )?);
        checks.extend(robot::full_trace_rows(&opts.models)?);
    }
    let prop = ctx.prop;
    let failed = checks.iter().filter(|c| c.failed).count();
    let strict_failures = checks
        .iter()
        .filter(|c| c.own_prediction && c.verdict == Verdict::DoesNotHold)
        .map(|c| c.id.clone())
        .collect();
    Ok(ClaimsReport {
        strict_failures,
        cases: prop.cases,
        violations: prop.violations,
        failed_checks: failed,
        property: prop,
        checks,
        trace_source: source,
        trace_reports: reports,
        notes,
        traces: plots,
    })
}

/// Append the rows of the interval certificates `certs` (`cert-*`) to `report` and count those
/// that fail their expectation. They do not enter [`ClaimsReport::strict_failures`]: the
/// informational box (`expect_certified` false) is expected not to be certified.
pub fn add_certificates(report: &mut ClaimsReport, certs: &[Certificate]) {
    let rows = certificates::rows(certs);
    report.failed_checks += rows.iter().filter(|r| r.failed).count();
    report.checks.extend(rows);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::claims::render::markdown;
    use crate::mutation::{self, Mutant};
    use std::path::PathBuf;

    fn run(m: Mutant) -> ClaimsReport {
        let dir =
            std::env::temp_dir().join(format!("nsa-verify-mutant-{m:?}-{}", std::process::id()));
        let opts = VerifyOptions {
            cases: 40,
            seed: 5,
            threads: 2,
            models: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models"),
            fmus: None,
            scratch: dir.join("scratch"),
            robot: false,
            full_joint_cases: crate::full_joint::DEFAULT_CASES,
            progress: Default::default(),
        };
        mutation::set(m);
        let r = verify(&opts);
        mutation::set(Mutant::None);
        r.unwrap_or_else(|e| panic!("verify with {m:?}: {e}"))
    }

    fn failed(r: &ClaimsReport) -> Vec<&str> {
        r.checks
            .iter()
            .filter(|c| c.failed)
            .map(|c| c.id.as_str())
            .collect()
    }

    /// Without a mutant nothing fails; each injected bug of [`crate::mutation`] makes `verify`
    /// report the named failing checks (so `verify` would exit 1).
    #[test]
    fn the_unmutated_code_passes() {
        let r = run(Mutant::None);
        assert_eq!(failed(&r), Vec::<&str>::new(), "{}", markdown(&r));
    }

    fn caught(m: Mutant, ids: &[&str]) {
        let r = run(m);
        let f = failed(&r);
        assert!(r.failed_checks > 0, "{m:?} not caught");
        for id in ids {
            assert!(f.contains(id), "{m:?}: {id} did not fail; failing: {f:?}");
        }
    }

    #[test]
    fn ultimate_bound_without_beta_is_caught() {
        caught(
            Mutant::UltimateBoundWithoutBeta,
            &["eq24-34-equilibrium-power"],
        );
    }

    #[test]
    fn saturated_bound_over_alpha_is_caught() {
        caught(
            Mutant::SaturatedBoundOverAlpha,
            &["eq24-34-equilibrium-sat", "eq24-34-equilibrium-sat-layer"],
        );
    }

    /// The declared box says the spring is 5 % soft; the plant's is twice as stiff. TSM's
    /// steady-state error barely moves on the single joint (1.05e-3 -> 1.39e-3 rad, within
    /// the factor 3 of its prediction); the PD's grows 50-fold, far outside its prediction.
    #[test]
    fn stiff_spring_is_caught() {
        caught(Mutant::StiffSpring, &["exp1-pd-error-predicted"]);
    }

    #[test]
    fn validation_allowing_rho_up_to_1_2_is_caught() {
        caught(Mutant::RhoUpTo1_2, &["tsm-validation"]);
    }

    #[test]
    fn flipped_alpha_s_is_caught() {
        caught(
            Mutant::FlippedAlphaS,
            &["eq15-corrected", "eq24-34-property"],
        );
    }

    #[test]
    fn reaching_time_five_percent_short_is_caught() {
        caught(Mutant::ReachingTimeShort, &["eq20-22-reaching"]);
    }
}
