//! Reachability of the deployed single-joint loop over the experiment's horizon, in affine
//! arithmetic: the step of [`crate::deployed::single_joint`] applied to affine forms, sample
//! after sample, along the actual reference.
//!
//! # Symbols
//! * persistent: J_l and b_l (one symbol each, constant over the run: the correlation between
//!   samples is kept), and the initial offset if it is a range;
//! * fresh per sample: the link and motor encoder noise |w| ≤ W counts, the held external
//!   torque |τ_ext| ≤ D (the plant's zero-order hold), and the non-linear rests of every
//!   operation of the step (booked by site);
//! * after each sample the state is reduced ([`crate::deployed::reduce`]): the persistent
//!   symbols and the `keep` most important others stay, the rest is boxed in n new symbols.
//!
//! # What is recorded
//! Per sample the enclosure of e(t_k) = θ_exp(t_k) − θ_l(t_k); over the run, where the motor
//! torque limit, the inner loop's clamp and the jump guard can be reached; when an enclosure
//! blows up (or a branch is undecided), when and which element's symbols make up the width of e.

use std::collections::HashMap;

use serde::Serialize;

use crate::certify::interval::Interval;
use crate::deployed::affine::{Affine, Form, Limits, Scope};
use crate::deployed::controller::Estimator;
use crate::deployed::reduce::{self, Basis};
use crate::deployed::single_joint::{Inputs, Params, Sample, SingleJoint, State, StepFailure};
use crate::deployed::wave::Wave;
use crate::error::VerifyError;

/// Site names of the inputs.
pub mod site {
    pub const INERTIA: &str = "parameter: link inertia";
    pub const DAMPING: &str = "parameter: link damping";
    pub const OFFSET: &str = "initial offset";
    pub const NOISE: &str = "encoder noise";
    pub const DISTURBANCE: &str = "external disturbance";
}

/// The declared box of one analysis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BoxSpec {
    /// J_l \[kg m²\].
    pub inertia: Interval,
    /// b_l \[N m s/rad\].
    pub damping: Interval,
    /// The encoder noise and the external torque.
    pub inputs: InputModel,
    /// The plant's initial rest position minus θ_exp(t0) \[rad\].
    pub offset: Interval,
    /// The first-sample fault (first readings 0).
    pub fault: bool,
}

/// How the per-sample inputs are given.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum InputModel {
    /// Any sequences with |w| ≤ W counts per reading and |τ_ext| ≤ D N m per sample (fresh
    /// symbols every sample).
    Bounded { noise: f64, disturbance: f64 },
    /// The plant's own noise (its seed) and a given held torque sequence, as points.
    Point { wave: Wave },
}

/// How the analysis runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Options {
    /// Non-persistent symbols kept by the reduction after each sample.
    pub keep: usize,
    /// The reduction's basis.
    pub basis: Basis,
    /// Samples between two reductions.
    pub every: usize,
    /// The analysis stops (undecided) when |e| may exceed this \[rad\].
    pub blowup: f64,
    /// Samples analysed (at most the experiment's).
    pub max_samples: usize,
    /// The tape's limits per sample and in all.
    #[serde(skip)]
    pub limits: Limits,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            keep: 60,
            basis: Basis::Pca,
            every: 1,
            blowup: 0.5,
            max_samples: 1_000_000,
            limits: Limits::default(),
        }
    }
}

/// Where a limit of the loop can be met, over samples in a window.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Reachable {
    /// Samples at which the enclosure reaches the limit.
    pub samples: usize,
    /// The first such time \[s\].
    pub first_s: Option<f64>,
    /// The largest |value| / limit of the enclosure over the window.
    pub max_ratio: f64,
}

impl Reachable {
    /// The union of two findings.
    pub fn merge(&mut self, o: &Reachable) {
        self.samples += o.samples;
        self.first_s = match (self.first_s, o.first_s) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        self.max_ratio = self.max_ratio.max(o.max_ratio);
    }

    fn add(&mut self, t: f64, r: Interval, limit: f64) {
        let ratio = r.mag() / limit;
        self.max_ratio = self.max_ratio.max(ratio);
        if ratio >= 1.0 {
            self.samples += 1;
            self.first_s.get_or_insert(t);
        }
    }
}

/// Where the enclosures meet the loop's limits.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LimitsMet {
    /// The motor torque limit, the inner loop's position-error clamp (in the window).
    pub saturation: Reachable,
    pub clamp: Reachable,
    /// The same before the window.
    pub saturation_transient: Reachable,
    pub clamp_transient: Reachable,
    /// The largest jump |θ̃_l − θ̃_l,prev| the guard saw, over its threshold (< 1: never).
    pub guard_ratio: f64,
}

impl LimitsMet {
    /// The union of two runs' findings.
    pub fn merge(&mut self, o: &LimitsMet) {
        self.saturation.merge(&o.saturation);
        self.clamp.merge(&o.clamp);
        self.saturation_transient.merge(&o.saturation_transient);
        self.clamp_transient.merge(&o.clamp_transient);
        self.guard_ratio = self.guard_ratio.max(o.guard_ratio);
    }
}

/// How the run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum End {
    /// Every sample enclosed.
    Completed,
    /// |e| may exceed the blow-up limit, or an enclosure failed: stopped at t.
    Stopped { t: f64, reason: String },
}

/// One site's share of an enclosure's width.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Share {
    pub site: String,
    /// Σ|coefficient| of its symbols in the form of e \[rad\].
    pub width: f64,
}

/// The result of one reachability run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reach {
    pub end: End,
    /// The first sample analysed (0 but for a probe), and the samples enclosed from it.
    pub first_sample: usize,
    pub samples: usize,
    /// Per enclosed sample (from `first_sample`), the enclosure of e(t_k) \[rad\].
    #[serde(skip)]
    pub e: Vec<Interval>,
    /// max |e| over the steady window's samples and over the samples before it \[rad\].
    pub band: f64,
    pub transient: f64,
    /// Where the loop's limits can be met.
    pub limits: LimitsMet,
    /// The sites making up the width of e where it is largest in the window (or where the run
    /// stopped), widest first.
    pub widest: Vec<Share>,
    /// Symbols created, and the most terms a state form held.
    pub symbols: u32,
    pub max_terms: usize,
}

/// The origin of a reduction symbol: its weight per site.
type Mix = Vec<(String, f64)>;

/// Run the reachability of `lp` over the box.
pub fn reach(lp: &SingleJoint, b: &BoxSpec, opt: &Options) -> Result<Reach, VerifyError> {
    reach_from(lp, b, opt, None)
}

/// [`reach`] from sample k0 and the given f64 state as a point (a probe of where the
/// enclosure fails from a state of a run: a diagnostic, not a claim about the box's start).
pub fn reach_from(
    lp: &SingleJoint,
    b: &BoxSpec,
    opt: &Options,
    from: Option<(usize, &State<f64>)>,
) -> Result<Reach, VerifyError> {
    let scope = Scope::open(opt.limits).map_err(VerifyError::Setup)?;
    let n_samples = lp.n_samples.min(opt.max_samples);
    let k0 = from.map_or(0, |f| f.0);
    let (_, r0) = lp.reference_at(0)?;
    let (p_forms, state0) = {
        let inertia = Affine::uncertain(b.inertia, site::INERTIA);
        let link_damping = Affine::uncertain(b.damping, site::DAMPING);
        let off = Affine::uncertain(b.offset, site::OFFSET);
        let q0 = if b.offset.lo == 0.0 && b.offset.hi == 0.0 {
            Affine::constant(r0.q[0])
        } else {
            Affine::constant(r0.q[0]) + off
        };
        let st = match from {
            Some((_, st)) => crate::deployed::gain::lift(st),
            None => lp.initial_state(q0),
        };
        ([inertia.form(), link_damping.form()], save(&st))
    };
    let persistent = scope.symbols();
    let mut saved = state0;
    let mut origin: HashMap<u32, Mix> = HashMap::new();
    let mut out = Reach {
        end: End::Completed,
        first_sample: k0,
        samples: 0,
        e: Vec::with_capacity(n_samples),
        band: 0.0,
        transient: 0.0,
        limits: LimitsMet::default(),
        widest: Vec::new(),
        symbols: 0,
        max_terms: 0,
    };
    let mut widest_form: Option<Form> = None;
    for k in k0..n_samples {
        let (t, r) = lp.reference_at(k)?;
        scope.reset();
        let st = restore(&saved);
        let p = Params {
            inertia: Affine::from_form(&p_forms[0]),
            link_damping: Affine::from_form(&p_forms[1]),
        };
        let inp = sample_inputs(lp, b, k, &st);
        let stepped = lp.step(k, &r, &st, &inp, &p, b.fault);
        let (next, s) = match stepped {
            Ok(x) => x,
            Err(f) => {
                let reason = failure_reason(&f, &scope);
                out.end = End::Stopped { t, reason };
                out.widest = shares(&st.x[2].form(), &scope, &origin);
                break;
            }
        };
        if let Some(why) = scope.failure() {
            out.end = End::Stopped { t, reason: why };
            out.widest = shares(&s.e.form(), &scope, &origin);
            break;
        }
        let e = s.e.range();
        out.e.push(e);
        out.samples = k + 1 - k0;
        if record_sample(&mut out, lp, t, &s, e) || widest_form.is_none() {
            widest_form = Some(s.e.form());
        }
        if let Some(j) = s.jump {
            out.limits.guard_ratio = out.limits.guard_ratio.max(j.range().mag() / lp.max_step());
        }
        if e.mag() > opt.blowup {
            out.end = End::Stopped {
                t,
                reason: format!(
                    "|e| may exceed {} rad: enclosure [{:e}, {:e}]",
                    opt.blowup, e.lo, e.hi
                ),
            };
            out.widest = shares(&s.e.form(), &scope, &origin);
            break;
        }
        let mut forms = save_forms(&next);
        let created = if k % opt.every.max(1) == opt.every.max(1) - 1 {
            reduce::reduce(&mut forms, persistent, opt.keep, opt.basis, &scope)
                .map_err(VerifyError::Setup)?
        } else {
            Vec::new()
        };
        for (sym, parts) in created {
            origin.insert(sym, mix(&parts, &scope, &origin));
        }
        out.max_terms = out
            .max_terms
            .max(forms.iter().map(|f| f.terms.len()).max().unwrap_or(0));
        // Forget the origins of symbols no form holds any more.
        if k % 256 == 255 {
            let live: std::collections::HashSet<u32> = forms
                .iter()
                .flat_map(|f| f.terms.iter().map(|t| t.0))
                .collect();
            origin.retain(|s, _| live.contains(s));
        }
        saved = Saved {
            forms,
            ..saved_meta(&next)
        };
    }
    if out.widest.is_empty() {
        if let Some(f) = &widest_form {
            out.widest = shares(f, &scope, &origin);
        }
    }
    out.symbols = scope.symbols();
    Ok(out)
}

/// The inputs of sample k: bounded noise and disturbance as fresh symbols, or a point run's
/// own noise and held wave.
fn sample_inputs(lp: &SingleJoint, b: &BoxSpec, k: usize, st: &State<Affine>) -> Inputs<Affine> {
    match b.inputs {
        InputModel::Bounded { noise, disturbance } => {
            let w = Interval::symmetric(noise);
            Inputs {
                w_link: Affine::uncertain(w, site::NOISE),
                w_motor: Affine::uncertain(w, site::NOISE),
                external: Affine::uncertain(Interval::symmetric(disturbance), site::DISTURBANCE),
            }
        }
        InputModel::Point { wave } => {
            let (wl, wm) = lp.noise(st.t_plant);
            Inputs {
                w_link: Affine::constant(wl),
                w_motor: Affine::constant(wm),
                external: Affine::constant(wave.at(k)),
            }
        }
    }
}

/// Why a step could not be enclosed: the undecided branch or the non-finite enclosure, and the
/// scope's first failure.
pub(crate) fn failure_reason(f: &StepFailure, scope: &Scope) -> String {
    let reason = match f {
        StepFailure::Branch(u) => format!(
            "{} undecided (enclosure [{:e}, {:e}])",
            u.what, u.range.0, u.range.1
        ),
        StepFailure::NonFinite(w) => format!("{w}: non-finite enclosure"),
    };
    match scope.failure() {
        Some(why) => format!("{reason}; first failure: {why}"),
        None => reason,
    }
}

/// Books sample t's enclosure of e and of the limits into the window's or the transient's
/// figures; true when it is the widest |e| of the window so far.
fn record_sample(
    out: &mut Reach,
    lp: &SingleJoint,
    t: f64,
    s: &Sample<Affine>,
    e: Interval,
) -> bool {
    let lim = lp.drive.torque_limit;
    let in_window = t >= lp.window[0] - 1e-9 && t <= lp.window[1] + 1e-9;
    if in_window {
        let widest = e.mag() > out.band;
        out.band = out.band.max(e.mag());
        out.limits
            .saturation
            .add(t, s.tau_m_unsaturated.range(), lim);
        out.limits.clamp.add(t, s.pos_err.range(), s.e_max);
        widest
    } else {
        out.transient = out.transient.max(e.mag());
        out.limits
            .saturation_transient
            .add(t, s.tau_m_unsaturated.range(), lim);
        out.limits
            .clamp_transient
            .add(t, s.pos_err.range(), s.e_max);
        false
    }
}

/// A state off the tape: its forms in a fixed order and its concrete parts.
pub(crate) struct Saved {
    pub(crate) forms: Vec<Form>,
    pub(crate) t_plant: f64,
    pub(crate) samples: u64,
    pub(crate) link_init: bool,
    pub(crate) motor_init: bool,
}

/// The order of the forms: x (5), link (prev, vel, acc), motor (prev, vel, acc), φ*_prev, φ̇*.
pub(crate) fn save_forms(st: &State<Affine>) -> Vec<Form> {
    let mut v: Vec<Form> = st.x.iter().map(|a| a.form()).collect();
    for e in [&st.link, &st.motor] {
        v.extend([e.prev.form(), e.vel.form(), e.acc.form()]);
    }
    v.push(st.phi_star_prev.form());
    v.push(st.phi_star_rate.form());
    v
}

pub(crate) fn saved_meta(st: &State<Affine>) -> Saved {
    Saved {
        forms: Vec::new(),
        t_plant: st.t_plant,
        samples: st.samples,
        link_init: st.link.initialised,
        motor_init: st.motor.initialised,
    }
}

pub(crate) fn save(st: &State<Affine>) -> Saved {
    Saved {
        forms: save_forms(st),
        ..saved_meta(st)
    }
}

pub(crate) fn restore(s: &Saved) -> State<Affine> {
    let a: Vec<Affine> = s.forms.iter().map(Affine::from_form).collect();
    State {
        x: [a[0], a[1], a[2], a[3], a[4]],
        t_plant: s.t_plant,
        samples: s.samples,
        link: Estimator {
            initialised: s.link_init,
            prev: a[5],
            vel: a[6],
            acc: a[7],
        },
        motor: Estimator {
            initialised: s.motor_init,
            prev: a[8],
            vel: a[9],
            acc: a[10],
        },
        phi_star_prev: a[11],
        phi_star_rate: a[12],
    }
}

/// The site mix of a symbol: its own site, or for a reduction symbol its recorded origin.
fn origin_of(sym: u32, scope: &Scope, origin: &HashMap<u32, Mix>) -> Mix {
    match origin.get(&sym) {
        Some(m) => m.clone(),
        None => vec![(scope.site_of(sym).to_string(), 1.0)],
    }
}

/// The site mix of a new reduction symbol from the discarded generators' weights.
fn mix(parts: &[(Option<u32>, f64)], scope: &Scope, origin: &HashMap<u32, Mix>) -> Mix {
    let mut acc: Vec<(String, f64)> = Vec::new();
    let total: f64 = parts.iter().map(|p| p.1).sum();
    if total <= 0.0 {
        return acc;
    }
    for &(s, w) in parts {
        let m = match s {
            Some(s) => origin_of(s, scope, origin),
            None => vec![("rounding".to_string(), 1.0)],
        };
        for (name, share) in m {
            let v = w / total * share;
            match acc.iter_mut().find(|a| a.0 == name) {
                Some(a) => a.1 += v,
                None => acc.push((name, v)),
            }
        }
    }
    acc
}

/// The width of a form split by site, widest first.
fn shares(f: &Form, scope: &Scope, origin: &HashMap<u32, Mix>) -> Vec<Share> {
    let mut acc: Vec<Share> = Vec::new();
    let mut add = |site: String, w: f64| match acc.iter_mut().find(|a| a.site == site) {
        Some(a) => a.width += w,
        None => acc.push(Share { site, width: w }),
    };
    for &(s, c) in &f.terms {
        for (name, share) in origin_of(s, scope, origin) {
            add(name, c.abs() * share);
        }
    }
    if f.err > 0.0 {
        add("rounding".to_string(), f.err);
    }
    acc.sort_by(|a, b| b.width.total_cmp(&a.width).then(a.site.cmp(&b.site)));
    acc
}

#[cfg(test)]
#[path = "reach_tests.rs"]
mod tests;
