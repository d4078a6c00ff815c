//! Integration of the sub-steps (AB2, Heun, RK4) and the AB2 memory carried across
//! communication steps.

use super::super::params::RefParams;
use super::derived::Derived;
use super::rhs::{eval, eval_finish, Prepared, StateTerms};
use super::state::{four, idx, put, REF_NX};
use crate::lanes::L4;

/// Fixed-step scheme of the sub-steps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Integrator {
    /// Two-step Adams-Bashforth, 2nd order, 1 evaluation per sub-step (the derivative of the
    /// previous sub-step is kept; variable-step form; a Heun step starts it). The default:
    /// half the cost of Heun at the same order (CarSim's default is a 2nd-order Adams
    /// method too).
    #[default]
    Ab2,
    /// Heun's method (explicit trapezoid), 2nd order, 2 evaluations per sub-step.
    Heun,
    /// Classical Runge-Kutta, 4th order, 4 evaluations per sub-step (for convergence checks).
    Rk4,
}

/// The multistep memory of [`Integrator::Ab2`]: the derivative at the start of the previous
/// sub-step, what it was computed from, and that sub-step's length.
///
/// The inputs jump at communication points. Drive torques and delayed brake commands enter
/// one equation each, linearly, so the derivative is corrected in place; a new steering
/// angle enters through the road-wheel angles, after the [`StateTerms`] (which depend on the
/// state only): the derivative is then recomputed at the kept state from the kept terms
/// ([`eval_finish`], about a third of an evaluation) before the next sub-step uses it.
/// Either way AB2 continues on the current right-hand side, exactly, without a restart.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ab2Memory {
    /// The derivative \[per s\].
    pub f: [f64; REF_NX],
    /// The length of the sub-step it started \[s\].
    pub h: f64,
    /// The state it was evaluated at.
    pub x: [f64; REF_NX],
    /// The delayed brake command it was evaluated with \[bar\].
    pub pressure: L4,
    /// The state's [`StateTerms`], if `has_terms`.
    pub terms: StateTerms,
    /// False after a restore: the terms are then recomputed when needed.
    pub has_terms: bool,
    /// The steering changed since `f` was computed: recompute it before use.
    pub stale: bool,
}

/// x + a k, element-wise.
#[inline(always)]
fn axpy(x: &[f64; REF_NX], a: f64, k: &[f64; REF_NX]) -> [f64; REF_NX] {
    let mut out = *x;
    for (o, ki) in out.iter_mut().zip(k) {
        *o += ki * a;
    }
    out
}

/// A Heun step of length `h` from `s` whose first stage `k1` is known.
#[inline(always)]
fn heun(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    k1: &[f64; REF_NX],
    h: f64,
) -> [f64; REF_NX] {
    let k2 = eval(p, d, pre, &axpy(s, h, k1), None, None);
    let h2 = 0.5 * h;
    let mut out = *s;
    for i in 0..REF_NX {
        out[i] += (k1[i] + k2[i]) * h2;
    }
    out
}

/// What the outputs evaluated at a state, left for the next step's first sub-step.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Known {
    /// The state.
    pub(crate) x: [f64; REF_NX],
    /// Its [`StateTerms`].
    pub(crate) terms: StateTerms,
    /// The inputs of that evaluation.
    pub(crate) pre: Prepared,
    /// The derivative at `x` under `pre`.
    pub(crate) f: [f64; REF_NX],
}

/// The derivative at `s` (the state of `known`, if given): the known one when the inputs
/// are those it was computed with (same bits; read in place), else from the known
/// [`StateTerms`] (the rest of an evaluation, the same bits), else a whole evaluation, both
/// into `fresh`; the terms go to `terms` if given.
#[inline(always)]
fn first_stage<'a>(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    known: Option<&'a Known>,
    terms: Option<&mut StateTerms>,
    fresh: &'a mut [f64; REF_NX],
) -> &'a [f64; REF_NX] {
    match known {
        Some(k) => {
            if let Some(out) = terms {
                *out = k.terms;
            }
            if k.pre.same_bits(pre) {
                return &k.f;
            }
            *fresh = eval_finish(p, d, pre, s, &k.terms);
        }
        None => *fresh = eval(p, d, pre, s, None, terms),
    }
    fresh
}

/// One sub-step of length `h` from `s` (whose [`StateTerms`] may be `known`); `last`: no
/// further sub-step follows in this call (so the AB2 memory must keep its state's terms).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn substep(
    method: Integrator,
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &mut [f64; REF_NX],
    h: f64,
    memory: &mut Option<Ab2Memory>,
    known: Option<&Known>,
    last: bool,
) {
    match method {
        Integrator::Ab2 => match memory {
            Some(m) => {
                // the terms go to the memory, which needs them only when it is kept past the
                // step (a new steering angle then recomputes its derivative from them): a
                // following sub-step replaces them, so they are not copied before one
                let mut fresh = [0.0; REF_NX];
                let terms = if last { Some(&mut m.terms) } else { None };
                let k1 = first_stage(p, d, pre, s, known, terms, &mut fresh);
                m.has_terms = last;
                let w = 0.5 * h / m.h;
                let (a, b) = ((1.0 + w) * h, w * h);
                // one pass, four entries at a time as `finish` wrote them: the update, and the
                // memory becomes this sub-step's (no copies)
                let (av, bv) = (L4::splat(a), L4::splat(b));
                for i in (0..REF_NX).step_by(4) {
                    let (x, k) = (four(s, i), four(k1, i));
                    put(s, i, x + (k * av - four(&m.f, i) * bv));
                    put(&mut m.x, i, x);
                    put(&mut m.f, i, k);
                }
                m.h = h;
                m.pressure = pre.pressure_delayed;
                m.stale = false;
            }
            None => {
                let mut terms = StateTerms::default();
                let k1 = *first_stage(p, d, pre, s, known, Some(&mut terms), &mut [0.0; REF_NX]);
                *memory = Some(Ab2Memory {
                    f: k1,
                    h,
                    x: *s,
                    pressure: pre.pressure_delayed,
                    terms,
                    has_terms: true,
                    stale: false,
                });
                *s = heun(p, d, pre, s, &k1, h);
            }
        },
        Integrator::Heun => {
            let k1 = *first_stage(p, d, pre, s, known, None, &mut [0.0; REF_NX]);
            *s = heun(p, d, pre, s, &k1, h);
        }
        Integrator::Rk4 => {
            let k1 = *first_stage(p, d, pre, s, known, None, &mut [0.0; REF_NX]);
            let k2 = eval(p, d, pre, &axpy(s, 0.5 * h, &k1), None, None);
            let k3 = eval(p, d, pre, &axpy(s, 0.5 * h, &k2), None, None);
            let k4 = eval(p, d, pre, &axpy(s, h, &k3), None, None);
            let h6 = h / 6.0;
            for i in 0..REF_NX {
                s[i] += (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * h6;
            }
        }
    }
}

/// Sub-steps of length `h` with the same prepared inputs, except the delayed brake command
/// (one entry of `delayed` per sub-step).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn substeps(
    method: Integrator,
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    delayed: &[L4],
    s: &mut [f64; REF_NX],
    h: f64,
    memory: &mut Option<Ab2Memory>,
    mut known: Option<&Known>,
) {
    let mut pre = *pre;
    if let Some(m) = memory.as_mut().filter(|m| m.stale) {
        // A new steering angle: the derivative at the kept state under the current inputs
        // (the kept state's own delayed brake command).
        let at = Prepared {
            pressure_delayed: m.pressure,
            ..pre
        };
        m.f = if m.has_terms {
            eval_finish(p, d, &at, &m.x, &m.terms)
        } else {
            eval(p, d, &at, &m.x, None, Some(&mut m.terms))
        };
        m.has_terms = true;
        m.stale = false;
    }
    for (j, pd) in delayed.iter().enumerate() {
        // The memory is the derivative under the delayed pressure of its own sub-step. That
        // pressure enters only the hydraulic lag, linearly (dp/dt = (p_d - p) / lag), so a
        // new command coming into force turns the memory into the derivative under the new
        // one by adding (p_d,new - p_d,old) / lag: AB2 then continues on the current
        // right-hand side (second order kept, no restart needed).
        if let Some(m) = memory.as_mut() {
            for i in 0..4 {
                m.f[idx::PRESSURE + i] +=
                    (pd.as_array()[i] - m.pressure.as_array()[i]) * d.inv_brake_lag;
            }
            m.pressure = *pd;
        }
        pre.pressure_delayed = *pd;
        let last = j + 1 == delayed.len();
        substep(method, p, d, &pre, s, h, memory, known.take(), last);
    }
}

/// The number of equal sub-steps of at most `max` (1e-9 of slack) in a step of `h`: the
/// ceiling of h / max - 1e-9, at least 1, without a library call (x86-64's baseline has no
/// rounding instruction).
pub fn substep_count(h: f64, max: f64) -> usize {
    let q = h / max - 1e-9;
    let n = q as usize; // truncation; saturating: 0 for q < 1 or NaN
    (n + usize::from((n as f64) < q)).max(1)
}
