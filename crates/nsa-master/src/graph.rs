//! Orders the work of one macro step from the connections and the FMUs' declared direct
//! feedthrough (ModelStructure `<Outputs>` `dependencies`; an absent attribute means the
//! output depends on every input, an output missing from `<Outputs>` is treated the same).
//!
//! * Propagation order: connection `c2` (from `B.o`) must be evaluated after `c1` (into `B.i`)
//!   when `B.o` depends directly on `B.i`. A cycle in that relation is an algebraic loop,
//!   reported with the cycle spelled out.
//! * Gauss–Seidel stepping order of the instances: a topological order of "A steps before B"
//!   (B then steps on A's output of `t_k+1`), remaining ties broken by file order. For each
//!   connection `A.o -> B.i` (A ≠ B), in this priority:
//!   1. `A.o` is a **sampled output** (`variability="discrete"` and depending directly on a
//!      connected input of A, like a sampled controller's `u_k = C(y_k)`): A before B. A
//!      sampled output is computed from the inputs of the sample instant `t_k` and, after
//!      `fmi2DoStep(t_k, h)`, holds `u_k` until new inputs are set, so B stepping after A still
//!      sees the value consistent with `t_k`.
//!   2. B **samples** `B.i` (a sampled output of B depends directly on it): no edge. A sampled
//!      controller stepping from `t_k` commits the sample of `t_k` from the inputs present at
//!      `fmi2DoStep`; it must not see `y_k+1` there, or its `u_k` is not the one the plant
//!      already used. (The former rule, which broke the loop plant -> controller -> plant at
//!      the plant and stepped it first, diverged that way on models/single-joint-tsm:
//!      |e| = 153 rad at 2 s against 9.5e-4 rad for Jacobi.) With rule 1 on the return path the
//!      controller steps first, samples `y_k`, and the plant steps on the held `u_k`: the
//!      monolithic loop `y_k = plant(t_k); u_k = C(y_k); plant.advance(h, u_k)` exactly.
//!   3. Otherwise, classic Gauss–Seidel: A before B when some connected output of B depends
//!      directly on `B.i` (continuous feedthrough: B's output at `t_k+1` then uses A's new
//!      value). Edges into inputs no connected output depends on are dropped (a loop of FMUs
//!      whose outputs depend only on their states steps in file order).
//!
//!   Why not key rule 1 on feedthrough alone: a *continuous* feedthrough FMU (a PI controller
//!   `u = -k_i x_c - k_p y`) read after its step mixes its new state with the old input, so
//!   stepping it first is no more consistent than stepping it last, and it would change the
//!   classic Gauss–Seidel recurrence of continuous pairs (plant first, then the controller on
//!   `y(t_k+1)`). Only the declared discrete variability says an output is held.

use crate::check::{CheckedSystem, Connection};
use nsa_fmi2::description::{ModelDescription, Variability};
use std::path::PathBuf;

/// An algebraic loop among the connections.
#[derive(Debug, thiserror::Error)]
#[error("{file}: algebraic loop (outputs depending directly on inputs in a cycle): {cycle}; this master does not iterate algebraic loops")]
pub struct AlgebraicLoop {
    pub file: PathBuf,
    pub cycle: String,
}

/// Whether output `out` (0-based var index) depends directly on input `inp`.
pub fn depends_directly(md: &ModelDescription, out: usize, inp: usize) -> bool {
    match md
        .model_structure
        .outputs
        .iter()
        .find(|u| u.index == out + 1)
    {
        None => true,
        Some(u) => match &u.dependencies {
            None => true,
            Some(list) => list.contains(&(inp + 1)),
        },
    }
}

/// Feeds relation between connections: `feeds[a]` = connections that must come after `a`.
fn feeds(sys: &CheckedSystem) -> Vec<Vec<usize>> {
    let c = &sys.connections;
    (0..c.len())
        .map(|a| {
            (0..c.len())
                .filter(|&b| {
                    c[a].to.instance == c[b].from.instance
                        && depends_directly(
                            &sys.instances[c[b].from.instance].description,
                            c[b].from.var_index,
                            c[a].to.var_index,
                        )
                })
                .collect()
        })
        .collect()
}

/// The propagation order of the connections (indices into `sys.connections`), grouping
/// connections with the same source instance, target instance and type next to each other
/// where the order allows it (they become one get/set batch).
pub fn propagation_order(sys: &CheckedSystem) -> Result<Vec<usize>, AlgebraicLoop> {
    let c = &sys.connections;
    let after = feeds(sys);
    let mut indeg = vec![0usize; c.len()];
    for list in &after {
        for &b in list {
            indeg[b] += 1;
        }
    }
    let key = |i: usize| {
        (
            c[i].from.instance,
            c[i].to.instance,
            c[i].from.base.c_type(),
        )
    };
    let mut done = vec![false; c.len()];
    let mut order = Vec::with_capacity(c.len());
    while order.len() < c.len() {
        let ready: Vec<usize> = (0..c.len())
            .filter(|&i| !done[i] && indeg[i] == 0)
            .collect();
        let Some(&first) = ready.first() else {
            return Err(AlgebraicLoop {
                file: sys.file.clone(),
                cycle: describe_cycle(sys, &after, &done),
            });
        };
        let pick = order
            .last()
            .and_then(|&l: &usize| ready.iter().copied().find(|&i| key(i) == key(l)))
            .unwrap_or(first);
        done[pick] = true;
        order.push(pick);
        for &b in &after[pick] {
            indeg[b] -= 1;
        }
    }
    Ok(order)
}

fn describe_cycle(sys: &CheckedSystem, after: &[Vec<usize>], done: &[bool]) -> String {
    // Walk from any remaining connection along remaining edges until a node repeats.
    let start = done.iter().position(|d| !d).unwrap_or(0);
    let mut path = vec![start];
    let mut cur = start;
    while let Some(&next) = after[cur].iter().find(|&&b| !done[b]) {
        if let Some(pos) = path.iter().position(|&p| p == next) {
            path.drain(..pos);
            break;
        }
        path.push(next);
        cur = next;
    }
    let conn = |i: usize| -> &Connection { &sys.connections[i] };
    let mut parts: Vec<String> = Vec::new();
    for (k, &i) in path.iter().enumerate() {
        parts.push(format!("{} -> {}", conn(i).from.name, conn(i).to.name));
        let next = path[(k + 1) % path.len()];
        parts.push(format!(
            "({} depends directly on {})",
            conn(next).from.name,
            conn(i).to.name
        ));
    }
    parts.join(" ")
}

/// Whether connected output `out` (0-based var index) of instance `inst` is a *sampled*
/// output: `variability="discrete"` and depending directly on at least one connected input of
/// its instance. Such an output (a sampled controller's held `u_k`) is computed from the inputs
/// of the sample instant and, after `fmi2DoStep`, holds that value until new inputs are set:
/// its value after the step is the one consistent with `t_k`.
fn is_sampled_output(sys: &CheckedSystem, inst: usize, out: usize) -> bool {
    let md = &sys.instances[inst].description;
    md.model_variables
        .get(out)
        .is_some_and(|v| v.variability == Variability::Discrete)
        && sys
            .connections
            .iter()
            .filter(|c| c.to.instance == inst)
            .any(|c| depends_directly(md, out, c.to.var_index))
}

/// Whether instance `inst` samples its input `inp`: some connected output of `inst` is a
/// sampled output ([`is_sampled_output`]) depending directly on `inp`.
fn samples_input(sys: &CheckedSystem, inst: usize, inp: usize) -> bool {
    let md = &sys.instances[inst].description;
    sys.connections
        .iter()
        .filter(|o| o.from.instance == inst)
        .any(|o| {
            is_sampled_output(sys, inst, o.from.var_index)
                && depends_directly(md, o.from.var_index, inp)
        })
}

/// The Gauss–Seidel stepping order of the instances (indices into `sys.instances`); the rule
/// is in the [module documentation](self).
pub fn gauss_seidel_order(sys: &CheckedSystem) -> Vec<usize> {
    let n = sys.instances.len();
    // edges[a][b]: a steps before b.
    let mut edges = vec![vec![false; n]; n];
    for c in &sys.connections {
        let (a, b) = (c.from.instance, c.to.instance);
        if a == b {
            continue;
        }
        let keep = if is_sampled_output(sys, a, c.from.var_index) {
            // Rule 1: the sampler steps first; b sees the held sample.
            true
        } else if samples_input(sys, b, c.to.var_index) {
            // Rule 2: a sampler must not see a's value of t_k+1 while stepping from t_k.
            false
        } else {
            // Rule 3: continuous feedthrough in b, classic Gauss–Seidel.
            let md = &sys.instances[b].description;
            sys.connections
                .iter()
                .filter(|o| o.from.instance == b)
                .any(|o| depends_directly(md, o.from.var_index, c.to.var_index))
        };
        if keep {
            edges[a][b] = true;
        }
    }
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let ready = (0..n).find(|&b| !done[b] && (0..n).all(|a| done[a] || !edges[a][b]));
        // A cycle of ordering edges (only possible with an algebraic loop, which
        // `propagation_order` rejects, via unconnected outputs, or between samplers feeding
        // each other): take file order.
        let pick = ready.unwrap_or_else(|| (0..n).find(|&b| !done[b]).unwrap_or(0));
        done[pick] = true;
        order.push(pick);
    }
    order
}
