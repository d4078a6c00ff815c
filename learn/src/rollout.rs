//! Roll-outs of Vehicle7 along a trace: the windows calibration fits on, the loss over a
//! window and its exact gradient, and the whole-trace validation roll-out.
//!
//! # Gradients: forward-mode sensitivities, carried by dual numbers
//!
//! The loss of a window is a function of the free parameters through the whole roll-out
//! x_{j+1} = F(x_j, u_j, p). Its exact gradient needs the sensitivities S_j = dx_j/dp
//! (forward: S_{j+1} = A_j S_j + B_j, A_j = dF/dx, B_j = dF/dp) or the adjoint
//! (backward: lambda_j = A_j^T lambda_{j+1} + dl_j/dx_j, grad += B_j^T lambda_{j+1}).
//! Both need A_j and B_j (or their products) at every step; with forward-mode AD
//! (num-dual, the only AD in the workspace) B_j^T lambda costs as much as B_j itself, so the
//! adjoint saves nothing on the model evaluations and adds the storage of every A_j, B_j of
//! the window plus a second pass. The forward recursion, in turn, need not form A_j and B_j
//! at all: running the roll-out itself with `DualSVec64<N>` numbers, the parameters seeded
//! with one direction each and the state carrying its derivative parts, makes every step
//! compute A_j S_j + B_j directly, and the loss (a dual number too) comes out with its
//! gradient. Measured by `cargo run --release -p learn --bin bench_grad` (BENCHMARKS.md,
//! "Calibration gradients"), CPU time per step of a 250-step window with the 54 parameters
//! the default config's last stage freed then (60 now), 2026-12-18 on the Intel Xeon of BENCHMARKS.md:
//!
//! | method | us / step |
//! |---|---|
//! | duals through the roll-out, chunks of 1 / 4 / 8 / 16 directions | 269 / 81 / 59 / 148 |
//! | the same, chunks of 8, without the ax, ay outputs (one evaluation less per sample) | 43 |
//! | per-step `step_jacobian` + `step_param_jacobian` + S = A S + B, without outputs | 52 |
//!
//! Like for like (no outputs) the duals take 43 us against 52 us, and the Jacobian route
//! would still need the outputs' Jacobians (a third model evaluation per sample); the
//! adjoint would need the same Jacobians and store them. So the roll-out carries the duals,
//! in chunks of [`CHUNK`] = 8 directions (one pass per chunk; the value part, identical in
//! every pass, is taken from the first; larger chunks lose, the dual vectors no longer fit
//! the registers and caches). The f64 roll-out alone costs 0.5 us per step.
//!
//! # Windows and InitState
//!
//! A window (trace, start k0, length L) starts from `dynamics::init_state_filtered` at the
//! measured signals of sample k0 (body velocities, yaw rate, wheel speeds, or free-rolling
//! ones where the trace has none), its load-transfer filters (and roll mode) run over the
//! measured accelerations before k0 (`dynamics::load_filters`), and predicts samples
//! k0+1 ..= k0+L with the inputs of rows k0 .. k0+L-1. Accelerations are predicted as the
//! plant outputs them at t_k: from the state at t_k and the input held over the step that
//! ended there. Windows never cross a trace boundary ([`windows`]).
//!
//! # The brake line
//!
//! The traces hold the brake *commands* (`brake_pressure_*`); the car's wheels see them after
//! its hydraulics. Every roll-out drives Vehicle7 through `dynamics::brake` (parameters
//! `brake_lag`, `brake_dead_time` of the set), stepped once per sample with the command
//! held over it; its output (the sample's mean wheel pressure) is Vehicle7's input over
//! that sample. Being generic over the scalar, the line carries the same dual numbers as
//! the model, so the gradient chains through it (and w.r.t. its own two parameters)
//! exactly. A window's line starts released [`warm_up`] samples before the window (or at
//! the trace start) and runs over the commands up to it, so it enters the window with the
//! pressures and the commands on their way that the trace implies; a validation roll-out
//! starts it released at the first sample. A line that is off (both 0, no derivative) is
//! skipped: the roll-out is then the one without hydraulics, bit for bit.

use dynamics::{
    derivative, free_rolling_wheel_speeds, init_state_filtered, load_filter_memory, load_filters,
    load_filters_at_rest, step_substeps, BrakeLine, Input, Measurement, Params, Scalar, State,
    N_LOAD_FILTERS,
};
use num_dual::{Derivative, DualSVec64};

use crate::data::{Trace, NOBS};

/// Dual directions per gradient pass.
pub const CHUNK: usize = 8;

/// Largest model step \[s\]: traces sampled more coarsely are stepped in equal sub-steps.
pub const MAX_STEP: f64 = 1e-3;

/// One window: `len` predicted samples after sample `start` of trace `trace`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Window {
    /// Index of the trace in its set.
    pub trace: usize,
    /// First sample (the initial condition).
    pub start: usize,
    /// Number of predicted samples.
    pub len: usize,
}

/// All windows of length `len` and stride `stride` over `traces`, in trace and time order;
/// each lies inside its trace (start + len < trace length).
pub fn windows(traces: &[Trace], len: usize, stride: usize) -> Vec<Window> {
    let mut out = Vec::new();
    if len == 0 || stride == 0 {
        return out;
    }
    for (i, t) in traces.iter().enumerate() {
        let mut s = 0;
        while s + len < t.len() {
            out.push(Window {
                trace: i,
                start: s,
                len,
            });
            s += stride;
        }
    }
    out
}

/// What the loss compares: weight per observable (0 leaves it out) and its spread.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossSpec {
    /// Weight of each observable ([`crate::data::OBSERVABLES`] order).
    pub weights: [f64; NOBS],
    /// Normalisation of each observable (its standard deviation in the training set).
    pub spread: [f64; NOBS],
}

impl LossSpec {
    fn factors(&self) -> [f64; NOBS] {
        std::array::from_fn(|s| self.weights[s] / (self.spread[s] * self.spread[s]))
    }
}

/// The measurement of sample `k` as InitState takes it.
fn measurement(t: &Trace, k: usize) -> Measurement<f64> {
    let o = &t.obs[k];
    Measurement {
        ax: o[4],
        ay: o[5],
        vx: o[1],
        vy: o[2],
        yaw_rate: o[0],
        wheel_speed: [o[6], o[7], o[8], o[9]],
    }
}

/// The load-transfer filter states at sample `k` of `t`: the model's filters run over the
/// measured accelerations of the samples before it (as far back as they remember, or from
/// the trace start), so a window that starts while the car rolls starts rolling. Where an
/// acceleration is missing (NaN) in that span, the filters start at rest at sample `k`.
fn filters_at<T: Scalar>(p: &Params<T>, t: &Trace, k: usize) -> [T; N_LOAD_FILTERS] {
    let n = (load_filter_memory(p) / t.dt).ceil() as usize + 1;
    let acc: Vec<(f64, f64)> = t.obs[k.saturating_sub(n)..=k]
        .iter()
        .map(|o| (o[4], o[5]))
        .collect();
    if acc.iter().all(|(ax, ay)| ax.is_finite() && ay.is_finite()) {
        load_filters(p, &acc, t.dt)
    } else {
        let o = &t.obs[k];
        load_filters_at_rest(p, T::c(o[4]), T::c(o[5]))
    }
}

/// The model state at sample `k` of `t` (InitState from the measured signals, the
/// load-transfer filters from the accelerations before it).
pub fn initial_state<T: Scalar>(p: &Params<T>, t: &Trace, k: usize) -> State<T> {
    let m = measurement(t, k);
    // the input held over the step that ended at t_k
    let u = cast_input::<T>(&t.inputs[k.saturating_sub(1)]);
    let c = T::c;
    let wheel_speed = if t.has_wheel_speeds {
        m.wheel_speed.map(c)
    } else {
        free_rolling_wheel_speeds(p, &u, c(m.vx), c(m.vy), c(m.yaw_rate))
    };
    let md = Measurement {
        ax: c(m.ax),
        ay: c(m.ay),
        vx: c(m.vx),
        vy: c(m.vy),
        yaw_rate: c(m.yaw_rate),
        wheel_speed,
    };
    init_state_filtered(p, &u, &md, filters_at(p, t, k)).0
}

fn cast_input<T: Scalar>(u: &Input<f64>) -> Input<T> {
    Input::from_array(&u.to_array().map(T::c))
}

/// The predicted observables at the state `x` reached with input `u` held; the
/// accelerations (one more model evaluation) only when `accel` (else NaN).
#[inline]
fn predict<T: Scalar>(p: &Params<T>, x: &State<T>, u: &Input<T>, accel: bool) -> [T; NOBS] {
    let (ax, ay) = if accel {
        let d = derivative(p, x, u);
        (d[0] - x.vy * x.yaw_rate, d[1] + x.vx * x.yaw_rate)
    } else {
        (T::c(f64::NAN), T::c(f64::NAN))
    };
    let w = x.wheel_speed;
    [
        x.yaw_rate,
        x.vx,
        x.vy,
        x.vy.atan2(x.vx),
        ax,
        ay,
        w[0],
        w[1],
        w[2],
        w[3],
    ]
}

/// Samples of commands a window's brake line runs over before the window: its dead time
/// plus ten lag time constants (the line's memory of older commands is then below
/// exp(-10) = 5e-5 of them), for sample interval `dt`.
pub fn warm_up<T: Scalar>(p: &Params<T>, dt: f64) -> usize {
    let span = p.brake_dead_time().re().max(0.0) + 10.0 * p.brake_lag().re().max(0.0);
    (span / dt).ceil() as usize + 1
}

/// The brake line of `p` for trace `t` at sample `k`: released `warm_up` samples earlier
/// (or at the trace start) and run over the commands since. `None` when it is off.
pub fn brake_line_at<T: Scalar>(p: &Params<T>, t: &Trace, k: usize) -> Option<BrakeLine<T>> {
    let mut line = BrakeLine::from_params(p, t.dt);
    if line.is_off() {
        return None;
    }
    for u in &t.inputs[k.saturating_sub(warm_up(p, t.dt))..k] {
        line.step(u.brake_pressure.map(T::c));
    }
    Some(line)
}

/// The input over sample `k`: the trace's, with the brake line's wheel pressures if any.
#[inline]
fn applied_input<T: Scalar>(line: Option<&mut BrakeLine<T>>, u: &Input<f64>) -> Input<T> {
    let mut ud = cast_input::<T>(u);
    if let Some(line) = line {
        ud.brake_pressure = line.step(ud.brake_pressure);
    }
    ud
}

/// The loss of one window (weighted mean of squared normalised errors over its samples),
/// generic over the scalar: with dual parameters it carries the exact gradient.
/// `None` when the roll-out leaves the finite numbers.
pub fn window_loss<T: Scalar>(p: &Params<T>, t: &Trace, w: &Window, spec: &LossSpec) -> Option<T> {
    let f = spec.factors();
    let accel = f[4] != 0.0 || f[5] != 0.0;
    let mut x = initial_state(p, t, w.start);
    let mut line = brake_line_at(p, t, w.start);
    let mut acc = T::c(0.0);
    let mut norm = 0.0;
    for j in 0..w.len {
        let k = w.start + j;
        let u = applied_input(line.as_mut(), &t.inputs[k]);
        x = step_substeps(p, &x, &u, t.dt, MAX_STEP);
        if !x.vx.re().is_finite() {
            return None;
        }
        let y = predict(p, &x, &u, accel);
        let m = &t.obs[k + 1];
        for s in 0..NOBS {
            if f[s] != 0.0 && m[s].is_finite() {
                let e = y[s] - m[s];
                acc += e * e * f[s];
                norm += spec.weights[s];
            }
        }
    }
    if norm == 0.0 || !acc.re().is_finite() {
        return None;
    }
    Some(acc * (1.0 / norm))
}

fn eps<const N: usize>(d: &DualSVec64<N>) -> [f64; N] {
    match &d.eps {
        Derivative(Some(v)) => std::array::from_fn(|i| v[i]),
        Derivative(None) => [0.0; N],
    }
}

/// Loss of one window and its exact gradient with respect to the parameters `free`
/// (indices into the parameter table, gradient in the same order). `None` when the
/// roll-out diverges.
pub fn window_gradient(
    p: &Params<f64>,
    free: &[usize],
    t: &Trace,
    w: &Window,
    spec: &LossSpec,
) -> Option<(f64, Vec<f64>)> {
    window_gradient_chunked::<CHUNK>(p, free, t, w, spec)
}

/// [`window_gradient`] with `N` dual directions per pass (for the benchmark).
pub fn window_gradient_chunked<const N: usize>(
    p: &Params<f64>,
    free: &[usize],
    t: &Trace,
    w: &Window,
    spec: &LossSpec,
) -> Option<(f64, Vec<f64>)> {
    type D<const M: usize> = DualSVec64<M>;
    let mut grad = Vec::with_capacity(free.len());
    let mut loss = None;
    if free.is_empty() {
        return window_loss(p, t, w, spec).map(|l| (l, grad));
    }
    for chunk in free.chunks(N) {
        let mut pd: Params<D<N>> = p.cast();
        for (k, &i) in chunk.iter().enumerate() {
            pd.v[i] = D::<N>::from_re(p.v[i]).derivative(k);
        }
        let l = window_loss(&pd, t, w, spec)?;
        loss.get_or_insert(l.re);
        let e = eps(&l);
        grad.extend_from_slice(&e[..chunk.len()]);
    }
    loss.map(|l| (l, grad))
}

/// Observables predicted over a whole trace from its first sample alone (validation: no
/// windows, no resets). Rows after a divergence are NaN.
pub fn rollout(p: &Params<f64>, t: &Trace) -> Vec<[f64; NOBS]> {
    let mut out = Vec::with_capacity(t.len());
    let mut x = initial_state(p, t, 0);
    let mut line = brake_line_at(p, t, 0);
    let mut u0 = t.inputs[0];
    if let Some(l) = &line {
        u0.brake_pressure = l.pressure();
    }
    out.push(predict(p, &x, &u0, true));
    for k in 0..t.len() - 1 {
        let u = applied_input(line.as_mut(), &t.inputs[k]);
        x = step_substeps(p, &x, &u, t.dt, MAX_STEP);
        out.push(if x.vx.is_finite() {
            predict(p, &x, &u, true)
        } else {
            [f64::NAN; NOBS]
        });
    }
    out
}

/// Root-mean-square error of each observable of `pred` against the trace (NaN where the
/// roll-out diverged or the trace lacks the signal).
pub fn rmse(pred: &[[f64; NOBS]], t: &Trace) -> [f64; NOBS] {
    std::array::from_fn(|s| {
        let (mut n, mut sq) = (0.0, 0.0);
        for (y, m) in pred.iter().zip(&t.obs) {
            n += 1.0;
            sq += (y[s] - m[s]).powi(2);
        }
        (sq / n).sqrt()
    })
}
