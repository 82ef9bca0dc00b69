//! Order reduction of a state of affine forms (rigorous): keep the `keep` most important
//! generators, enclose the rest in a parallelotope of n new symbols.
//!
//! A state x̂ = c + G ε (+ private radii) over shared symbols has one generator g_s ∈ ℝⁿ per
//! symbol. Persistent symbols (parameters, initial state) are always kept. Of the others, the
//! `keep` with the largest score ‖W g‖₁ − ‖W g‖_∞ (Girard's measure of what boxing a generator
//! costs, in coordinates scaled by each component's total radius W = diag(1/rᵢ)) are kept; the
//! rest, with the private radii as axis generators, are boxed in a basis T:
//!
//! Σ g ε ⊆ { T diag(R) ε' } ⊕ residual,  R_i = Σ_g |(T⁻¹g)_i|,
//!
//! computed rigorously: ŷ = fl(T⁻¹ g) by any means, the residual g − Tŷ bounded by its f64
//! value plus the a-priori bound (n + 2)·2⁻⁵² (|g| + |T||ŷ|) of its evaluation, R rounded up,
//! and the rounding of the new generators fl(T_ki R_i) added to the residual. The residual
//! goes to the forms' private radii.
//!
//! The basis: [`Basis::Raw`] is T = I (an axis-aligned box); [`Basis::Pca`] takes T = W⁻¹U
//! with U the eigenvectors of the scaled discarded generators' Σ (W g)(W g)ᵀ, so that the box
//! is aligned with the directions the discarded set actually spans (the deflection f θ_r − θ_l
//! and the estimator errors are such directions; an axis box loses them).

use nalgebra::{DMatrix, SymmetricEigen};

use crate::certify::interval::next_up;
use crate::deployed::affine::{Form, Scope, U};

/// The parallelotope's basis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Basis {
    /// Axis-aligned box in the state's own coordinates.
    Raw,
    /// Principal axes of the discarded generators (scaled by the components' radii).
    Pca,
}

/// A generator: its symbol (None: a private radius) and its column.
struct Gen {
    sym: Option<u32>,
    col: Vec<f64>,
}

/// Reduce `forms` in place. Symbols below `persistent` are kept. Returns the new symbols
/// (one per basis direction with a non-zero radius) and the origin weights of each: for
/// every new symbol, the discarded generators' share of it (by symbol, `None` for the
/// private radii), for the bookkeeping of sites.
pub fn reduce(
    forms: &mut [Form],
    persistent: u32,
    keep: usize,
    basis: Basis,
    scope: &Scope,
) -> Result<Vec<(u32, Origin)>, String> {
    let n = forms.len();
    let gens = generators(forms, persistent);
    let scale: Vec<f64> = forms
        .iter()
        .map(|f| {
            // Radii below 1e-150 (rounding only, or none) would make W overflow.
            let r = f.radius();
            if r > 1e-150 && r.is_finite() {
                r
            } else {
                1.0
            }
        })
        .collect();
    if gens.iter().filter(|g| g.sym.is_some()).count() <= keep
        && gens.iter().all(|g| g.sym.is_some())
    {
        return Ok(Vec::new());
    }
    let score = |g: &Gen| {
        let (mut l1, mut linf) = (0.0f64, 0.0f64);
        for (v, s) in g.col.iter().zip(&scale) {
            let a = (v / s).abs();
            l1 += a;
            linf = linf.max(a);
        }
        l1 - linf
    };
    // Keep the `keep` largest-scoring symbols; ties broken by symbol number (deterministic).
    let mut order: Vec<usize> = (0..gens.len()).filter(|&j| gens[j].sym.is_some()).collect();
    order.sort_by(|&a, &b| {
        score(&gens[b])
            .total_cmp(&score(&gens[a]))
            .then(gens[a].sym.cmp(&gens[b].sym))
    });
    let mut kept = vec![false; gens.len()];
    for &j in order.iter().take(keep) {
        kept[j] = true;
    }
    let dropped: Vec<&Gen> = gens
        .iter()
        .enumerate()
        .filter(|(j, _)| !kept[*j])
        .map(|(_, g)| g)
        .collect();
    if dropped.is_empty() {
        return Ok(Vec::new());
    }
    // The basis T (columns) and its inverse applied to a generator.
    let (t, tinv) = basis_matrices(basis, &dropped, &scale);
    let gamma = (n as f64 + 2.0) * U * 1.01;
    let mut radius = vec![0.0f64; n];
    let mut residual = vec![0.0f64; n];
    let mut share: Vec<Origin> = vec![Vec::new(); n];
    for g in &dropped {
        let y: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|k| tinv[(i, k)] * g.col[k]).sum())
            .collect();
        for k in 0..n {
            let (mut ty, mut aty) = (0.0f64, 0.0f64);
            for i in 0..n {
                let p: f64 = t[(k, i)] * y[i];
                ty += p;
                aty += p.abs();
            }
            let rho = (g.col[k] - ty).abs() + gamma * (g.col[k].abs() + aty);
            residual[k] += rho;
        }
        for i in 0..n {
            let a = y[i].abs();
            radius[i] += a;
            if a > 0.0 {
                share[i].push((g.sym, a));
            }
        }
    }
    // Rebuild the forms: kept symbols, then one new symbol per direction.
    let kept_syms: Vec<u32> = gens
        .iter()
        .enumerate()
        .filter(|(j, _)| kept[*j])
        .filter_map(|(_, g)| g.sym)
        .collect();
    let mut kept_sorted = kept_syms.clone();
    kept_sorted.sort_unstable();
    for f in forms.iter_mut() {
        f.terms
            .retain(|&(s, _)| s < persistent || kept_sorted.binary_search(&s).is_ok());
        f.err = 0.0;
    }
    let mut created = Vec::new();
    let m = dropped.len() as f64;
    for i in 0..n {
        // R_i rounded up: a plain sum of m non-negative terms, then the factor for its error.
        let r = next_up(radius[i] * (1.0 + (m + 1.0) * U));
        if r == 0.0 {
            continue;
        }
        if !r.is_finite() {
            return Err("order reduction met a non-finite generator".into());
        }
        let sym = scope
            .new_symbol(SITE)
            .ok_or_else(|| scope.failure().unwrap_or_else(|| "symbol limit".into()))?;
        for (k, f) in forms.iter_mut().enumerate() {
            let v = t[(k, i)] * r;
            if v != 0.0 {
                f.terms.push((sym, v));
                residual[k] += (U * v).abs();
            }
        }
        created.push((sym, std::mem::take(&mut share[i])));
    }
    for (k, f) in forms.iter_mut().enumerate() {
        f.err = next_up(residual[k] * (1.0 + (m + 2.0 * n as f64) * U) + 1e-300);
    }
    Ok(created)
}

/// The generators of `forms`: one column per non-persistent symbol (ordered by symbol), then
/// one per non-zero private radius.
fn generators(forms: &[Form], persistent: u32) -> Vec<Gen> {
    let n = forms.len();
    let mut syms: Vec<u32> = forms
        .iter()
        .flat_map(|f| f.terms.iter().map(|t| t.0))
        .filter(|&s| s >= persistent)
        .collect();
    syms.sort_unstable();
    syms.dedup();
    let index = |s: u32| syms.binary_search(&s).ok();
    let mut gens: Vec<Gen> = syms
        .iter()
        .map(|&s| Gen {
            sym: Some(s),
            col: vec![0.0; n],
        })
        .collect();
    for (i, f) in forms.iter().enumerate() {
        for &(s, c) in &f.terms {
            if let Some(j) = index(s) {
                gens[j].col[i] = c;
            }
        }
    }
    for (i, f) in forms.iter().enumerate() {
        if f.err > 0.0 {
            let mut col = vec![0.0; n];
            col[i] = f.err;
            gens.push(Gen { sym: None, col });
        }
    }
    gens
}

/// The basis T of the new box's directions (columns, scaled by each component's radius) and
/// its approximate inverse (the residual of the reduction covers the approximation).
fn basis_matrices(basis: Basis, dropped: &[&Gen], scale: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = scale.len();
    match basis {
        Basis::Raw => (DMatrix::identity(n, n), DMatrix::identity(n, n)),
        Basis::Pca => {
            let mut s = DMatrix::<f64>::zeros(n, n);
            for g in dropped {
                let w: Vec<f64> = g.col.iter().zip(scale).map(|(v, s)| v / s).collect();
                for a in 0..n {
                    for b in 0..n {
                        s[(a, b)] += w[a] * w[b];
                    }
                }
            }
            let eig = SymmetricEigen::new(s);
            let u = eig.eigenvectors;
            let mut t = DMatrix::zeros(n, n);
            let mut tinv = DMatrix::zeros(n, n);
            for a in 0..n {
                for b in 0..n {
                    t[(a, b)] = scale[a] * u[(a, b)];
                    // T⁻¹ = Uᵀ W (U orthogonal up to rounding; the residual covers the rest).
                    tinv[(b, a)] = u[(a, b)] / scale[a];
                }
            }
            (t, tinv)
        }
    }
}

/// The discarded generators' shares of a new symbol: (symbol, None for a private radius;
/// weight).
pub type Origin = Vec<(Option<u32>, f64)>;

/// Site of the symbols the reduction creates.
pub const SITE: &str = "order reduction";
