//! Exact Jacobians of one model step by forward-mode dual numbers (num-dual): with respect to
//! state and input together, and with respect to any subset of the parameters.

use nalgebra::SMatrix;
use num_dual::{Derivative, Dual64, DualSVec64};

use crate::params::{Params, N_PARAMS};
use crate::vehicle::{
    derivative, step_with, Input, Integrator, Rhs, State, HEAVE, LAGGED_SLIP, NU, NX, PITCH_RATE,
    ROLL_RATE,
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
/// `roll_frequency` is 0, the pitch-mode rate when `pitch_frequency` is 0, the heave states
/// when `heave_frequency` is 0 and the lagged slips when both relaxation lengths are 0: then
/// nothing depends on them and their derivatives are 0, so their rows and columns of the step
/// Jacobian are those of the identity) and the steering input. Brake pressures and drive
/// torques enter only their own wheel's spin equation; their columns come from
/// [`spin_input_partials`].
const STAGE_SEEDS: [usize; 11] = seeds(&[]);

/// The state entries every stage seeds (vx, vy, the yaw rate, the wheel speeds, the load
/// filters' ax_load and ay_load).
const BASE_SEEDS: [usize; 10] = [0, 1, 2, 5, 6, 7, 8, 9, 10, 11];

/// The four lagged slips' entries.
const LAGGED: [usize; 4] = [
    LAGGED_SLIP,
    LAGGED_SLIP + 1,
    LAGGED_SLIP + 2,
    LAGGED_SLIP + 3,
];

/// [`BASE_SEEDS`], then `extra` (state entries, in order), then the steering input (NX).
const fn seeds<const N: usize>(extra: &[usize]) -> [usize; N] {
    assert!(
        N == BASE_SEEDS.len() + extra.len() + 1,
        "N = base + extra + steering"
    );
    let mut out = [NX; N];
    let mut i = 0;
    while i < BASE_SEEDS.len() {
        out[i] = BASE_SEEDS[i];
        i += 1;
    }
    let mut j = 0;
    while j < extra.len() {
        out[i + j] = extra[j];
        j += 1;
    }
    out
}

/// [`STAGE_SEEDS`] with the roll-mode rate (`roll_frequency` is not 0).
const STAGE_SEEDS_ROLL: [usize; 12] = seeds(&[ROLL_RATE]);

/// [`STAGE_SEEDS`] with the roll- and pitch-mode rates (`pitch_frequency` is not 0; the
/// roll-mode rate's column is 0 when `roll_frequency` is).
const STAGE_SEEDS_MODES: [usize; 13] = seeds(&[ROLL_RATE, PITCH_RATE]);

/// [`STAGE_SEEDS_MODES`] with the heave states (`heave_frequency` is not 0).
const STAGE_SEEDS_HEAVE: [usize; 15] = seeds(&[ROLL_RATE, PITCH_RATE, HEAVE, HEAVE + 1]);

/// [`STAGE_SEEDS`] with the four lagged slips (a relaxation length is not 0).
const STAGE_SEEDS_RELAX: [usize; 15] = seeds(&LAGGED);

/// [`STAGE_SEEDS`] with the roll-mode rate and the lagged slips.
const STAGE_SEEDS_RELAX_ROLL: [usize; 16] =
    seeds(&[ROLL_RATE, LAGGED[0], LAGGED[1], LAGGED[2], LAGGED[3]]);

/// [`STAGE_SEEDS`] with the roll- and pitch-mode rates, the heave states and the lagged
/// slips (the heave states' columns are 0 without the heave mode).
const STAGE_SEEDS_RELAX_MODES: [usize; 19] = seeds(&[
    ROLL_RATE,
    PITCH_RATE,
    HEAVE,
    HEAVE + 1,
    LAGGED[0],
    LAGGED[1],
    LAGGED[2],
    LAGGED[3],
]);

/// Number of dual directions per stage: plain, with the roll mode, with the pitch mode (and
/// the roll mode's rate), with the heave mode (and both rates), with tyre relaxation, with it
/// and the roll mode, with it and every mode.
pub const STAGE_DIRECTIONS: [usize; 7] = [
    STAGE_SEEDS.len(),
    STAGE_SEEDS_ROLL.len(),
    STAGE_SEEDS_MODES.len(),
    STAGE_SEEDS_HEAVE.len(),
    STAGE_SEEDS_RELAX.len(),
    STAGE_SEEDS_RELAX_ROLL.len(),
    STAGE_SEEDS_RELAX_MODES.len(),
];

/// True when a relaxation length is not 0, i.e. the lagged slips are live states.
fn relaxation_on(p: &Params<f64>) -> bool {
    p.relaxation_length_front() != 0.0 || p.relaxation_length_rear() != 0.0
}

/// True when the roll mode is on, i.e. the roll-mode rate is a live state.
fn roll_on(p: &Params<f64>) -> bool {
    p.roll_frequency() != 0.0
}

/// True when the pitch mode is on, i.e. the pitch-mode rate is a live state.
fn pitch_on(p: &Params<f64>) -> bool {
    p.pitch_frequency() != 0.0
}

/// True when the heave mode is on, i.e. the heave states are live.
fn heave_on(p: &Params<f64>) -> bool {
    p.heave_frequency() != 0.0
}

/// The right-hand side f(s, u) at one stage and its partial derivatives [df/ds | df/du]
/// over the first `R` states (the live ones: 12 without relaxation and the modes, 13 with the
/// roll mode, 14 with the pitch mode, 16 with the heave mode, all 20 with relaxation; the rows
/// and columns of the rest are 0) and the inputs (columns R..R+NU; C = R + NU), with one dual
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
/// chain runs over the 12 to 16 live states (the lagged slips' block is the identity). Exact
/// (no finite differences); `next` is the `f64` step itself.
pub fn step_jacobian_with(
    method: Integrator,
    p: &Params<f64>,
    x: &State<f64>,
    u: &Input<f64>,
    h: f64,
) -> StepJacobian {
    let (pitch, heave) = (pitch_on(p), heave_on(p));
    match (relaxation_on(p), roll_on(p), pitch || heave) {
        (true, _, true) => {
            stages::<19, NX, { NX + NU }>(method, &p.cast(), p, x, u, h, &STAGE_SEEDS_RELAX_MODES)
        }
        (true, true, false) => {
            stages::<16, NX, { NX + NU }>(method, &p.cast(), p, x, u, h, &STAGE_SEEDS_RELAX_ROLL)
        }
        (true, false, false) => {
            stages::<15, NX, { NX + NU }>(method, &p.cast(), p, x, u, h, &STAGE_SEEDS_RELAX)
        }
        (false, _, true) if heave => stages::<15, LAGGED_SLIP, { LAGGED_SLIP + NU }>(
            method,
            &p.cast(),
            p,
            x,
            u,
            h,
            &STAGE_SEEDS_HEAVE,
        ),
        (false, _, true) => {
            stages::<13, HEAVE, { HEAVE + NU }>(method, &p.cast(), p, x, u, h, &STAGE_SEEDS_MODES)
        }
        (false, true, false) => stages::<12, PITCH_RATE, { PITCH_RATE + NU }>(
            method,
            &p.cast(),
            p,
            x,
            u,
            h,
            &STAGE_SEEDS_ROLL,
        ),
        (false, false, false) => {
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

/// State directions of [`BrakeJacobian`]'s dual pass: vx, vy, the yaw rate and `ay_load`,
/// the states the wheels' velocities, the compliance steer and the body equations depend on
/// in many ways. The other live states' columns come without dual directions: the yaw
/// angle's, the wheel speeds', `ax_load`'s, the roll- and pitch-mode rates' and the heave
/// states' from [`Rhs::state_columns`], the lagged slips' from [`Rhs::lagged_slip_columns`];
/// the ground-frame position's are 0 (nothing depends on it); no input directions (the brake
/// columns come from [`spin_input_partials`]).
const BRAKE_SEEDS: [usize; 4] = [0, 1, 2, 11];

/// Exact Jacobians of steps with respect to the state and the four brake pressures only,
/// for a controller that predicts with the model and decides brake pressures (the safety
/// filter): the same values as [`step_jacobian`]'s `dx` and brake-pressure columns of `du`,
/// for less: the parameters are cast to dual numbers once (here, not per step), the steering
/// and drive-torque directions are not carried, and of the states only vx, vy, the yaw rate
/// and `ay_load` are (4 dual directions). The other live states' columns are chain rules in
/// `f64` through the tyre formula's jets of the same evaluation: the yaw angle's, the wheel
/// speeds', `ax_load`'s, the modes' rates' and the heave states' the very numbers their dual
/// directions gave (the same sums in the same order); with tyre relaxation the lagged slips'
/// from [`Rhs::lagged_slip_columns`] (a lagged slip enters only its own tyre's formula input
/// and its own lag equation). A 20 x 24 chain rule with tyre relaxation (16 x 20 with the
/// heave mode, 14 x 18 with the pitch mode, 13 x 17 with the roll mode alone, 12 x 16 without
/// any). The next state is
/// [`crate::step`]'s (the dual numbers' real parts can differ from it in the last bit).
#[derive(Clone, Debug)]
pub struct BrakeJacobian {
    p: Params<f64>,
    pd: Box<Params<DualSVec64<4>>>,
    p1: Params<Dual64>,
    method: Integrator,
    /// Tyre relaxation on: the lagged slips are live states.
    relax: bool,
    /// The roll mode on: its rate is a live state.
    roll: bool,
    /// The pitch mode on: its rate is a live state.
    pitch: bool,
    /// The heave mode on: its states are live.
    heave: bool,
}

impl BrakeJacobian {
    /// For parameters `p` and the default scheme ([`crate::step`]).
    pub fn new(p: &Params<f64>) -> Self {
        BrakeJacobian {
            p: *p,
            pd: Box::new(p.cast()),
            p1: p.cast(),
            method: Integrator::default(),
            relax: relaxation_on(p),
            roll: roll_on(p),
            pitch: pitch_on(p),
            heave: heave_on(p),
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
        let rhs = Rhs::new(&*self.pd, &dual_input(u));
        let re = Rhs::new(&self.p, u);
        match (self.relax, self.roll, self.pitch) {
            (true, _, _) => self.chain(n, x, |x| self.step_n::<NX, { NX + 4 }>(&rhs, &re, x, u, h)),
            _ if self.heave => self.chain(n, x, |x| {
                self.step_n::<LAGGED_SLIP, { LAGGED_SLIP + 4 }>(&rhs, &re, x, u, h)
            }),
            (false, _, true) => self.chain(n, x, |x| {
                self.step_n::<HEAVE, { HEAVE + 4 }>(&rhs, &re, x, u, h)
            }),
            (false, true, false) => self.chain(n, x, |x| {
                self.step_n::<PITCH_RATE, { PITCH_RATE + 4 }>(&rhs, &re, x, u, h)
            }),
            (false, false, false) => self.chain(n, x, |x| {
                self.step_n::<ROLL_RATE, { ROLL_RATE + 4 }>(&rhs, &re, x, u, h)
            }),
        }
    }

    /// `n` steps of `one` (x_{k+1} and [A | B] over the first `R` live states), their
    /// Jacobians chained ([A_j A | A_j B + B_j]) and embedded in the full-size ones
    /// (identity rows and columns for the other states).
    fn chain<const R: usize, const C: usize>(
        &self,
        n: usize,
        x: &State<f64>,
        one: impl Fn(&State<f64>) -> (State<f64>, SMatrix<f64, R, C>),
    ) -> (State<f64>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, 4>) {
        let (mut x, mut z) = one(x);
        for _ in 1..n {
            let (next, zj) = one(&x);
            // A_j is the first R columns of zj (column-major storage: its first R * R numbers)
            let mut chained = mul_sparse::<R, R, C>(&zj.as_slice()[..R * R], &z);
            let mut b = chained.fixed_view_mut::<R, 4>(0, R);
            b += zj.fixed_view::<R, 4>(0, R);
            z = chained;
            x = next;
        }
        let mut dx = SMatrix::<f64, NX, NX>::identity();
        dx.fixed_view_mut::<R, R>(0, 0)
            .copy_from(&z.fixed_view::<R, R>(0, 0));
        let mut dp = SMatrix::<f64, NX, 4>::zeros();
        dp.fixed_view_mut::<R, 4>(0, 0)
            .copy_from(&z.fixed_view::<R, 4>(0, R));
        (x, dx, dp)
    }

    /// One step over the first `R` states (the live ones; C = R + 4): x_{n+1} and
    /// [d x_{n+1} / d x_n | d x_{n+1} / d P] of those states; `rhs`: the dual pass's
    /// right-hand side for `u`, `re`: the same in `f64` (the columns without dual directions).
    fn step_n<const R: usize, const C: usize>(
        &self,
        rhs: &Rhs<DualSVec64<4>>,
        re: &Rhs<f64>,
        x: &State<f64>,
        u: &Input<f64>,
        h: f64,
    ) -> (State<f64>, SMatrix<f64, R, C>) {
        type D = DualSVec64<4>;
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
            let xd: [D; NX] =
                std::array::from_fn(|v| match BRAKE_SEEDS.iter().position(|&c| c == v) {
                    Some(c) => D::from_re(si[v]).derivative(c),
                    None => D::from_re(si[v]),
                });
            let (f, tyres) = rhs.derivative_tyres(&self.pd, &xd, re);
            let mut fs = SMatrix::<f64, R, R>::zeros();
            for (r, fi) in f.iter().enumerate().take(R) {
                let e = eps_vec(fi);
                for (c, &v) in BRAKE_SEEDS.iter().enumerate() {
                    fs[(r, v)] = e[c];
                }
            }
            let mut column = |v: usize, col: &[f64; NX]| {
                for (r, c) in col.iter().enumerate().take(R) {
                    fs[(r, v)] = *c;
                }
            };
            let cols = re.state_columns(&self.p, &self.p1, &si, &tyres);
            column(5, &cols.yaw);
            for (w, col) in cols.wheel_speed.iter().enumerate() {
                column(6 + w, col);
            }
            column(10, &cols.ax_load);
            if let Some(col) = &cols.roll_rate {
                column(ROLL_RATE, col);
            }
            if let Some(col) = &cols.pitch_rate {
                column(PITCH_RATE, col);
            }
            if let Some([h, hr]) = &cols.heave {
                column(HEAVE, h);
                column(HEAVE + 1, hr);
            }
            if self.relax {
                let lagged = re.lagged_slip_columns_reusing(&self.p, &si, Some(&tyres));
                for (c, col) in lagged.iter().enumerate() {
                    column(LAGGED_SLIP + c, col);
                }
            }
            let omega = [si[6], si[7], si[8], si[9]];
            let (d_pressure, _) = spin_input_partials(&self.p1, omega, u);
            let mut dki = if ai.iter().all(|&aij| aij == 0.0) {
                let mut m = BrakeMat::<R, C>::zeros();
                m.fixed_view_mut::<R, R>(0, 0).copy_from(&fs);
                m
            } else {
                mul_sparse::<R, R, C>(fs.as_slice(), &ds)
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
        (re.step(self.method, &self.p, x, h), dz)
    }
}

/// The product `a b` with the same numbers as nalgebra's (each entry the sum over k, in
/// order, of a_ik b_kj, added to the partial sum one by one), the terms of `b`'s zero
/// entries left out: a zero product does not change a sum, so for finite `a` the result is
/// the same (to the sign of an exact zero) for less work (the stage Jacobians [df/ds | df/dp]
/// and the stage points' derivatives are about half zeros), and a column of the result is
/// summed in registers rather than in memory.
/// `a`: the R x K matrix's numbers in column-major order.
fn mul_sparse<const R: usize, const K: usize, const C: usize>(
    a: &[f64],
    b: &SMatrix<f64, K, C>,
) -> SMatrix<f64, R, C> {
    assert_eq!(a.len(), R * K, "an R x K matrix");
    let mut out = SMatrix::<f64, R, C>::zeros();
    let av = a;
    for j in 0..C {
        let mut acc = [0.0; R];
        for k in 0..K {
            let bkj = b[(k, j)];
            if bkj != 0.0 {
                let ak = &av[k * R..(k + 1) * R];
                for (o, &aik) in acc.iter_mut().zip(ak) {
                    *o += aik * bkj;
                }
            }
        }
        out.column_mut(j).copy_from_slice(&acc);
    }
    out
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
