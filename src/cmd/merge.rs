//! `nsa-cosim merge PARTIAL... [--json] [--out DIR]`: the N partial results of
//! `campaign --shard K/N` or `verify --shard K/N` ([`super::shard`]) put together into the
//! output of the unsharded run: the same stdout (the same `--json` bytes), the same files
//! (`results.csv`, `summary.json`, the plots; `claims.json`, `claims.md`, …).
//!
//! Parquet partials (`--shard K/N --parquet`) are streamed instead of loaded
//! ([`super::verify_table`], [`super::campaign_table`]).
//!
//! The partials must belong together: one command, one build, one identity (spec, seed, case
//! counts, options), one N, each K exactly once, each with exactly the cases of its shard;
//! otherwise the error names the files and what is mixed, missing or given twice.
//!
//! * campaign: the spec is loaded again from the path the partials name (the same path the
//!   shards were given, relative to the same working directory), checked against the
//!   partials' identity (spec document and file hashes), and the results are ordered by case;
//! * verify: the outcomes of all cases are folded in index order into the summary the
//!   unsharded run computes; then, as in the unsharded run, the single-joint traces, the
//!   experiment comparisons (and with `--certify` the certificates) run once, here, and the
//!   table is written (to `--out`, default `out/verify`).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use nsa_campaign::{Campaign, Through};

use super::shard::{self, Partial};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The partial results (DIR/partial-K-of-N.json, or .parquet with --parquet, of every
    /// shard K).
    #[arg(required = true, value_name = "PARTIAL")]
    pub partials: Vec<PathBuf>,
    /// Print the JSON document (as the unsharded `--json` does).
    #[arg(long)]
    pub json: bool,
    /// Write the unsharded run's files to DIR (verify: default out/verify).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut parts = args
        .partials
        .iter()
        .map(|p| shard::load(p))
        .collect::<anyhow::Result<Vec<_>>>()?;
    shard::check(&mut parts)?;
    match parts[0].command.as_str() {
        "campaign" => campaign(&parts, &args),
        "verify" => verify(&parts, &args),
        other => bail!(
            "{}: partial results of `{other}` cannot be merged (only campaign and verify)",
            parts[0].path.display()
        ),
    }
}

fn campaign(parts: &[Partial], args: &Args) -> anyhow::Result<ExitCode> {
    let id = &parts[0].identity;
    let from = parts[0].path.display();
    let spec = &id["spec"];
    let file = spec["file"]
        .as_str()
        .with_context(|| format!("{from}: the identity names no spec file"))?;
    let through = match spec["through"].as_str() {
        Some("fmu") => Through::Fmu,
        Some("monolithic") => Through::Monolithic,
        t => bail!("{from}: the identity's \"through\" is {t:?}, not fmu or monolithic"),
    };
    let mut c = Campaign::load(std::path::Path::new(file))
        .with_context(|| format!("loading the spec {file} that the partials name"))?;
    let sampled = spec["cases_sampled"].as_u64().map(|x| x as usize);
    let seed = spec["seed"].as_u64();
    if sampled != Some(c.spec.cases) || seed != Some(c.spec.seed) {
        let n = sampled.with_context(|| format!("{from}: no \"cases_sampled\""))?;
        if n == 0 || n > nsa_campaign::spec::MAX_CASES {
            bail!("{from}: cases_sampled = {n} is out of range");
        }
        c = c.with_cases(n, seed, None);
    }
    let now = super::campaign::identity(&c, through)?;
    if &now != id {
        bail!(
            "the spec {file} (or its experiment) is not what the shards ran: {} (the partials' \
             identity differs from the files as they are now)",
            differing_key(id, &now)
        );
    }
    if parts[0].rows.is_some() {
        return streamed_campaign(&c, through, parts, args);
    }
    let mut results = Vec::with_capacity(c.cases.len() * c.laws.len());
    for p in parts {
        let r = nsa_campaign::shard::results_from_json(&c, &p.results)
            .map_err(|e| anyhow::anyhow!("{}: {e}", p.name()))?;
        // Each case of the shard with every controller, in the spec's order.
        let want: Vec<(usize, &str)> = p
            .indices
            .iter()
            .flat_map(|&i| c.laws.iter().map(move |(n, _)| (i, n.as_str())))
            .collect();
        let have: Vec<(usize, &str)> = r.iter().map(|x| (x.case, x.controller.as_str())).collect();
        if have != want {
            bail!(
                "{}: its results are not one per case and controller ({} results for {} cases \
                 and {} controllers)",
                p.name(),
                have.len(),
                p.indices.len(),
                c.laws.len()
            );
        }
        results.extend(r);
    }
    results.sort_by_key(|r| r.case);
    let nc = c.laws.len();
    if results.len() != c.cases.len() * nc {
        bail!(
            "the partials hold {} results, the campaign has {} cases x {nc} controllers",
            results.len(),
            c.cases.len()
        );
    }
    eprintln!(
        "merge: {} shards, {} cases x {nc} controllers",
        parts.len(),
        c.cases.len()
    );
    super::campaign::emit(&c, through, &results, args.json, args.out.as_deref())?;
    Ok(ExitCode::SUCCESS)
}

/// The merge of Parquet campaign partials: the summary document (spec, controllers, cases,
/// summary, wins, influence, findings; results.csv and the plots need every result in memory
/// and are left to the JSON merge or to the reader of the Parquet files).
fn streamed_campaign(
    c: &Campaign,
    through: Through,
    parts: &[Partial],
    args: &Args,
) -> anyhow::Result<ExitCode> {
    let nc = c.laws.len();
    eprintln!(
        "merge: {} Parquet shards, {} cases x {nc} controllers, streamed",
        parts.len(),
        c.cases.len()
    );
    let (s, tally) = super::campaign_table::summarize(c, parts)?;
    let mut spec = c.spec_json();
    spec["through"] = serde_json::json!(through);
    let doc = serde_json::json!({
        "spec": spec,
        "through": through,
        "controllers": c.laws.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(),
        "cases": c.cases.len(),
        "summary": s.summary,
        "wins": s.wins,
        "influence": s.influence
            .iter()
            .map(|(f, r)| serde_json::json!({"factor": f, "abs_correlation": r}))
            .collect::<Vec<_>>(),
    });
    let findings = crate::report::campaign::findings_from(c, &tally, &doc, &s.influence);
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        let sj = out.join("summary.json");
        let tmp = out.join("summary.json.tmp");
        let mut summary = doc.clone();
        summary["findings"] = serde_json::json!(findings);
        std::fs::write(&tmp, serde_json::to_string_pretty(&summary)?)
            .with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, &sj).with_context(|| format!("writing {}", sj.display()))?;
    }
    if args.json {
        crate::outln!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        crate::out!("{}", crate::report::campaign::table(c, &doc));
        for line in findings {
            crate::outln!("- {line}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn differing_key(a: &serde_json::Value, b: &serde_json::Value) -> String {
    match (a.as_object(), b.as_object()) {
        (Some(x), Some(y)) => x
            .keys()
            .chain(y.keys())
            .find(|k| x.get(*k) != y.get(*k))
            .map_or("they differ".into(), |k| format!("\"{k}\" differs")),
        _ => "they differ".into(),
    }
}

fn verify(parts: &[Partial], args: &Args) -> anyhow::Result<ExitCode> {
    let id = &parts[0].identity;
    let from = parts[0].path.display();
    let flag = |k: &str| {
        id[k]
            .as_bool()
            .with_context(|| format!("{from}: the identity has no \"{k}\" flag"))
    };
    let num = |k: &str| {
        id[k]
            .as_u64()
            .with_context(|| format!("{from}: the identity has no \"{k}\""))
    };
    let mut v = super::verify::Args {
        cases: num("cases")? as usize,
        seed: num("seed")?,
        json: args.json,
        monolithic: flag("monolithic")?,
        no_robot: flag("no_robot")?,
        certify: flag("certify")?,
        strict: flag("strict")?,
        // Partials written before the flag existed ran the default.
        full_joint_cases: id["full_joint_cases"]
            .as_u64()
            .map_or(nsa_verification::full_joint::DEFAULT_CASES, |n| n as usize),
        ..Default::default()
    };
    if let Some(o) = &args.out {
        v.out = o.clone();
    }
    if v.cases != parts[0].total {
        bail!(
            "{from}: {} cases in the identity, {} in \"total_cases\"",
            v.cases,
            parts[0].total
        );
    }
    if parts[0].rows.is_some() {
        eprintln!(
            "merge: {} Parquet shards, {} reduced-loop cases, streamed",
            parts.len(),
            v.cases
        );
        let prop = super::verify_table::summarize(parts, v.cases, v.seed)?;
        return super::verify::run_with(v, Some(prop));
    }
    let mut outcomes = Vec::with_capacity(v.cases);
    for p in parts {
        let o = nsa_verification::shard::outcomes_from_json(&p.results)
            .map_err(|e| anyhow::anyhow!("{}: {e}", p.name()))?;
        let have: Vec<usize> = o.iter().map(|x| x.index as usize).collect();
        if have != p.indices {
            bail!(
                "{}: its outcomes are not one per case of its indices ({} outcomes, {} indices)",
                p.name(),
                have.len(),
                p.indices.len()
            );
        }
        outcomes.extend(o);
    }
    outcomes.sort_by_key(|o| o.index);
    eprintln!(
        "merge: {} shards, {} reduced-loop cases",
        parts.len(),
        outcomes.len()
    );
    let prop = nsa_verification::property::summarize(v.cases, v.seed, &outcomes)
        .context("summarizing the shards' cases")?;
    super::verify::run_with(v, Some(prop))
}
