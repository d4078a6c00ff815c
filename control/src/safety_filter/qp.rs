//! Hard-constraint mode (not in the paper): one QP per invocation, real-time-iteration style.
//!
//! The model is linearised along the warm-start roll-out (P_bar, x_bar) and condensed: the
//! exact sensitivities d x_k / d P_b of the states to the block pressures (the offset of
//! the warm start from them, or by a direction of its own when the warm start is not
//! constant over the blocks) by forward-mode dual numbers through the model
//! ([`Model::sensitivities`]; the same as chaining the interval Jacobians A_k, B_k,
//! S_{k+1} = A_k S_k + B_k dQ_k, to rounding, without the state-sized matrix products), so
//! the predicted yaw rate, slip ratios and mean ax are affine in
//! P. Move blocking keeps the QP small: `blocks` distinct pressure vectors (default 2: the
//! applied interval, and one for the rest of the horizon). The QP in
//! z = (P_b, t_k, s_w, a) (block pressures, yaw-rate slacks per interval, slip slacks per
//! wheel, one ax slack):
//!
//! ```text
//! min  closeness + smoothness (J's terms over the intervals) + w_yaw mean_k (t_k/R)^2
//!      + w_slip sum_w ((s_w/K)^2 + s_w/K) + w_ax (a/A)^2
//! s.t. 0 <= P_bw <= p_max                                hard bounds
//!      |P_bw - P_(b-1)w| <= rate T                       hard rate limits (P_-1: applied last)
//!      |e_k(P)| <= tol + t_k,  t_k >= 0                  tracking outside the tolerance, as J
//!      kappa_kw(P) >= -kappa_lim,axle - s_w,  s_w >= 0   linearised slip limits, softened
//!      a_k(P) >= -ax_lim - a,  a >= 0                    comfort limit, softened
//! ```
//!
//! The tracking, slip and ax rows (and the t_k) are those of the intervals k = d..N-1 P
//! acts on: over a dead time of d intervals in the hydraulics nothing depends on P, so those
//! terms are constants (and an unavoidable violation there must not widen the shared slip
//! and ax slacks of the rest). Block 0's bounds and rate limit are one interval
//! [max(0, P_-1 - rate T), min(p_max, P_-1 + rate T)].
//!
//! Screening (exact): the bounds and rate limits confine each block's pressures to a box
//! around the pressures applied last (block 0 within rate T of them, each further block
//! within rate T of the one before, all in [0, p_max]). A tracking, slip or ax row whose
//! left side cannot exceed its right side anywhere in that box holds with a zero slack for
//! every P the QP allows, so it is left out, and so is a slack no row is left with (its cost
//! makes it zero at the optimum), and a bound the rate limit already implies. The solution
//! is the same QP's; the QP Clarabel sees has the rows that can be active, usually a few
//! (bench_safety_filter: 97 % of the model rows left out, 10.7 -> 5.6 interior-point
//! iterations). Its sparsity pattern then depends on which rows are left; [`QpCache`] keeps
//! a solver for each of the last few patterns.
//!
//! Brakes only make slip ratios and ax negative, so the braking side is the one constrained.
//! The slip slacks carry a linear term besides the quadratic one (an exact penalty: where
//! the linearised limits can be met, they are). Always feasible (P = P_-1 with large slacks),
//! so a failure is numerical and the caller falls back. Solved by Clarabel (interior point).
//! The applied pressures are those of block 0; the cost and predicted slip the filter reports
//! come from the nonlinear roll-out of the solution, as in the gradient mode.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use dynamics::{State, NX};

use super::gradient::fixed_prefix;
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
    /// Clarabel's duality-gap and feasibility tolerances (absolute and relative). J is of
    /// order 1e-4..1e-2 and a pressure error of 1 bar costs about 1e-5 in it, so the default
    /// 1e-5 leaves about 0.1 bar on a wheel at a bound (1e-4 left 0.3-0.5 bar).
    pub tolerance: f64,
    /// Move blocking: the number of distinct pressure vectors over the horizon (interval 0,
    /// ..., the last block holding the rest); the horizon length gives full freedom.
    pub blocks: usize,
}

impl Default for QpSettings {
    fn default() -> Self {
        QpSettings {
            rate_limit: 2000.0,
            max_iterations: 30,
            tolerance: 1e-5,
            blocks: 2,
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
    /// The linearised slip ratios at the end of each interval for `p` (over the dead time,
    /// where P does not act, the predicted ones).
    pub kappa: Vec<[f64; 4]>,
    /// The slip slacks (of the intervals P acts on, after the dead time).
    pub slack: Vec<[f64; 4]>,
    /// The size of the QP Clarabel solved (after the screening): variables and rows.
    pub size: (usize, usize),
}

/// An affine function of the QP variables: (column, coefficient) entries and an offset.
type Affine = (Vec<(usize, f64)>, f64);

/// Row builder for the constraint matrix (triplets) and its right-hand side.
#[derive(Default)]
struct Rows {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Rows {
    fn push(&mut self, entries: &[(usize, f64)], rhs: f64) {
        let r = self.b.len();
        // zeros are kept: the sparsity pattern depends only on the problem's size, so a
        // cached solver can take the next invocation's values
        for &(c, val) in entries {
            self.i.push(r);
            self.j.push(c);
            self.v.push(val);
        }
        self.b.push(rhs);
    }

    /// The rows of `other` after these.
    fn append(&mut self, other: Rows) {
        let r0 = self.b.len();
        self.i.extend(other.i.iter().map(|r| r + r0));
        self.j.extend(other.j);
        self.v.extend(other.v);
        self.b.extend(other.b);
    }
}

/// The block of interval `k` with `blocks` blocks: interval 0 alone, ..., the last block
/// holding the rest of the horizon (move blocking).
pub fn block_of(k: usize, blocks: usize) -> usize {
    k.min(blocks - 1)
}

/// Clarabel solvers kept between invocations, one per sparsity pattern met recently (most
/// recent first, at most [`CACHED_PATTERNS`]): when the next QP has a pattern met before,
/// its data are updated in place instead of building a new solver (saves the setup: symbolic
/// factorisation, ordering, equilibration). The pattern is the horizon, the blocks and which
/// constraint rows the screening kept (see [`solve_cached`]), so a few patterns recur. Not part
/// of the filter's state: cloning or deserialising gives an empty cache.
#[derive(Default)]
pub struct QpCache {
    entries: Vec<CachedSolver>,
}

/// How many sparsity patterns [`QpCache`] keeps a solver for.
pub const CACHED_PATTERNS: usize = 8;

struct CachedSolver {
    /// Where the triplets of its matrices go (and the triplets' pattern, its key).
    assembly: Assembly,
    settings_key: (u32, u64),
    solver: DefaultSolver<f64>,
}

/// The compressed-column structure of the objective's upper triangle and the constraint
/// matrix for one triplet pattern, and where each triplet goes (repeated entries add up).
struct Assembly {
    /// The triplets' rows and columns: objective, constraints.
    key: (Vec<usize>, Vec<usize>, Vec<usize>, Vec<usize>),
    h: Compressed,
    a: Compressed,
}

struct Compressed {
    m: usize,
    n: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    /// Triplet t goes to `nzval[map[t]]`.
    map: Vec<usize>,
}

impl Compressed {
    fn new(m: usize, n: usize, i: &[usize], j: &[usize]) -> Self {
        let mut order: Vec<usize> = (0..i.len()).collect();
        order.sort_unstable_by_key(|&t| (j[t], i[t]));
        let mut colptr = vec![0; n + 1];
        let mut rowval = Vec::with_capacity(i.len());
        let mut map = vec![0; i.len()];
        let mut last: Option<(usize, usize)> = None;
        for &t in &order {
            if last != Some((j[t], i[t])) {
                rowval.push(i[t]);
                colptr[j[t] + 1] += 1;
                last = Some((j[t], i[t]));
            }
            map[t] = rowval.len() - 1;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        Compressed {
            m,
            n,
            colptr,
            rowval,
            map,
        }
    }

    fn matrix(&self, v: &[f64]) -> CscMatrix<f64> {
        let mut nz = vec![0.0; self.rowval.len()];
        for (&t, &x) in self.map.iter().zip(v) {
            nz[t] += x;
        }
        CscMatrix::new(self.m, self.n, self.colptr.clone(), self.rowval.clone(), nz)
    }
}

impl Assembly {
    fn new(
        nv: usize,
        nrows: usize,
        hi: &[usize],
        hj: &[usize],
        ai: &[usize],
        aj: &[usize],
    ) -> Self {
        Assembly {
            key: (hi.to_vec(), hj.to_vec(), ai.to_vec(), aj.to_vec()),
            h: Compressed::new(nv, nv, hi, hj),
            a: Compressed::new(nrows, nv, ai, aj),
        }
    }

    /// The objective and constraint matrices with the triplets' values `hv`, `av`.
    fn matrices(&self, hv: &[f64], av: &[f64]) -> (CscMatrix<f64>, CscMatrix<f64>) {
        (self.h.matrix(hv), self.a.matrix(av))
    }
}

impl Clone for QpCache {
    fn clone(&self) -> Self {
        QpCache::default()
    }
}

impl std::fmt::Debug for QpCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "QpCache({} solvers)", self.entries.len())
    }
}

impl PartialEq for QpCache {
    fn eq(&self, _: &Self) -> bool {
        true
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
    let prefix = fixed_prefix(m, h, x0, pbar);
    solve_cached(
        m,
        prep,
        w,
        h,
        &prefix,
        pbar,
        p_max,
        qs,
        &mut QpCache::default(),
    )
}

/// [`solve`] the long way: without the screening (every row and slack in the QP), the
/// offset of the warm start by its own sensitivity direction.
#[cfg(test)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve_unscreened(
    m: &Model,
    prep: &Prepared,
    w: &Weights,
    h: &Horizon,
    x0: &State<f64>,
    pbar: &[[f64; 4]],
    p_max: f64,
    qs: &QpSettings,
) -> Option<QpSolution> {
    let prefix = fixed_prefix(m, h, x0, pbar);
    let mut cache = QpCache::default();
    solve_screened(m, prep, w, h, &prefix, pbar, p_max, qs, &mut cache, false)
}

/// [`solve`] from the states x_0..x_s of the intervals the decision cannot change
/// ([`fixed_prefix`]), with a solver kept in `cache` between calls.
#[allow(clippy::too_many_arguments)]
pub fn solve_cached(
    m: &Model,
    prep: &Prepared,
    w: &Weights,
    h: &Horizon,
    prefix: &[[f64; NX]],
    pbar: &[[f64; 4]],
    p_max: f64,
    qs: &QpSettings,
    cache: &mut QpCache,
) -> Option<QpSolution> {
    solve_screened(m, prep, w, h, prefix, pbar, p_max, qs, cache, true)
}

/// [`solve_cached`] with the screening of rows that cannot be active and the offset from the
/// block sensitivities (`screen`), or the long way (every row, the offset by its own
/// direction: the same solution, for the test that says so).
#[allow(clippy::too_many_arguments)]
fn solve_screened(
    m: &Model,
    prep: &Prepared,
    w: &Weights,
    h: &Horizon,
    prefix: &[[f64; NX]],
    pbar: &[[f64; 4]],
    p_max: f64,
    qs: &QpSettings,
    cache: &mut QpCache,
    screen: bool,
) -> Option<QpSolution> {
    let n = pbar.len();
    let nb = qs.blocks.clamp(1, n);
    let l = &m.layout;
    // the model is driven by the wheel pressures Q = Q0 + L P (brake hydraulics,
    // super::actuator; L = identity without them); Q_0..Q_(s-1) do not depend on P (rows of
    // L zero), so the sensitivities start at interval s
    let qbar = h.actuator.wheel_pressures(pbar);
    let lm = h.actuator.sensitivity(n);
    // mult[j][b] = sum over the intervals i of block b of L_ji; lp[j] = (L P_bar)_j
    let mult: Vec<Vec<f64>> = lm
        .iter()
        .map(|row| {
            let mut v = vec![0.0; nb];
            for (i, c) in row.iter().enumerate() {
                v[block_of(i, nb)] += c;
            }
            v
        })
        .collect();
    let lp: Vec<[f64; 4]> = lm
        .iter()
        .map(|row| std::array::from_fn(|w| row.iter().zip(pbar).map(|(c, p)| c * p[w]).sum()))
        .collect();
    // the warm start's roll-out and its block sensitivities G[k][b] = d x_k / d P_b (the
    // directions d Q_j / d P_bw = mult[j][b] on wheel w) and the offsets
    // shift[k] = sum_j d x_k / d Q_j (L P_bar)_j (the direction d Q_j = (L P_bar)_j), by
    // forward-mode dual numbers through the model from `start` on (Model::sensitivities; zero
    // up to `start`: mult[j], lp[j] = 0 for j < start)
    let start = prefix.len() - 1;
    let mut dq: Vec<Vec<[f64; 4]>> = Vec::with_capacity(4 * nb + 1);
    for b in 0..nb {
        for wh in 0..4 {
            dq.push(
                mult.iter()
                    .map(|mj| {
                        let mut v = [0.0; 4];
                        v[wh] = mj[b];
                        v
                    })
                    .collect(),
            );
        }
    }
    // a warm start constant over each block (the shifted blocked solution, the AI proposal:
    // always, in practice) has L P_bar = sum_b mult[.][b] P_bar_b, so shift[k] =
    // sum_b G[k][b] P_bar_b without its own direction
    // (the reference path, `screen` off, takes the offset's own direction)
    let blocked = screen && (0..n).all(|k| pbar[k] == pbar[block_of(k, nb)]);
    if !blocked {
        dq.push(lp);
    }
    let sens = m.sensitivities(prefix, &h.swa, &qbar, &dq);
    let g: Vec<Vec<Bx>> = (0..=n)
        .map(|k| {
            (0..nb)
                .map(|b| Bx::from_fn(|i, wh| sens.d[4 * b + wh][k][i]))
                .collect()
        })
        .collect();
    let shift: Vec<[f64; NX]> = if blocked {
        g.iter()
            .map(|gk| {
                std::array::from_fn(|i| {
                    (0..nb)
                        .map(|b| (0..4).map(|wh| gk[b][(i, wh)] * pbar[b][wh]).sum::<f64>())
                        .sum()
                })
            })
            .collect()
    } else {
        sens.d[4 * nb].clone()
    };
    let xs = &sens.x;
    // variables: block pressures, yaw-rate slacks per interval from `start` on, slip slacks
    // per wheel, ax slack; the intervals before `start` (the dead time) do not depend on P:
    // their terms are constants and they get no rows (an unavoidable violation there must
    // not widen the shared slip and ax slacks of the intervals P acts on)
    let nk = n - start;
    let ip = |b: usize, wh: usize| 4 * b + wh;
    let it = |k: usize| 4 * nb + k - start;
    let is = |wh: usize| 4 * nb + nk + wh;
    let ia = 4 * nb + nk + 4;
    let nv = ia + 1;
    let inv_n = 1.0 / n as f64;
    let count: Vec<f64> = (0..nb)
        .map(|b| (0..n).filter(|&k| block_of(k, nb) == b).count() as f64)
        .collect();

    // objective (upper triangle)
    let (mut hi, mut hj, mut hv) = (Vec::new(), Vec::new(), Vec::new());
    let diag = |c: usize, v: f64, hi: &mut Vec<usize>, hj: &mut Vec<usize>, hv: &mut Vec<f64>| {
        hi.push(c);
        hj.push(c);
        hv.push(v.max(1e-9));
    };
    let mut q = vec![0.0; nv];
    let sa = w.ai * inv_n / (P_REF * P_REF);
    let ss = w.smooth * inv_n / (P_REF * P_REF);
    for (b, &count_b) in count.iter().enumerate() {
        for wh in 0..4 {
            let c = ip(b, wh);
            // closeness over the block's intervals; smoothness at its first interval (to the
            // previous block, or to the pressures applied last) and at the next block's
            let next = if b + 1 < nb { 2.0 * ss } else { 0.0 };
            diag(
                c,
                2.0 * sa * count_b + 2.0 * ss + next,
                &mut hi,
                &mut hj,
                &mut hv,
            );
            q[c] -= 2.0 * sa * count_b * h.ai[wh];
            if b == 0 {
                q[c] -= 2.0 * ss * h.previous[wh];
            } else {
                hi.push(ip(b - 1, wh));
                hj.push(c);
                hv.push(-2.0 * ss);
            }
        }
    }
    let sy = 2.0 * w.yaw * inv_n / (YAW_RATE_SCALE * YAW_RATE_SCALE);
    for k in start..n {
        diag(it(k), sy, &mut hi, &mut hj, &mut hv);
    }
    let sk = w.slip / (SLIP_SCALE * SLIP_SCALE);
    for wh in 0..4 {
        diag(is(wh), 2.0 * sk, &mut hi, &mut hj, &mut hv);
        q[is(wh)] += sk * SLIP_SCALE;
    }
    diag(
        ia,
        2.0 * w.ax / (AX_SCALE * AX_SCALE),
        &mut hi,
        &mut hj,
        &mut hv,
    );

    let rate = qs.rate_limit * h.interval;
    // the box the bounds and rate limits imply for each block's pressures: block 0 within the
    // rate of the pressures applied last, each further block within the rate of the one
    // before, all within [0, p_max]
    let mut lo = vec![[0.0; 4]; nb];
    let mut up = vec![[0.0; 4]; nb];
    for wh in 0..4 {
        let prev = h.previous[wh];
        lo[0][wh] = (prev - rate).max(0.0);
        up[0][wh] = p_max.min(prev + rate);
        for b in 1..nb {
            lo[b][wh] = (lo[b - 1][wh] - rate).max(0.0);
            up[b][wh] = (up[b - 1][wh] + rate).min(p_max);
        }
    }
    let mut rows = Rows::default();
    for b in 0..nb {
        for wh in 0..4 {
            let c = ip(b, wh);
            if b == 0 {
                // the bounds and the rate limit from the pressure applied last, intersected
                rows.push(&[(c, 1.0)], up[0][wh]);
                rows.push(&[(c, -1.0)], -lo[0][wh]);
            } else {
                // a bound the rate limit from the previous block implies is left out
                let cp = ip(b - 1, wh);
                if !screen || up[b - 1][wh] + rate > p_max {
                    rows.push(&[(c, 1.0)], p_max);
                }
                if !screen || lo[b - 1][wh] - rate < 0.0 {
                    rows.push(&[(c, -1.0)], 0.0);
                }
                rows.push(&[(c, 1.0), (cp, -1.0)], rate);
                rows.push(&[(c, -1.0), (cp, 1.0)], rate);
            }
        }
    }
    // the rows of the model's outputs, screened: a row sum_c e_c P_c - slack <= rhs whose
    // left side cannot exceed rhs anywhere in the box (the largest of e_c lo_c, e_c up_c
    // summed) holds for every P the other rows allow, with a zero slack: it is left out, and
    // a slack no row is left with is left out too (its cost makes it zero at the optimum).
    // The QP's solution is the same; its size is that of the rows that can be active
    // (usually a few: the rate limit keeps P within a few bar of the pressures applied last).
    let mut model_rows = Rows::default();
    let mut used = vec![false; nv];
    let mut screened = |e: &[(usize, f64)], slack: usize, rhs: f64| {
        let most: f64 = e
            .iter()
            .map(|&(c, v)| {
                let (b, wh) = (c / 4, c % 4);
                (v * lo[b][wh]).max(v * up[b][wh])
            })
            .sum();
        // a row at the edge of the box is kept (rounding)
        if screen && most.is_finite() && most < rhs - 1e-12 * (1.0 + rhs.abs()) {
            return;
        }
        let mut entries = e.to_vec();
        entries.push((slack, -1.0));
        model_rows.push(&entries, rhs);
        used[slack] = true;
    };
    // an output y = c^T x_k, affine in the block pressures: (entries, offset)
    let affine = |c: &[(usize, f64)], k: usize, ybar: f64| {
        let mut e = Vec::with_capacity(4 * nb);
        let mut off = ybar;
        for &(i, ci) in c {
            off -= ci * shift[k][i];
        }
        for (b, gb) in g[k].iter().enumerate() {
            for wh in 0..4 {
                let v: f64 = c.iter().map(|&(i, ci)| ci * gb[(i, wh)]).sum();
                e.push((ip(b, wh), v));
            }
        }
        (e, off)
    };
    let neg =
        |e: &[(usize, f64)]| -> Vec<(usize, f64)> { e.iter().map(|&(c, v)| (c, -v)).collect() };
    let mut kappa_rows: Vec<[Affine; 4]> = Vec::with_capacity(n);
    for k in 0..n {
        let xe = &xs[k + 1];
        let acts = k >= start;
        // yaw rate, two-sided around the target with the tolerance:
        // e - t <= tol - off', -e - t <= tol + off' (off' = off - target)
        if acts {
            let (e, off) = affine(&[(l.r, 1.0)], k + 1, xe[l.r]);
            let off = off - h.target[k];
            screened(&e, it(k), w.yaw_tolerance - off);
            screened(&neg(&e), it(k), w.yaw_tolerance + off);
        }
        // slip ratios: brakes only make them negative, so the braking side is the constraint
        // kappa >= -lim - s
        let (kap, dk) = slip_ratios(&prep.p4, l, xe, h.swa[k]);
        let kr: [Affine; 4] = std::array::from_fn(|wh| {
            let c: Vec<(usize, f64)> = (0..NX)
                .filter(|&i| dk[wh][i] != 0.0)
                .map(|i| (i, dk[wh][i]))
                .collect();
            affine(&c, k + 1, kap[wh])
        });
        kappa_rows.push(kr);
        if !acts {
            continue;
        }
        for (wh, (e, off)) in kappa_rows[k].iter().enumerate() {
            screened(&neg(e), is(wh), w.slip_limit(wh) + off);
        }
        // mean ax over interval k (x_k and x_{k+1}); brakes decelerate: a >= -lim - slack
        let (a, d0, d1) = mean_ax(l, &xs[k], xe, h.interval);
        let idx = [l.vx, l.vy, l.r];
        let c1: Vec<(usize, f64)> = (0..3).map(|i| (idx[i], d1[i])).collect();
        let (mut e, mut off) = affine(&c1, k + 1, a);
        if k > 0 {
            let c0: Vec<(usize, f64)> = (0..3).map(|i| (idx[i], d0[i])).collect();
            let (e0, off0) = affine(&c0, k, 0.0);
            for (x, y) in e.iter_mut().zip(e0) {
                x.1 += y.1;
            }
            off += off0;
        }
        screened(&neg(&e), ia, w.ax_limit + off);
    }
    // the variables left: every block pressure, the slacks of the rows left
    for u in used.iter_mut().take(4 * nb) {
        *u = true;
    }
    let mut col = vec![usize::MAX; nv];
    let mut kept = 0;
    for (c, u) in used.iter().enumerate() {
        if *u {
            col[c] = kept;
            kept += 1;
        }
    }
    // (t_k >= 0 and a >= 0 would hold at the optimum without their rows, their cost being
    // purely quadratic; without them Clarabel's answers at the tolerance were worse: a
    // cornering test's passive wheels got 0.25 bar instead of about 0)
    for (c, _) in used.iter().enumerate().skip(4 * nb).filter(|(_, &u)| u) {
        rows.push(&[(c, -1.0)], 0.0);
    }
    rows.append(model_rows);
    let remap = |v: &mut Vec<usize>| v.iter_mut().for_each(|c| *c = col[*c]);
    remap(&mut rows.j);
    let keep: Vec<bool> = hi
        .iter()
        .zip(&hj)
        .map(|(&a, &b)| used[a] && used[b])
        .collect();
    let pick = |v: &[usize]| -> Vec<usize> {
        v.iter()
            .zip(&keep)
            .filter(|(_, &k)| k)
            .map(|(&c, _)| col[c])
            .collect()
    };
    let (hi, hj) = (pick(&hi), pick(&hj));
    let hv: Vec<f64> = hv
        .iter()
        .zip(&keep)
        .filter(|(_, &k)| k)
        .map(|(&v, _)| v)
        .collect();
    let q: Vec<f64> = q
        .iter()
        .zip(&used)
        .filter(|(_, &u)| u)
        .map(|(&v, _)| v)
        .collect();

    let nrows = rows.b.len();
    let cones = [SupportedConeT::NonnegativeConeT(nrows)];
    let settings_key = (qs.max_iterations, qs.tolerance.to_bits());
    // a solver for this pattern from the cache (moved to the front), or a new one
    let found = cache.entries.iter().position(|c| {
        c.settings_key == settings_key
            && c.assembly.key.0 == hi
            && c.assembly.key.1 == hj
            && c.assembly.key.2 == rows.i
            && c.assembly.key.3 == rows.j
    });
    if let Some(i) = found {
        let mut c = cache.entries.remove(i);
        let (hm, am) = c.assembly.matrices(&hv, &rows.v);
        let updated = c.solver.update_P(&hm.nzval).is_ok()
            && c.solver.update_A(&am.nzval).is_ok()
            && c.solver.update_q(&q).is_ok()
            && c.solver.update_b(&rows.b).is_ok();
        if !updated {
            return None;
        }
        cache.entries.insert(0, c);
    } else {
        let assembly = Assembly::new(kept, nrows, &hi, &hj, &rows.i, &rows.j);
        let (hm, am) = assembly.matrices(&hv, &rows.v);
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(qs.max_iterations)
            .tol_gap_abs(qs.tolerance)
            .tol_gap_rel(qs.tolerance)
            .tol_feas(qs.tolerance)
            .tol_ktratio(qs.tolerance.sqrt().min(1e-3))
            // data updates need presolve off; iterative refinement took a third of the solve
            // time (bench_safety_filter) with the same iterations and answers within tolerance
            .presolve_enable(false)
            .iterative_refinement_enable(false)
            .build()
            .ok()?;
        let solver = DefaultSolver::new(&hm, &q, &am, &rows.b, &cones, settings).ok()?;
        cache.entries.insert(
            0,
            CachedSolver {
                assembly,
                settings_key,
                solver,
            },
        );
        cache.entries.truncate(CACHED_PATTERNS);
    }
    let solver = &mut cache.entries[0].solver;
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) || sol.x.iter().any(|v| !v.is_finite())
    {
        return None;
    }
    let z = |c: usize| {
        if used[c] {
            sol.x[col[c]]
        } else {
            0.0
        }
    };
    let p: Vec<[f64; 4]> = (0..n)
        .map(|k| std::array::from_fn(|wh| z(ip(block_of(k, nb), wh)).clamp(0.0, p_max)))
        .collect();
    let kappa = kappa_rows
        .iter()
        .map(|kr| {
            std::array::from_fn(|wh| {
                let (e, off) = &kr[wh];
                off + e.iter().map(|&(c, v)| v * z(c)).sum::<f64>()
            })
        })
        .collect();
    let slack = vec![std::array::from_fn(|wh| z(is(wh))); n];
    Some(QpSolution {
        p,
        iterations: sol.iterations,
        kappa,
        slack,
        size: (kept, nrows),
    })
}
