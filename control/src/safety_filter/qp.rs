//! Hard-constraint mode (not in the paper): one QP per invocation, real-time-iteration style.
//!
//! The model is linearised along the warm-start roll-out (P_bar, x_bar; exact interval
//! Jacobians A_k, B_k) and condensed: S_{j+1,j} = B_j, S_{k+1,j} = A_k S_{k,j} with
//! S_{k,j} = d x_k / d P_j, so the predicted yaw rate, slip ratios and mean ax are affine in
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
use super::predict::{slip_ratios, Bx, Model, Vx};
use super::Prepared;

/// Settings of the QP mode.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QpSettings {
    /// Largest pressure rise or fall rate [bar/s] (hard).
    pub rate_limit: f64,
    /// Clarabel's iteration limit.
    pub max_iterations: u32,
    /// Clarabel's duality-gap and feasibility tolerances (absolute and relative).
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
            tolerance: 1e-4,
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
}

/// An affine function of the QP variables: (column, coefficient) entries and an offset.
type Affine = (Vec<(usize, f64)>, f64);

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
        // zeros are kept: the sparsity pattern depends only on the problem's size, so a
        // cached solver can take the next invocation's values
        for &(c, val) in entries {
            self.i.push(r);
            self.j.push(c);
            self.v.push(val);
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

/// The block of interval `k` with `blocks` blocks: interval 0 alone, ..., the last block
/// holding the rest of the horizon (move blocking).
pub fn block_of(k: usize, blocks: usize) -> usize {
    k.min(blocks - 1)
}

/// A Clarabel solver kept between invocations: when the next QP has the same sparsity
/// pattern (the same horizon and blocks), its data are updated in place instead of building
/// a new solver (saves the setup: symbolic factorisation, ordering, equilibration). Not part
/// of the filter's state: cloning or deserialising gives an empty cache.
#[derive(Default)]
pub struct QpCache {
    solver: Option<CachedSolver>,
    assembly: Option<Assembly>,
}

struct CachedSolver {
    /// The [`Assembly::id`] of the matrices it was built for.
    pattern: u64,
    settings_key: (u32, u64),
    solver: DefaultSolver<f64>,
}

/// The compressed-column structure of the objective's upper triangle and the constraint
/// matrix for one triplet pattern, and where each triplet goes (repeated entries add up).
struct Assembly {
    /// The triplets' rows and columns: objective, constraints.
    key: (Vec<usize>, Vec<usize>, Vec<usize>, Vec<usize>),
    /// A number unique to this pattern (within the process).
    id: u64,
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
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        Assembly {
            key: (hi.to_vec(), hj.to_vec(), ai.to_vec(), aj.to_vec()),
            id: NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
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
        write!(
            f,
            "QpCache({})",
            if self.solver.is_some() {
                "solver"
            } else {
                "empty"
            }
        )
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
    let n = pbar.len();
    let nb = qs.blocks.clamp(1, n);
    let l = &m.layout;
    // the model is driven by the wheel pressures Q = Q0 + L P (brake hydraulics,
    // super::actuator; L = identity without them); Q_0..Q_(s-1) do not depend on P (rows of
    // L zero), so the Jacobians start at interval s
    let qbar = h.actuator.wheel_pressures(pbar);
    let lin = m.linearise_from(prefix, &h.swa, &qbar);
    let start = lin.start;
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
    // block sensitivities G[k][b] = sum over intervals j < k of d x_k / d Q_j mult[j][b] and
    // the offsets shift[k] = sum_j d x_k / d Q_j (L P_bar)_j, by the forward recursion
    // (d x_{k+1} / d Q_j = A_k d x_k / d Q_j for j < k, B_k for j = k):
    // G[k+1][b] = A_k G[k][b] + B_k mult[k][b], shift[k+1] = A_k shift[k] + B_k (L P_bar)_k,
    // zero up to `start` (mult[j], lp[j] = 0 for j < start)
    let mut g: Vec<Vec<Bx>> = vec![vec![Bx::zeros(); nb]; n + 1];
    let mut shift: Vec<[f64; NX]> = vec![[0.0; NX]; n + 1];
    for k in start..n {
        let (ak, bk) = (lin.a(k), lin.b(k));
        for b in 0..nb {
            g[k + 1][b] = ak * g[k][b] + bk * mult[k][b];
        }
        let pk = nalgebra::SMatrix::<f64, 4, 1>::from_column_slice(&lp[k]);
        let d = ak * Vx::from_column_slice(&shift[k]) + bk * pk;
        shift[k + 1] = std::array::from_fn(|i| d[i]);
    }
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

    let mut rows = Rows {
        i: Vec::new(),
        j: Vec::new(),
        v: Vec::new(),
        b: Vec::new(),
    };
    let rate = qs.rate_limit * h.interval;
    for b in 0..nb {
        for wh in 0..4 {
            let c = ip(b, wh);
            if b == 0 {
                // the bounds and the rate limit from the pressure applied last, intersected
                let prev = h.previous[wh];
                rows.push(&[(c, 1.0)], p_max.min(prev + rate));
                rows.push(&[(c, -1.0)], -(prev - rate).max(0.0));
            } else {
                rows.push(&[(c, 1.0)], p_max);
                rows.push(&[(c, -1.0)], 0.0);
                let cp = ip(b - 1, wh);
                rows.push(&[(c, 1.0), (cp, -1.0)], rate);
                rows.push(&[(c, -1.0), (cp, 1.0)], rate);
            }
        }
    }
    // (t_k >= 0 and a >= 0 would hold at the optimum without their rows, their cost being
    // purely quadratic; without them Clarabel's answers at the tolerance were worse: a
    // cornering test's passive wheels got 0.25 bar instead of about 0)
    for c in (start..n).map(it).chain((0..4).map(is)).chain([ia]) {
        rows.push(&[(c, -1.0)], 0.0);
    }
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
    let mut kappa_rows: Vec<[Affine; 4]> = Vec::with_capacity(n);
    for k in 0..n {
        let xe = &lin.x[k + 1];
        let acts = k >= start;
        // yaw rate, two-sided around the target with the tolerance
        if acts {
            let (e, off) = affine(&[(l.r, 1.0)], k + 1, xe[l.r]);
            rows.two_sided(&e, off - h.target[k], w.yaw_tolerance, it(k));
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
            let mut dn: Vec<(usize, f64)> = e.iter().map(|&(c, v)| (c, -v)).collect();
            dn.push((is(wh), -1.0));
            rows.push(&dn, w.slip_limit(wh) + off);
        }
        // mean ax over interval k (x_k and x_{k+1}); brakes decelerate: a >= -lim - slack
        let (a, d0, d1) = mean_ax(l, &lin.x[k], xe, h.interval);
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
        let mut dn: Vec<(usize, f64)> = e.iter().map(|&(c, v)| (c, -v)).collect();
        dn.push((ia, -1.0));
        rows.push(&dn, w.ax_limit + off);
    }

    let nrows = rows.b.len();
    let cones = [SupportedConeT::NonnegativeConeT(nrows)];
    // the triplets' positions in compressed columns: sorted once per sparsity pattern (the
    // pattern depends on the problem's size only, in practice once per run)
    let same = matches!(&cache.assembly, Some(a) if a.key.0 == hi && a.key.1 == hj && a.key.2 == rows.i && a.key.3 == rows.j);
    if !same {
        cache.assembly = Some(Assembly::new(nv, nrows, &hi, &hj, &rows.i, &rows.j));
    }
    let asm = cache.assembly.as_ref()?;
    let (hm, am) = asm.matrices(&hv, &rows.v);
    let pattern = asm.id;
    let settings_key = (qs.max_iterations, qs.tolerance.to_bits());
    let reuse =
        matches!(&cache.solver, Some(c) if c.pattern == pattern && c.settings_key == settings_key);
    if reuse {
        let c = cache.solver.as_mut()?;
        let updated = c.solver.update_P(&hm.nzval).is_ok()
            && c.solver.update_A(&am.nzval).is_ok()
            && c.solver.update_q(&q).is_ok()
            && c.solver.update_b(&rows.b).is_ok();
        if !updated {
            cache.solver = None;
            return None;
        }
    } else {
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
        cache.solver = Some(CachedSolver {
            pattern,
            settings_key,
            solver,
        });
    }
    let cached = cache.solver.as_mut()?;
    cached.solver.solve();
    let sol = &cached.solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) || sol.x.iter().any(|v| !v.is_finite())
    {
        return None;
    }
    let z = &sol.x;
    let p: Vec<[f64; 4]> = (0..n)
        .map(|k| std::array::from_fn(|wh| z[ip(block_of(k, nb), wh)].clamp(0.0, p_max)))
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
    let slack = vec![std::array::from_fn(|wh| z[is(wh)]); n];
    Some(QpSolution {
        p,
        iterations: sol.iterations,
        kappa,
        slack,
    })
}
