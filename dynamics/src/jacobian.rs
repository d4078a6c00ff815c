//! Exact Jacobians of one model step by forward-mode dual numbers (num-dual): with respect to
//! state and input together, and with respect to any subset of the parameters.

use nalgebra::SMatrix;
use num_dual::{Derivative, Dual64, DualSVec64};

use crate::params::{Params, N_PARAMS};
use crate::vehicle::{
    derivative, step_with, Input, Integrator, Rhs, State, LAGGED_SLIP, NU, NX, ROLL_RATE,
};
use crate::wheel::spin_input_partials;

/// Number of directions of the state+input Jacobian.
pub const NXU: usize = NX + NU;

/// Jacobian of one step x_{n+1} = F(x_n, u_n, p; h).
#[derive(Clone, Debug, PartialEq)]
pub struct StepJacobian {
    /// x_{n+1} (the same as [`crate::step`] with `f64`).
    pub next: State<f64>,
    /// dx\[(i, j)\] = d x_{n+1,i} / d x_{n,j}, state order of [`crate::STATE_NAMES`].
    pub dx: SMatrix<f64, NX, NX>,
    /// du\[(i, j)\] = d x_{n+1,i} / d u_j, input order of [`crate::INPUT_NAMES`].
    pub du: SMatrix<f64, NX, NU>,
}

fn eps_vec<const N: usize>(d: &DualSVec64<N>) -> [f64; N] {
    match &d.eps {
        Derivative(Some(v)) => std::array::from_fn(|i| v[i]),
        Derivative(None) => [0.0; N],
    }
}

/// The state+input Jacobian of one default step ([`crate::step`]).
pub fn step_jacobian(p: &Params<f64>, x: &State<f64>, u: &Input<f64>, h: f64) -> StepJacobian {
    step_jacobian_with(Integrator::default(), p, x, u, h)
}

/// The dual directions of one stage: the state entries the right-hand side depends on (all
/// but the ground-frame position x, y, which nothing depends on, the roll-mode rate when
/// `roll_frequency` is 0 and the lagged slips when both relaxation lengths are 0: then
/// nothing depends on them and their derivatives are 0, so their rows and columns of the step
/// Jacobian are those of the identity) and the steering input. Brake pressures and drive
/// torques enter only their own wheel's spin equation; their columns come from
/// [`spin_input_partials`].
const STAGE_SEEDS: [usize; 11] = [0, 1, 2, 5, 6, 7, 8, 9, 10, 11, NX];

/// [`STAGE_SEEDS`] with the roll-mode rate (`roll_frequency` is not 0).
const STAGE_SEEDS_ROLL: [usize; 12] = [0, 1, 2, 5, 6, 7, 8, 9, 10, 11, ROLL_RATE, NX];

/// [`STAGE_SEEDS`] with the four lagged slips (a relaxation length is not 0).
const STAGE_SEEDS_RELAX: [usize; 15] = [0, 1, 2, 5, 6, 7, 8, 9, 10, 11, 13, 14, 15, 16, NX];

/// [`STAGE_SEEDS`] with the roll-mode rate and the lagged slips.
const STAGE_SEEDS_RELAX_ROLL: [usize; 16] = [
    0, 1, 2, 5, 6, 7, 8, 9, 10, 11, ROLL_RATE, 13, 14, 15, 16, NX,
];

/// Number of dual directions per stage: plain, with the roll mode, with tyre relaxation,
/// with both.
pub const STAGE_DIRECTIONS: [usize; 4] = [
    STAGE_SEEDS.len(),
    STAGE_SEEDS_ROLL.len(),
    STAGE_SEEDS_RELAX.len(),
    STAGE_SEEDS_RELAX_ROLL.len(),
];

/// True when a relaxation length is not 0, i.e. the lagged slips are live states.
fn relaxation_on(p: &Params<f64>) -> bool {
    p.relaxation_length_front() != 0.0 || p.relaxation_length_rear() != 0.0
}

/// True when the roll mode is on, i.e. the roll-mode rate is a live state.
fn roll_on(p: &Params<f64>) -> bool {
    p.roll_frequency() != 0.0
}

/// The right-hand side f(s, u) at one stage and its partial derivatives [df/ds | df/du]
/// over the first `R` states (the live ones: 12 without relaxation and roll mode, 13 with the
/// roll mode, all 17 with relaxation; the rows and columns of the rest are 0) and the inputs (columns R..R+NU; C = R + NU), with one dual
/// direction per entry of `seeds`.
fn stage_partials<const N: usize, const R: usize, const C: usize>(
    pd: &Params<DualSVec64<N>>,
    p1: &Params<Dual64>,
    s: &[f64; NX],
    u: &Input<f64>,
    seeds: &[usize; N],
) -> ([f64; NX], SMatrix<f64, R, C>) {
    let ua = u.to_array();
    let value = |v: usize| if v < NX { s[v] } else { ua[v - NX] };
    let seed = |v: usize| match seeds.iter().position(|&c| c == v) {
        Some(k) => DualSVec64::<N>::from_re(value(v)).derivative(k),
        None => DualSVec64::<N>::from_re(value(v)),
    };
    let col = |v: usize| if v < NX { v } else { R + v - NX };
    let xd: [DualSVec64<N>; NX] = std::array::from_fn(seed);
    let ud: [DualSVec64<N>; NU] = std::array::from_fn(|j| seed(NX + j));
    let f = derivative(pd, &State::from_array(&xd), &Input::from_array(&ud));
    let mut m = SMatrix::<f64, R, C>::zeros();
    for (r, fi) in f.iter().enumerate().take(R) {
        let e = eps_vec(fi);
        for (k, &v) in seeds.iter().enumerate() {
            m[(r, col(v))] = e[k];
        }
    }
    let omega = [s[6], s[7], s[8], s[9]];
    let (d_pressure, d_drive) = spin_input_partials(p1, omega, u);
    for w in 0..4 {
        m[(6 + w, R + 1 + w)] = d_pressure[w];
        m[(6 + w, R + 5 + w)] = d_drive[w];
    }
    (f.map(|v| v.re), m)
}

/// The state+input Jacobian of one step with scheme `method`.
///
/// Stage by stage (s_i = x + h sum a_ij k_j, k_i = f(s_i, u)): one pass of
/// [`STAGE_DIRECTIONS`] dual directions gives the partials [df/ds | df/du] at s_i, and the
/// chain rule ds_i/dz = [I 0] + h sum a_ij dk_j/dz, dk_i/dz = df/ds ds_i/dz + [0 df/du]
/// assembles dx_{n+1}/dz = [I 0] + h sum b_i dk_i/dz, z = (x, u). Without relaxation the
/// chain runs over the 12 or 13 live states (the lagged slips' block is the identity). Exact
/// (no finite differences); `next` is the `f64` step itself.
pub fn step_jacobian_with(
    method: Integrator,
    p: &Params<f64>,
    x: &State<f64>,
    u: &Input<f64>,
    h: f64,
) -> StepJacobian {
    match (relaxation_on(p), roll_on(p)) {
        (true, true) => {
            stages::<16, NX, { NX + NU }>(method, &p.cast(), p, x, u, h, &STAGE_SEEDS_RELAX_ROLL)
        }
        (true, false) => {
            stages::<15, NX, { NX + NU }>(method, &p.cast(), p, x, u, h, &STAGE_SEEDS_RELAX)
        }
        (false, true) => stages::<12, LAGGED_SLIP, { LAGGED_SLIP + NU }>(
            method,
            &p.cast(),
            p,
            x,
            u,
            h,
            &STAGE_SEEDS_ROLL,
        ),
        (false, false) => {
            stages::<11, ROLL_RATE, { ROLL_RATE + NU }>(method, &p.cast(), p, x, u, h, &STAGE_SEEDS)
        }
    }
}

fn stages<const N: usize, const R: usize, const C: usize>(
    method: Integrator,
    pd: &Params<DualSVec64<N>>,
    p: &Params<f64>,
    x: &State<f64>,
    u: &Input<f64>,
    h: f64,
    seeds: &[usize; N],
) -> StepJacobian {
    type M<const R: usize, const C: usize> = SMatrix<f64, R, C>;
    let p1: Params<Dual64> = p.cast();
    let (a, b) = method.tableau();
    let x0 = x.to_array();
    let mut k: Vec<[f64; NX]> = Vec::with_capacity(b.len());
    let mut dk: Vec<M<R, C>> = Vec::with_capacity(b.len());
    for ai in a {
        // stage point and its derivative w.r.t. z
        let mut si = x0;
        let mut ds = M::<R, C>::identity(); // [I 0]
        for (j, &aij) in ai.iter().enumerate().filter(|(_, &aij)| aij != 0.0) {
            let ha = h * aij;
            for (s, kj) in si.iter_mut().zip(&k[j]) {
                *s += ha * kj;
            }
            ds += dk[j] * ha;
        }
        let (ki, f) = stage_partials::<N, R, C>(pd, &p1, &si, u, seeds);
        let dki = if ai.iter().all(|&aij| aij == 0.0) {
            // s_i = x: ds_i/dz = [I 0], so dk_i/dz = [df/ds | df/du]
            f
        } else {
            let mut d = f.fixed_view::<R, R>(0, 0) * ds;
            let mut du = d.fixed_view_mut::<R, NU>(0, R);
            du += f.fixed_view::<R, NU>(0, R);
            d
        };
        k.push(ki);
        dk.push(dki);
    }
    let mut dz = M::<R, C>::identity();
    for (bi, dki) in b.iter().zip(&dk) {
        dz += dki * (h * bi);
    }
    let mut dx = SMatrix::<f64, NX, NX>::identity();
    dx.fixed_view_mut::<R, R>(0, 0)
        .copy_from(&dz.fixed_view::<R, R>(0, 0));
    let mut du = SMatrix::<f64, NX, NU>::zeros();
    du.fixed_view_mut::<R, NU>(0, 0)
        .copy_from(&dz.fixed_view::<R, NU>(0, R));
    StepJacobian {
        next: step_with(method, p, x, u, h),
        dx,
        du,
    }
}

/// State directions of [`BrakeJacobian`]'s main pass: every state the right-hand side depends
/// on but the ground-frame position x, y (nothing depends on them), the roll-mode rate (a 0
/// column without the roll mode, as for [`STAGE_SEEDS`]) and the lagged slips (0 columns
/// without relaxation; with it from [`Rhs::lagged_slip_columns`]); no input directions (the
/// brake columns come from [`spin_input_partials`]).
const BRAKE_SEEDS: [usize; 10] = [0, 1, 2, 5, 6, 7, 8, 9, 10, 11];

/// [`BRAKE_SEEDS`] with the roll-mode rate.
const BRAKE_SEEDS_ROLL: [usize; 11] = [0, 1, 2, 5, 6, 7, 8, 9, 10, 11, ROLL_RATE];

/// The parameters as dual numbers of the [`BRAKE_SEEDS`] (or, with the roll mode,
/// [`BRAKE_SEEDS_ROLL`]) directions, and whether the lagged slips are live (tyre relaxation:
/// their columns from [`Rhs::lagged_slip_columns`]).
#[derive(Clone, Debug)]
enum BrakeDuals {
    Plain(Box<Params<DualSVec64<10>>>),
    Roll(Box<Params<DualSVec64<11>>>),
    Relax(Box<Params<DualSVec64<10>>>),
    RelaxRoll(Box<Params<DualSVec64<11>>>),
}

/// Exact Jacobians of steps with respect to the state and the four brake pressures only,
/// for a controller that predicts with the model and decides brake pressures (the safety
/// filter): the same values as [`step_jacobian`]'s `dx` and brake-pressure columns of `du`,
/// for less: the parameters are cast to dual numbers once (here, not per step), the steering
/// and drive-torque directions are not carried (10 dual directions instead of 11, 11 instead
/// of 12 with the roll mode; a 17 x 21 chain rule instead of 17 x 26 with tyre relaxation). With tyre relaxation the four lagged
/// slips' columns of df/ds come from [`Rhs::lagged_slip_columns`] (the chain rule through the
/// tyre formula's jet in `f64`: a lagged slip enters only its own tyre's formula input and its
/// own lag equation), not from 4 more dual directions that would widen every operation of the
/// model. The next state is [`crate::step`]'s
/// (the dual numbers' real parts can differ from it in the last bit).
#[derive(Clone, Debug)]
pub struct BrakeJacobian {
    p: Params<f64>,
    pd: BrakeDuals,
    p1: Params<Dual64>,
    method: Integrator,
}

impl BrakeJacobian {
    /// For parameters `p` and the default scheme ([`crate::step`]).
    pub fn new(p: &Params<f64>) -> Self {
        BrakeJacobian {
            p: *p,
            pd: match (relaxation_on(p), roll_on(p)) {
                (true, true) => BrakeDuals::RelaxRoll(Box::new(p.cast())),
                (true, false) => BrakeDuals::Relax(Box::new(p.cast())),
                (false, true) => BrakeDuals::Roll(Box::new(p.cast())),
                (false, false) => BrakeDuals::Plain(Box::new(p.cast())),
            },
            p1: p.cast(),
            method: Integrator::default(),
        }
    }

    /// One step from `x` with input `u` held over `h` \[s\]: x_{n+1} (as [`crate::step`]),
    /// d x_{n+1} / d x_n and d x_{n+1} / d (brake_pressure_fl..rr).
    pub fn step(
        &self,
        x: &State<f64>,
        u: &Input<f64>,
        h: f64,
    ) -> (State<f64>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, 4>) {
        self.steps(x, u, h, 1)
    }

    /// `n` (>= 1) steps of `h` from `x` with input `u` held over all of them: x_{k+n} and its
    /// derivatives with respect to x_k and to the brake pressures, the step Jacobians of
    /// [`BrakeJacobian::step`] chained (A <- A_j A, B <- A_j B + B_j); the per-input part of
    /// the right-hand side ([`Rhs`]) is prepared once for all of them.
    pub fn steps(
        &self,
        x: &State<f64>,
        u: &Input<f64>,
        h: f64,
        n: usize,
    ) -> (State<f64>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, 4>) {
        assert!(n >= 1, "at least one step");
        match &self.pd {
            BrakeDuals::Plain(pd) => {
                let rhs = Rhs::new(&**pd, &dual_input(u));
                self.chain(n, x, |x| {
                    self.step_n::<10, ROLL_RATE, { ROLL_RATE + 4 }>(
                        pd,
                        &rhs,
                        &BRAKE_SEEDS,
                        None,
                        x,
                        u,
                        h,
                    )
                })
            }
            BrakeDuals::Roll(pd) => {
                let rhs = Rhs::new(&**pd, &dual_input(u));
                self.chain(n, x, |x| {
                    self.step_n::<11, LAGGED_SLIP, { LAGGED_SLIP + 4 }>(
                        pd,
                        &rhs,
                        &BRAKE_SEEDS_ROLL,
                        None,
                        x,
                        u,
                        h,
                    )
                })
            }
            BrakeDuals::Relax(pd) => {
                let rhs = Rhs::new(&**pd, &dual_input(u));
                let lag = Rhs::new(&self.p, u);
                self.chain(n, x, |x| {
                    self.step_n::<10, NX, { NX + 4 }>(pd, &rhs, &BRAKE_SEEDS, Some(&lag), x, u, h)
                })
            }
            BrakeDuals::RelaxRoll(pd) => {
                let rhs = Rhs::new(&**pd, &dual_input(u));
                let lag = Rhs::new(&self.p, u);
                self.chain(n, x, |x| {
                    self.step_n::<11, NX, { NX + 4 }>(
                        pd,
                        &rhs,
                        &BRAKE_SEEDS_ROLL,
                        Some(&lag),
                        x,
                        u,
                        h,
                    )
                })
            }
        }
    }

    /// `n` steps of `one`, their Jacobians chained.
    fn chain(
        &self,
        n: usize,
        x: &State<f64>,
        one: impl Fn(&State<f64>) -> (State<f64>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, 4>),
    ) -> (State<f64>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, 4>) {
        let (mut x, mut a, mut b) = one(x);
        for _ in 1..n {
            let (next, ja, jb) = one(&x);
            b = ja * b + jb;
            a = ja * a;
            x = next;
        }
        (x, a, b)
    }

    /// One step over the first `R` states (the live ones; C = R + 4), embedded in the
    /// full-size Jacobians (identity rows and columns for the rest); `rhs`: the main pass's
    /// right-hand side for `u`; `lag`: the parameters and right-hand side of the lagged
    /// slips' pass (with relaxation, R = NX).
    #[allow(clippy::too_many_arguments)]
    fn step_n<const N: usize, const R: usize, const C: usize>(
        &self,
        pd: &Params<DualSVec64<N>>,
        rhs: &Rhs<DualSVec64<N>>,
        seeds: &[usize; N],
        lag: Option<&Rhs<f64>>,
        x: &State<f64>,
        u: &Input<f64>,
        h: f64,
    ) -> (State<f64>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, 4>) {
        type D<const M: usize> = DualSVec64<M>;
        let (a, b) = self.method.tableau();
        let x0 = x.to_array();
        type BrakeMat<const R: usize, const C: usize> = SMatrix<f64, R, C>;
        // at most four stages (the schemes of `Integrator`)
        let mut dk = [BrakeMat::<R, C>::zeros(); 4];
        let mut k = [[0.0; NX]; 4];
        for (i, ai) in a.iter().enumerate() {
            let mut si = x0;
            let mut ds = BrakeMat::<R, C>::identity(); // [I 0]
            for (j, &aij) in ai.iter().enumerate().filter(|(_, &aij)| aij != 0.0) {
                let ha = h * aij;
                for (s, kj) in si.iter_mut().zip(&k[j]) {
                    *s += ha * kj;
                }
                ds += dk[j] * ha;
            }
            // [df/ds | df/dp] at the stage point
            let xd: [D<N>; NX] =
                std::array::from_fn(|v| match seeds.iter().position(|&c| c == v) {
                    Some(c) => D::<N>::from_re(si[v]).derivative(c),
                    None => D::<N>::from_re(si[v]),
                });
            let f = rhs.derivative(pd, &xd);
            let mut fs = SMatrix::<f64, R, R>::zeros();
            for (r, fi) in f.iter().enumerate().take(R) {
                let e = eps_vec(fi);
                for (c, &v) in seeds.iter().enumerate() {
                    fs[(r, v)] = e[c];
                }
            }
            if let Some(rl) = lag {
                let cols = rl.lagged_slip_columns(&self.p, &si);
                for (c, col) in cols.iter().enumerate() {
                    for (r, v) in col.iter().enumerate().take(R) {
                        fs[(r, LAGGED_SLIP + c)] = *v;
                    }
                }
            }
            let omega = [si[6], si[7], si[8], si[9]];
            let (d_pressure, _) = spin_input_partials(&self.p1, omega, u);
            let mut dki = if ai.iter().all(|&aij| aij == 0.0) {
                let mut m = BrakeMat::<R, C>::zeros();
                m.fixed_view_mut::<R, R>(0, 0).copy_from(&fs);
                m
            } else {
                fs * ds
            };
            for w in 0..4 {
                dki[(6 + w, R + w)] += d_pressure[w];
            }
            k[i] = f.map(|v| v.re);
            dk[i] = dki;
        }
        let mut dz = BrakeMat::<R, C>::identity();
        for (bi, dki) in b.iter().zip(&dk) {
            dz += dki * (h * bi);
        }
        let mut dx = SMatrix::<f64, NX, NX>::identity();
        dx.fixed_view_mut::<R, R>(0, 0)
            .copy_from(&dz.fixed_view::<R, R>(0, 0));
        let mut dp = SMatrix::<f64, NX, 4>::zeros();
        dp.fixed_view_mut::<R, 4>(0, 0)
            .copy_from(&dz.fixed_view::<R, 4>(0, R));
        (step_with(self.method, &self.p, x, u, h), dx, dp)
    }
}

/// An input as dual numbers without derivative parts.
fn dual_input<const N: usize>(u: &Input<f64>) -> Input<DualSVec64<N>> {
    Input::from_array(&u.to_array().map(DualSVec64::<N>::from_re))
}

/// Parameter directions per dual pass of [`step_param_jacobian`].
pub const PARAM_CHUNK: usize = 8;

/// Jacobian of one default step with respect to the parameters `indices` (e.g. the free ones
/// of a [`crate::ParameterSet`]): one column `d x_{n+1} / d p_k` per index, in the given order.
pub fn step_param_jacobian(
    p: &Params<f64>,
    x: &State<f64>,
    u: &Input<f64>,
    h: f64,
    indices: &[usize],
) -> (State<f64>, Vec<[f64; NX]>) {
    step_param_jacobian_with(Integrator::default(), p, x, u, h, indices)
}

/// [`step_param_jacobian`] with scheme `method`.
pub fn step_param_jacobian_with(
    method: Integrator,
    p: &Params<f64>,
    x: &State<f64>,
    u: &Input<f64>,
    h: f64,
    indices: &[usize],
) -> (State<f64>, Vec<[f64; NX]>) {
    type D = DualSVec64<PARAM_CHUNK>;
    assert!(indices.iter().all(|&i| i < N_PARAMS), "parameter index");
    let xd: State<D> = State::from_array(&x.to_array().map(D::from_re));
    let ud: Input<D> = Input::from_array(&u.to_array().map(D::from_re));
    let mut cols = Vec::with_capacity(indices.len());
    let mut next = *x;
    if indices.is_empty() {
        next = step_with(method, p, x, u, h);
    }
    for chunk in indices.chunks(PARAM_CHUNK) {
        let mut pd: Params<D> = p.cast();
        for (k, &i) in chunk.iter().enumerate() {
            pd.v[i] = D::from_re(p.v[i]).derivative(k);
        }
        let out = step_with(method, &pd, &xd, &ud, h).to_array();
        next = State::from_array(&out.map(|v| v.re));
        let e: Vec<[f64; PARAM_CHUNK]> = out.iter().map(eps_vec).collect();
        cols.extend((0..chunk.len()).map(|k| std::array::from_fn(|i| e[i][k])));
    }
    (next, cols)
}
