//! PD gain optimisation: coarse grid, then Nelder–Mead, in log-gain space.
//!
//! The cost is supplied by the caller (the experiment crate runs the closed loop and returns the
//! RMS tracking error over the steady-state window plus penalties for saturation and
//! instability), so this module is plain derivative-free optimisation. Working in log space
//! keeps the gains positive and makes the simplex scale-free.

/// Result of a tuning run.
#[derive(Debug, Clone, PartialEq)]
pub struct TuneResult {
    /// Best parameters found (linear scale).
    pub best: Vec<f64>,
    /// Cost at `best`.
    pub cost: f64,
    /// Number of cost evaluations.
    pub evaluations: usize,
}

/// Nelder–Mead minimisation of `f` from `x0` with initial simplex offsets `step`.
pub fn nelder_mead<F: FnMut(&[f64]) -> f64>(
    mut f: F,
    x0: &[f64],
    step: &[f64],
    max_evals: usize,
    ftol: f64,
) -> TuneResult {
    let n = x0.len();
    let mut evals = 0usize;
    let mut eval = |x: &[f64], evals: &mut usize| {
        *evals += 1;
        let v = f(x);
        if v.is_finite() {
            v
        } else {
            f64::MAX
        }
    };
    let mut simplex: Vec<Vec<f64>> = vec![x0.to_vec()];
    for i in 0..n {
        let mut x = x0.to_vec();
        x[i] += step[i];
        simplex.push(x);
    }
    let mut values: Vec<f64> = simplex.iter().map(|x| eval(x, &mut evals)).collect();
    while evals < max_evals {
        let mut idx: Vec<usize> = (0..=n).collect();
        idx.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
        simplex = idx.iter().map(|&i| simplex[i].clone()).collect();
        values = idx.iter().map(|&i| values[i]).collect();
        if (values[n] - values[0]).abs() <= ftol * (values[0].abs() + 1e-30) {
            break;
        }
        let centroid: Vec<f64> = (0..n)
            .map(|j| simplex[..n].iter().map(|x| x[j]).sum::<f64>() / n as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            (0..n)
                .map(|j| centroid[j] + t * (simplex[n][j] - centroid[j]))
                .collect()
        };
        let xr = along(-1.0);
        let fr = eval(&xr, &mut evals);
        if fr < values[0] {
            let xe = along(-2.0);
            let fe = eval(&xe, &mut evals);
            if fe < fr {
                simplex[n] = xe;
                values[n] = fe;
            } else {
                simplex[n] = xr;
                values[n] = fr;
            }
        } else if fr < values[n - 1] {
            simplex[n] = xr;
            values[n] = fr;
        } else {
            let (xc, fc) = if fr < values[n] {
                let xc = along(-0.5);
                let fc = eval(&xc, &mut evals);
                (xc, fc)
            } else {
                let xc = along(0.5);
                let fc = eval(&xc, &mut evals);
                (xc, fc)
            };
            if fc < values[n].min(fr) {
                simplex[n] = xc;
                values[n] = fc;
            } else {
                // Shrink towards the best vertex.
                for i in 1..=n {
                    for j in 0..n {
                        simplex[i][j] = simplex[0][j] + 0.5 * (simplex[i][j] - simplex[0][j]);
                    }
                    values[i] = eval(&simplex[i], &mut evals);
                }
            }
        }
    }
    let best = (0..=n)
        .min_by(|&a, &b| values[a].total_cmp(&values[b]))
        .unwrap_or(0);
    TuneResult {
        best: simplex[best].clone(),
        cost: values[best],
        evaluations: evals,
    }
}

/// Tune positive gains: evaluate a log-spaced grid (`grid[i]` = candidate values of parameter
/// i, all combinations when `joint_grid` is false), start Nelder–Mead in log space from the best
/// grid point. Returns gains on the linear scale.
pub fn tune_positive<F: FnMut(&[f64]) -> f64>(
    mut cost: F,
    grid: &[Vec<f64>],
    max_evals: usize,
) -> TuneResult {
    let n = grid.len();
    let mut best: Option<(Vec<f64>, f64)> = None;
    let mut evals = 0usize;
    let total: usize = grid.iter().map(|g| g.len().max(1)).product();
    for k in 0..total {
        let mut rem = k;
        let x: Vec<f64> = grid
            .iter()
            .map(|g| {
                let i = rem % g.len().max(1);
                rem /= g.len().max(1);
                g.get(i).copied().unwrap_or(1.0)
            })
            .collect();
        let c = cost(&x);
        evals += 1;
        if c.is_finite() && best.as_ref().is_none_or(|(_, b)| c < *b) {
            best = Some((x, c));
        }
    }
    let (x0, _) = best.unwrap_or_else(|| {
        (
            grid.iter()
                .map(|g| g.first().copied().unwrap_or(1.0))
                .collect(),
            f64::MAX,
        )
    });
    let log0: Vec<f64> = x0.iter().map(|v| v.max(1e-12).ln()).collect();
    let step = vec![0.3; n];
    let res = nelder_mead(
        |lx| {
            let x: Vec<f64> = lx.iter().map(|v| v.exp()).collect();
            cost(&x)
        },
        &log0,
        &step,
        max_evals,
        1e-4,
    );
    TuneResult {
        best: res.best.iter().map(|v| v.exp()).collect(),
        cost: res.cost,
        evaluations: evals + res.evaluations,
    }
}
