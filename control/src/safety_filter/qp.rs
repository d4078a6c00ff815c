//! Hard-constraint mode (not in the paper): one QP per invocation, real-time-iteration style.
//!
//! The model is linearised along the warm-start roll-out (P_bar, x_bar; exact interval
//! Jacobians A_k, B_k), the state sensitivities S_{k,j} = d x_k / d P_j condensed
//! (S_{j+1,j} = B_j, S_{k+1,j} = A_k S_{k,j}), and the predicted yaw rate, slip ratios and
//! mean ax become affine in P. The QP in z = (P, t, s, a) (pressures, yaw-rate slacks,
//! slip slacks, ax slacks):
//!
//! ```text
//! min  closeness + smoothness (as in J) + w_yaw (t/R)^2 + w_slip ((s/K)^2 + s/K) + w_ax (a/A)^2   (means over k)
//! s.t. 0 <= P_kw <= p_max                            hard bounds
//!      |P_kw - P_(k-1)w| <= rate T                   hard rate limits (P_-1: applied last)
//!      |e_k(P)| <= tol + t_k,          t >= 0        tracking outside the tolerance, as J's hinge
//!      |kappa_kw(P)| <= kappa_lim + s_kw, s >= 0     linearised slip limits, softened by slacks
//!      |a_k(P)| <= ax_lim + a_k,       a >= 0        comfort limit, softened
//! ```
//!
//! The slip slacks carry a linear term besides the quadratic one (an exact penalty: where the
//! linearised limits can be met, they are). Always feasible (P = P_-1 with large slacks), so
//! a failure is numerical; the caller falls back. Solved by Clarabel (interior point).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use dynamics::{State, NX};

use super::loss::{mean_ax, Horizon, Weights, AX_SCALE, P_REF, SLIP_SCALE, YAW_RATE_SCALE};
use super::predict::{slip_ratios, Bx, Model};
use super::Prepared;

/// Settings of the QP mode.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QpSettings {
    /// Largest pressure rise or fall rate [bar/s] (hard).
    pub rate_limit: f64,
    /// Clarabel's iteration limit.
    pub max_iterations: u32,
}

impl Default for QpSettings {
    fn default() -> Self {
        QpSettings {
            rate_limit: 2000.0,
            max_iterations: 30,
        }
    }
}

/// The QP's solution and what it predicts.
#[derive(Clone, Debug)]
pub struct QpSolution {
    /// Pressures over the horizon.
    pub p: Vec<[f64; 4]>,
    /// Interior-point iterations.
    pub iterations: u32,
    /// The linearised slip ratios at the end of each interval for `p`.
    pub kappa: Vec<[f64; 4]>,
    /// The slip slacks.
    pub slack: Vec<[f64; 4]>,
}

/// Row builder for the constraint matrix (triplets) and its right-hand side.
struct Rows {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Rows {
    fn push(&mut self, entries: &[(usize, f64)], rhs: f64) {
        let r = self.b.len();
        for &(c, val) in entries {
            if val != 0.0 {
                self.i.push(r);
                self.j.push(c);
                self.v.push(val);
            }
        }
        self.b.push(rhs);
    }

    /// lo <= sum a_c z_c + off <= hi with slack column `slack` widening both sides:
    /// row  a z - slack <= hi - off, row -a z - slack <= off - lo.
    fn two_sided(&mut self, a: &[(usize, f64)], off: f64, lim: f64, slack: usize) {
        let mut up: Vec<(usize, f64)> = a.to_vec();
        up.push((slack, -1.0));
        self.push(&up, lim - off);
        let mut dn: Vec<(usize, f64)> = a.iter().map(|&(c, v)| (c, -v)).collect();
        dn.push((slack, -1.0));
        self.push(&dn, lim + off);
    }
}

/// Solves the QP around the roll-out of `pbar`. `None` if Clarabel does not report a
/// solution (or its answer is not finite).
#[allow(clippy::too_many_arguments)]
pub fn solve(
    m: &Model,
    prep: &Prepared,
    w: &Weights,
    h: &Horizon,
    x0: &State<f64>,
    pbar: &[[f64; 4]],
    p_max: f64,
    qs: &QpSettings,
) -> Option<QpSolution> {
    let n = pbar.len();
    let l = &m.layout;
    let lin = m.linearise(x0, &h.swa, pbar);
    // sensitivities S[k][j] = d x_k / d P_j, k = 1..N, j < k
    let mut sens: Vec<Vec<Bx>> = vec![Vec::new(); n + 1];
    for k in 1..=n {
        let mut row = Vec::with_capacity(k);
        for j in 0..k {
            row.push(if j == k - 1 {
                lin.b[j]
            } else {
                lin.a[k - 1] * sens[k - 1][j]
            });
        }
        sens[k] = row;
    }
    let nv = 10 * n;
    let ip = |k: usize, wh: usize| 4 * k + wh;
    let it = |k: usize| 4 * n + k;
    let is = |k: usize, wh: usize| 5 * n + 4 * k + wh;
    let ia = |k: usize| 9 * n + k;
    let inv_n = 1.0 / n as f64;

    // objective (upper triangle)
    let (mut hi, mut hj, mut hv) = (Vec::new(), Vec::new(), Vec::new());
    let mut q = vec![0.0; nv];
    let sa = w.ai * inv_n / (P_REF * P_REF);
    let ss = w.smooth * inv_n / (P_REF * P_REF);
    for k in 0..n {
        for wh in 0..4 {
            let c = ip(k, wh);
            let diag = 2.0 * sa + 2.0 * ss + if k + 1 < n { 2.0 * ss } else { 0.0 };
            hi.push(c);
            hj.push(c);
            hv.push(diag);
            q[c] -= 2.0 * sa * h.ai[wh];
            if k == 0 {
                q[c] -= 2.0 * ss * h.previous[wh];
            } else {
                hi.push(ip(k - 1, wh));
                hj.push(c);
                hv.push(-2.0 * ss);
            }
        }
        let sy = 2.0 * w.yaw * inv_n / (YAW_RATE_SCALE * YAW_RATE_SCALE);
        hi.push(it(k));
        hj.push(it(k));
        hv.push(sy.max(1e-9));
        let sk = w.slip * inv_n / (SLIP_SCALE * SLIP_SCALE);
        for wh in 0..4 {
            hi.push(is(k, wh));
            hj.push(is(k, wh));
            hv.push((2.0 * sk).max(1e-9));
            q[is(k, wh)] += sk * SLIP_SCALE;
        }
        let sx = 2.0 * w.ax * inv_n / (AX_SCALE * AX_SCALE);
        hi.push(ia(k));
        hj.push(ia(k));
        hv.push(sx.max(1e-9));
    }

    let mut rows = Rows {
        i: Vec::new(),
        j: Vec::new(),
        v: Vec::new(),
        b: Vec::new(),
    };
    let rate = qs.rate_limit * h.interval;
    for k in 0..n {
        for wh in 0..4 {
            let c = ip(k, wh);
            rows.push(&[(c, 1.0)], p_max);
            rows.push(&[(c, -1.0)], 0.0);
            if k == 0 {
                rows.push(&[(c, 1.0)], rate + h.previous[wh]);
                rows.push(&[(c, -1.0)], rate - h.previous[wh]);
            } else {
                let cp = ip(k - 1, wh);
                rows.push(&[(c, 1.0), (cp, -1.0)], rate);
                rows.push(&[(c, -1.0), (cp, 1.0)], rate);
            }
        }
    }
    // affine output y(P) = y_bar + sum_j g_j (P_j - P_bar_j): entries and offset
    let affine = |grad: &dyn Fn(&Bx) -> [f64; 4], k: usize, ybar: f64| {
        let mut e = Vec::with_capacity(4 * k);
        let mut off = ybar;
        for (j, s) in sens[k].iter().enumerate() {
            let g = grad(s);
            for wh in 0..4 {
                e.push((ip(j, wh), g[wh]));
                off -= g[wh] * pbar[j][wh];
            }
        }
        (e, off)
    };
    let mut kappa_rows: Vec<[(Vec<(usize, f64)>, f64); 4]> = Vec::with_capacity(n);
    for k in 0..n {
        let xe = &lin.x[k + 1];
        // yaw rate
        let (e, off) = affine(
            &|s: &Bx| std::array::from_fn(|c| s[(l.r, c)]),
            k + 1,
            xe[l.r],
        );
        rows.two_sided(&e, off - h.target[k], w.yaw_tolerance, it(k));
        rows.push(&[(it(k), -1.0)], 0.0);
        // slip ratios
        let (kap, dk) = slip_ratios(&prep.p4, l, xe, h.swa[k]);
        let kr: [(Vec<(usize, f64)>, f64); 4] = std::array::from_fn(|wh| {
            let dkw: &[f64; NX] = &dk[wh];
            affine(
                &|s: &Bx| std::array::from_fn(|c| (0..NX).map(|i| dkw[i] * s[(i, c)]).sum()),
                k + 1,
                kap[wh],
            )
        });
        for (wh, (e, off)) in kr.iter().enumerate() {
            rows.two_sided(e, *off, w.slip_limit(wh), is(k, wh));
            rows.push(&[(is(k, wh), -1.0)], 0.0);
        }
        kappa_rows.push(kr);
        // mean ax over interval k: depends on x_k and x_{k+1}
        let (a, d0, d1) = mean_ax(l, &lin.x[k], xe, h.interval);
        let idx = [l.vx, l.vy, l.r];
        let (mut e, mut off) = affine(
            &|s: &Bx| std::array::from_fn(|c| (0..3).map(|i| d1[i] * s[(idx[i], c)]).sum()),
            k + 1,
            a,
        );
        if k > 0 {
            let (e0, off0) = affine(
                &|s: &Bx| std::array::from_fn(|c| (0..3).map(|i| d0[i] * s[(idx[i], c)]).sum()),
                k,
                0.0,
            );
            e.extend(e0);
            off += off0;
        }
        rows.two_sided(&e, off, w.ax_limit, ia(k));
        rows.push(&[(ia(k), -1.0)], 0.0);
    }

    let nrows = rows.b.len();
    let hm = CscMatrix::new_from_triplets(nv, nv, hi, hj, hv);
    let am = CscMatrix::new_from_triplets(nrows, nv, rows.i, rows.j, rows.v);
    let cones = [SupportedConeT::NonnegativeConeT(nrows)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(qs.max_iterations)
        .build()
        .ok()?;
    let mut solver = DefaultSolver::new(&hm, &q, &am, &rows.b, &cones, settings).ok()?;
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) || sol.x.iter().any(|v| !v.is_finite())
    {
        return None;
    }
    let z = &sol.x;
    let p: Vec<[f64; 4]> = (0..n)
        .map(|k| std::array::from_fn(|wh| z[ip(k, wh)].clamp(0.0, p_max)))
        .collect();
    let kappa = kappa_rows
        .iter()
        .map(|kr| {
            std::array::from_fn(|wh| {
                let (e, off) = &kr[wh];
                off + e.iter().map(|&(c, v)| v * z[c]).sum::<f64>()
            })
        })
        .collect();
    let slack = (0..n)
        .map(|k| std::array::from_fn(|wh| z[is(k, wh)]))
        .collect();
    Some(QpSolution {
        p,
        iterations: sol.iterations,
        kappa,
        slack,
    })
}
