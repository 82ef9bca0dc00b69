//! Orders the work of one macro step from the connections and the FMUs' declared direct
//! feedthrough (ModelStructure `<Outputs>` `dependencies`; an absent attribute means the
//! output depends on every input, an output missing from `<Outputs>` is treated the same).
//!
//! * Propagation order: connection `c2` (from `B.o`) must be evaluated after `c1` (into `B.i`)
//!   when `B.o` depends directly on `B.i`. A cycle in that relation is an algebraic loop,
//!   reported with the cycle spelled out.
//! * Gauss–Seidel stepping order of the instances: a topological order of "A feeds B", where an
//!   edge into an instance is ignored when the instance's connected outputs do not depend
//!   directly on that input (so feedback loops through a state, like plant -> controller ->
//!   plant, are broken at the plant, which then steps first). Remaining ties are broken by
//!   file order.

use crate::check::{CheckedSystem, Connection};
use nsa_fmi2::description::{BaseType, ModelDescription};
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

fn c_type(b: BaseType) -> BaseType {
    match b {
        BaseType::Enumeration => BaseType::Integer,
        t => t,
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
    let key = |i: usize| (c[i].from.instance, c[i].to.instance, c_type(c[i].from.base));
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

/// The Gauss–Seidel stepping order of the instances (indices into `sys.instances`).
pub fn gauss_seidel_order(sys: &CheckedSystem) -> Vec<usize> {
    let n = sys.instances.len();
    // Edge a -> b when b has an input fed by a on which some connected output of b depends.
    let mut edges = vec![vec![false; n]; n];
    for c in &sys.connections {
        let b = c.to.instance;
        if c.from.instance == b {
            continue;
        }
        let md = &sys.instances[b].description;
        let feedthrough = sys
            .connections
            .iter()
            .filter(|o| o.from.instance == b)
            .any(|o| depends_directly(md, o.from.var_index, c.to.var_index));
        if feedthrough {
            edges[c.from.instance][b] = true;
        }
    }
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let ready = (0..n).find(|&b| !done[b] && (0..n).all(|a| done[a] || !edges[a][b]));
        // A cycle of feedthrough instances (only possible with an algebraic loop, which
        // `propagation_order` rejects, or via unconnected outputs): take file order.
        let pick = ready.unwrap_or_else(|| (0..n).find(|&b| !done[b]).unwrap_or(0));
        done[pick] = true;
        order.push(pick);
    }
    order
}
