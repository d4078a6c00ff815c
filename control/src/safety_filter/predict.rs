//! The prediction model: Vehicle7 (`dynamics`) from a parameter set, rolled out over the
//! horizon with `substeps` Heun steps per interval and the input held over each interval;
//! its linearisation along a roll-out (exact step Jacobians, chained over the sub-steps);
//! and the predicted slip ratios with their state derivatives.
//!
//! Written over the state size [`NX`] and the state/input layouts of `dynamics`
//! ([`State::to_array`], [`dynamics::STATE_NAMES`]): a model with more states (brake lag)
//! needs no change here.

use dynamics::wheel::slips;
use dynamics::{free_rolling_wheel_speeds, Input, Integrator, Params, State, NX, STATE_NAMES};
use nalgebra::SMatrix;
use num_dual::{Derivative, DualSVec64};

/// A state-sized vector.
pub type Vx = SMatrix<f64, NX, 1>;
/// d x_{k+1} / d x_k over one interval.
pub type Ax = SMatrix<f64, NX, NX>;
/// d x_{k+1} / d P_k over one interval (the four brake pressures).
pub type Bx = SMatrix<f64, NX, 4>;

/// Position of a named entry in the state vector (panics at start-up if `dynamics` renamed
/// it: a programming error, caught by every test).
fn state_index(name: &str) -> usize {
    STATE_NAMES
        .iter()
        .position(|n| *n == name)
        .unwrap_or_else(|| panic!("dynamics has no state '{name}'"))
}

/// Where the filter's signals sit in the state vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    /// vx.
    pub vx: usize,
    /// vy.
    pub vy: usize,
    /// yaw rate.
    pub r: usize,
    /// Wheel speeds FL, FR, RL, RR.
    pub omega: [usize; 4],
}

impl Layout {
    /// The layout of `dynamics`' state.
    pub fn new() -> Self {
        Layout {
            vx: state_index("vx"),
            vy: state_index("vy"),
            r: state_index("yaw_rate"),
            omega: [
                state_index("wheel_speed_fl"),
                state_index("wheel_speed_fr"),
                state_index("wheel_speed_rl"),
                state_index("wheel_speed_rr"),
            ],
        }
    }
}

impl Default for Layout {
    fn default() -> Self {
        Self::new()
    }
}

/// The model's input over one interval: steering and pressures, no drive torque.
pub fn input(steering_wheel_angle: f64, pressure: [f64; 4]) -> Input<f64> {
    Input {
        steering_wheel_angle,
        brake_pressure: pressure,
        drive_torque: [0.0; 4],
    }
}

/// The prediction model: parameters and the integration grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Vehicle7 parameters (from a parameter file).
    pub params: Params<f64>,
    /// Interval length T \[s\] (the execution length).
    pub interval: f64,
    /// Heun steps per interval.
    pub substeps: usize,
    /// State layout.
    pub layout: Layout,
}

/// A roll-out linearised: states x_0..x_N and, per interval k from `start` on, A_k, B_k.
///
/// The intervals before `start` are those whose inputs the decision cannot change (with a
/// dead time d in the brake hydraulics, Q_0..Q_(d-1) are commands already issued): their
/// Jacobians are never needed, so they are not computed.
#[derive(Clone, Debug)]
pub struct Linearised {
    /// x_0..x_N.
    pub x: Vec<[f64; NX]>,
    /// The first interval with Jacobians.
    pub start: usize,
    /// d x_{k+1} / d x_k at index k - start.
    pub a: Vec<Ax>,
    /// d x_{k+1} / d P_k at index k - start.
    pub b: Vec<Bx>,
}

impl Linearised {
    /// A_k (k >= `start`).
    pub fn a(&self, k: usize) -> &Ax {
        &self.a[k - self.start]
    }

    /// B_k (k >= `start`).
    pub fn b(&self, k: usize) -> &Bx {
        &self.b[k - self.start]
    }
}

impl Model {
    /// The sub-step length \[s\].
    pub fn h(&self) -> f64 {
        self.interval / self.substeps as f64
    }

    /// One interval from `x` with input `u`.
    pub fn interval_step(&self, x: &State<f64>, u: &Input<f64>) -> State<f64> {
        let h = self.h();
        // `dynamics::step` with the input's part prepared once for the sub-steps
        let rhs = dynamics::vehicle::Rhs::new(&self.params, u);
        let mut s = *x;
        for _ in 0..self.substeps {
            s = rhs.step(Integrator::Heun, &self.params, &s, h);
        }
        s
    }

    /// States x_0..x_N of the roll-out from `x0` with steering `swa[k]` and pressures `p[k]`
    /// over interval k.
    pub fn rollout(&self, x0: &State<f64>, swa: &[f64], p: &[[f64; 4]]) -> Vec<[f64; NX]> {
        let mut out = Vec::with_capacity(p.len() + 1);
        let mut x = *x0;
        out.push(x.to_array());
        for (s, pk) in swa.iter().zip(p) {
            x = self.interval_step(&x, &input(*s, *pk));
            out.push(x.to_array());
        }
        out
    }

    /// The roll-out with its exact interval Jacobians (sub-step Jacobians chained).
    pub fn linearise(&self, x0: &State<f64>, swa: &[f64], p: &[[f64; 4]]) -> Linearised {
        self.linearise_from(&[x0.to_array()], swa, p)
    }

    /// [`Model::linearise`] continuing a roll-out whose first states `prefix` (x_0..x_s, at
    /// least x_0) are known: intervals s..N with their Jacobians (`start` = s), the earlier
    /// ones taken as they are (the same as [`Model::rollout`] of `swa[..s]`, `p[..s]`).
    pub fn linearise_from(&self, prefix: &[[f64; NX]], swa: &[f64], p: &[[f64; 4]]) -> Linearised {
        let jac = dynamics::BrakeJacobian::new(&self.params);
        let h = self.h();
        let n = p.len();
        let start = prefix.len() - 1;
        let mut lin = Linearised {
            x: Vec::with_capacity(n + 1),
            start,
            a: Vec::with_capacity(n.saturating_sub(start)),
            b: Vec::with_capacity(n.saturating_sub(start)),
        };
        lin.x.extend_from_slice(prefix);
        let mut x = State::from_array(&prefix[start]);
        for (s, pk) in swa.iter().zip(p).skip(start) {
            let u = input(*s, *pk);
            let (next, a, b) = jac.steps(&x, &u, h, self.substeps);
            x = next;
            lin.x.push(x.to_array());
            lin.a.push(a);
            lin.b.push(b);
        }
        lin
    }

    /// The roll-out from x_0..x_s (`prefix`) on: x_0..x_N (intervals s..N computed).
    pub fn rollout_from(
        &self,
        prefix: &[[f64; NX]],
        swa: &[f64],
        p: &[[f64; 4]],
    ) -> Vec<[f64; NX]> {
        let start = prefix.len() - 1;
        let mut out = Vec::with_capacity(p.len() + 1);
        out.extend_from_slice(prefix);
        let mut x = State::from_array(&prefix[start]);
        for (s, pk) in swa.iter().zip(p).skip(start) {
            x = self.interval_step(&x, &input(*s, *pk));
            out.push(x.to_array());
        }
        out
    }
}

/// Directions per forward pass of [`Model::sensitivities`] (the QP's default: 2 blocks x 4
/// wheels, one pass).
pub const SENSITIVITY_CHUNK: usize = 8;

type DChunk = DualSVec64<SENSITIVITY_CHUNK>;

/// A roll-out with its forward sensitivities along some input directions.
#[derive(Clone, Debug)]
pub struct Sensitivities {
    /// x_0..x_N (from `start` on the dual numbers' real parts: the same as
    /// [`Model::rollout_from`] to rounding).
    pub x: Vec<[f64; NX]>,
    /// The first interval whose inputs have directions (the states up to x_start have none).
    pub start: usize,
    /// `d[j][k]` = d x_k / d e_j (zero for k <= `start`).
    pub d: Vec<Vec<[f64; NX]>>,
}

impl Model {
    /// [`Model::rollout_from`] with forward sensitivities: the wheel pressures of interval k
    /// are `q[k]`, and along direction j they change by `dq[j][k]` per unit of e_j; the result
    /// holds d x_k / d e_j for every k and j (forward-mode dual numbers through
    /// `dynamics::step`, in passes of [`SENSITIVITY_CHUNK`] directions). Exact like the chained
    /// step Jacobians of [`Model::linearise_from`] (equal to rounding) for a few directions at
    /// the cost of the model's right-hand side in dual numbers, without the state-sized matrix
    /// products: what the QP needs (its block pressures, 8 directions by default).
    pub fn sensitivities(
        &self,
        prefix: &[[f64; NX]],
        swa: &[f64],
        q: &[[f64; 4]],
        dq: &[Vec<[f64; 4]>],
    ) -> Sensitivities {
        let h = self.h();
        let n = q.len();
        let start = prefix.len() - 1;
        let pd: Params<DChunk> = self.params.cast();
        let mut out = Sensitivities {
            x: prefix.to_vec(),
            start,
            d: vec![vec![[0.0; NX]; n + 1]; dq.len()],
        };
        // at least one pass, for the states
        let passes = dq.len().div_ceil(SENSITIVITY_CHUNK).max(1);
        for pass in 0..passes {
            let dirs = pass * SENSITIVITY_CHUNK..((pass + 1) * SENSITIVITY_CHUNK).min(dq.len());
            let mut x: State<DChunk> = State::from_array(&prefix[start].map(DChunk::from_re));
            for k in start..n {
                let pressure: [DChunk; 4] = std::array::from_fn(|w| {
                    let mut e = nalgebra::SVector::<f64, SENSITIVITY_CHUNK>::zeros();
                    for (c, j) in dirs.clone().enumerate() {
                        e[c] = dq[j][k][w];
                    }
                    DChunk::new(q[k][w], Derivative::some(e))
                });
                let u = Input {
                    steering_wheel_angle: DChunk::from_re(swa[k]),
                    brake_pressure: pressure,
                    drive_torque: [DChunk::from_re(0.0); 4],
                };
                for _ in 0..self.substeps {
                    x = dynamics::step(&pd, &x, &u, h);
                }
                let xa = x.to_array();
                if pass == 0 {
                    out.x.push(xa.map(|v| v.re));
                }
                for (c, j) in dirs.clone().enumerate() {
                    for (o, v) in out.d[j][k + 1].iter_mut().zip(&xa) {
                        if let Derivative(Some(e)) = &v.eps {
                            *o = e[c];
                        }
                    }
                }
            }
        }
        out
    }
}

type D4 = DualSVec64<4>;

/// Predicted slip ratios of the four wheels at state `x` with steering `swa`, and each one's
/// derivative with respect to the state.
///
/// The slip ratio of `dynamics::wheel::slips` at the wheel's contact-point speed (the free
/// rolling speed of [`free_rolling_wheel_speeds`] times the wheel radius); exactly the
/// model's slip ratio when the parameter set has no compliance steer, and within the small
/// effect of the compliance angle on the front contact speed otherwise.
pub fn slip_ratios(
    p4: &Params<D4>,
    layout: &Layout,
    x: &[f64; NX],
    swa: f64,
) -> ([f64; 4], [[f64; NX]; 4]) {
    let seed = |v: f64, k: usize| D4::from_re(v).derivative(k);
    let (vx, vy, r) = (
        seed(x[layout.vx], 0),
        seed(x[layout.vy], 1),
        seed(x[layout.r], 2),
    );
    let u = Input {
        steering_wheel_angle: D4::from_re(swa),
        brake_pressure: [D4::from_re(0.0); 4],
        drive_torque: [D4::from_re(0.0); 4],
    };
    let free = free_rolling_wheel_speeds(p4, &u, vx, vy, r);
    let radius = p4.wheel_radius();
    let mut kappa = [0.0; 4];
    let mut d = [[0.0; NX]; 4];
    for w in 0..4 {
        let omega = seed(x[layout.omega[w]], 3);
        let (k, _) = slips(p4, omega, free[w] * radius, D4::from_re(0.0));
        kappa[w] = k.re;
        if let Derivative(Some(e)) = &k.eps {
            d[w][layout.vx] = e[0];
            d[w][layout.vy] = e[1];
            d[w][layout.r] = e[2];
            d[w][layout.omega[w]] = e[3];
        }
    }
    (kappa, d)
}

/// The speeds above `min_speed` at which [`Model::grid_margin`] looks (with `min_speed`
/// itself), m/s.
const GRID_SPEEDS: [f64; 4] = [10.0, 15.0, 22.0, 30.0];
/// Steering wheel angles of the grid check \[rad\]: straight, and a turn that loads the
/// outer front wheel to about 6 kN at 10 m/s.
const GRID_STEERING: [f64; 2] = [0.0, 1.5];
/// Pressures of the grid check on the left wheels \[bar\] (front; the rear gets half, the
/// right wheels none: a yaw moment as the filter brakes it): unbraked, braked, hard.
const GRID_PRESSURE: [f64; 3] = [0.0, 50.0, 120.0];

/// Sub-steps of the converged grid that [`Model::grid_margin`] compares with.
const CONVERGED_SUBSTEPS: usize = 20;

/// Where one prediction interval is least stable over the filter's operating range
/// ([`Model::grid_margin`]): the wheel-spin mode is the stiff one, so the interval's
/// multiplier of a wheel-speed perturbation, d omega_w(T) / d omega_w(0), decides, against
/// the same multiplier on a converged grid: a tyre past its peak makes a wheel unstable on
/// any grid (the physics), a grid too coarse for a stiff wheel makes it unstable on its own.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridMargin {
    /// |d omega_w(T) / d omega_w(0)| on this grid (infinite if not finite).
    pub multiplier: f64,
    /// The same on the converged grid (20 sub-steps).
    pub converged: f64,
    /// Its wheel (FL, FR, RL, RR).
    pub wheel: usize,
    /// Its speed \[m/s\] (before settling).
    pub vx: f64,
    /// Its steering wheel angle \[rad\].
    pub steering: f64,
    /// Its front left pressure \[bar\] (rear left half of it, the right wheels none).
    pub pressure: f64,
}

impl GridMargin {
    /// The grid itself is unstable here: the multiplier is at least 1 and more than 1 %
    /// above the converged grid's (which it would equal, were the grid fine enough).
    pub fn unstable(&self) -> bool {
        self.multiplier >= 1.0 && self.multiplier > 1.01 * self.converged
    }
}

impl Model {
    /// The state `vx`, `swa`, `p` settle to in 0.3 s at 1 ms steps from straight running.
    pub fn settled(&self, vx: f64, swa: f64, p: [f64; 4]) -> State<f64> {
        let mut x = State::straight(&self.params, vx);
        for _ in 0..300 {
            x = dynamics::step(&self.params, &x, &input(swa, p), 1e-3);
        }
        x
    }

    /// The least stable point of this grid (interval, sub-steps) for this car from
    /// `min_speed` up: straight and turning (1.5 rad) as settled unbraked, the interval
    /// unbraked or at 50 or 120 bar front left (half at the rear left), at `min_speed` and
    /// every speed of 10, 15, 22, 30 m/s above it. Of the points where the grid itself is
    /// unstable ([`GridMargin::unstable`]) the one with the largest multiplier; if there is
    /// none, the largest multiplier of all (the margin). The margin depends on the car: the
    /// safety filter's FMU checks it at initialisation.
    pub fn grid_margin(&self, min_speed: f64) -> GridMargin {
        let converged = Model {
            substeps: CONVERGED_SUBSTEPS,
            ..self.clone()
        };
        let speeds =
            std::iter::once(min_speed).chain(GRID_SPEEDS.into_iter().filter(|&v| v > min_speed));
        let mut worst: Option<GridMargin> = None;
        for vx in speeds {
            for swa in GRID_STEERING {
                for pb in GRID_PRESSURE {
                    // settled unbraked: a wheel already locked by the pressure would be the
                    // tyre's own instability past its peak, not the grid's
                    let p = [pb, 0.0, pb * 0.5, 0.0];
                    let x = self.settled(vx, swa, [0.0; 4]);
                    let (fine, coarse) = (
                        converged.linearise(&x, &[swa], &[p]),
                        self.linearise(&x, &[swa], &[p]),
                    );
                    let (a, c) = (coarse.a(0), fine.a(0));
                    for (w, &o) in self.layout.omega.iter().enumerate() {
                        let finite = |v: f64| {
                            if v.is_finite() {
                                v.abs()
                            } else {
                                f64::INFINITY
                            }
                        };
                        let here = GridMargin {
                            multiplier: finite(a[(o, o)]),
                            converged: finite(c[(o, o)]),
                            wheel: w,
                            vx,
                            steering: swa,
                            pressure: pb,
                        };
                        let worse = worst.is_none_or(|m| {
                            (here.unstable(), here.multiplier) > (m.unstable(), m.multiplier)
                        });
                        if worse {
                            worst = Some(here);
                        }
                    }
                }
            }
        }
        worst.expect("the grid check has points")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamics::reference::{model::nominal_vehicle7, RefParams};

    fn model(substeps: usize) -> Model {
        Model {
            params: *nominal_vehicle7(&RefParams::default()).params(),
            interval: 0.005,
            substeps,
            layout: Layout::new(),
        }
    }

    fn turning_state(m: &Model, vx: f64, swa: f64, p: [f64; 4]) -> State<f64> {
        m.settled(vx, swa, p)
    }

    /// The slip ratios agree with the model's own outputs (the nominal set has compliance
    /// steer, so within a small tolerance) and their derivatives with central differences.
    #[test]
    fn slip_ratios_match_model_and_differences() {
        let m = model(2);
        let p4: Params<D4> = m.params.cast();
        let x = turning_state(&m, 22.0, 1.2, [40.0, 0.0, 0.0, 30.0]);
        let u = input(1.2, [40.0, 0.0, 0.0, 30.0]);
        let out = dynamics::outputs(&m.params, &x, &u);
        let xa = x.to_array();
        let (k, d) = slip_ratios(&p4, &m.layout, &xa, 1.2);
        for w in 0..4 {
            assert!(
                (k[w] - out.slip_ratio[w]).abs() < 2e-3,
                "{k:?} {:?}",
                out.slip_ratio
            );
        }
        assert!(k[0] < -0.01 && k[3] < -0.005, "braked wheels slip: {k:?}");
        for j in 0..NX {
            let e = 1e-6 * (1.0 + xa[j].abs());
            let (mut xp, mut xm) = (xa, xa);
            xp[j] += e;
            xm[j] -= e;
            let (kp, _) = slip_ratios(&p4, &m.layout, &xp, 1.2);
            let (km, _) = slip_ratios(&p4, &m.layout, &xm, 1.2);
            for w in 0..4 {
                let fd = (kp[w] - km[w]) / (2.0 * e);
                assert!(
                    (fd - d[w][j]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "w{w} x{j}: {fd} vs {}",
                    d[w][j]
                );
            }
        }
    }

    /// The chained interval Jacobians equal central differences of the interval step.
    #[test]
    fn interval_jacobians_match_differences() {
        let m = model(2);
        let x = turning_state(&m, 20.0, 1.0, [20.0, 0.0, 10.0, 0.0]);
        // no pressure at 0: the brake torque has its kink there
        let p = [30.0, 5.0, 10.0, 2.0];
        let lin = m.linearise(&x, &[1.0], &[p]);
        let x1 = m.interval_step(&x, &input(1.0, p));
        assert_eq!(lin.x[1], x1.to_array());
        let xa = x.to_array();
        for j in 0..NX {
            let e = 1e-6 * (1.0 + xa[j].abs());
            let (mut xp, mut xm) = (xa, xa);
            xp[j] += e;
            xm[j] -= e;
            let fp = m
                .interval_step(&State::from_array(&xp), &input(1.0, p))
                .to_array();
            let fm = m
                .interval_step(&State::from_array(&xm), &input(1.0, p))
                .to_array();
            for i in 0..NX {
                let fd = (fp[i] - fm[i]) / (2.0 * e);
                assert!(
                    (fd - lin.a(0)[(i, j)]).abs() < 1e-5 * (1.0 + fd.abs()),
                    "A {i},{j}: {fd} vs {}",
                    lin.a(0)[(i, j)]
                );
            }
        }
        for w in 0..4 {
            let e = 1e-4;
            let (mut pp, mut pm) = (p, p);
            pp[w] += e;
            pm[w] -= e;
            let fp = m.interval_step(&x, &input(1.0, pp)).to_array();
            let fm = m.interval_step(&x, &input(1.0, pm)).to_array();
            for i in 0..NX {
                let fd = (fp[i] - fm[i]) / (2.0 * e);
                assert!(
                    (fd - lin.b(0)[(i, w)]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "B {i},{w}: {fd} vs {}",
                    lin.b(0)[(i, w)]
                );
            }
        }
    }

    /// Continuing a known prefix gives the same states and, from its end on, the same
    /// Jacobians as the whole linearisation (bit for bit), and `rollout_from` the same states.
    #[test]
    fn linearise_from_a_prefix_is_the_tail_of_the_whole() {
        let m = model(2);
        let x = turning_state(&m, 22.0, 1.0, [10.0, 0.0, 5.0, 0.0]);
        let swa: Vec<f64> = (0..7).map(|k| 1.0 + 0.02 * k as f64).collect();
        let p: Vec<[f64; 4]> = (0..7).map(|k| [30.0 + k as f64, 5.0, 10.0, 2.0]).collect();
        let whole = m.linearise(&x, &swa, &p);
        let prefix = m.rollout(&x, &swa[..3], &p[..3]);
        let tail = m.linearise_from(&prefix, &swa, &p);
        assert_eq!(tail.start, 3);
        assert_eq!(tail.x, whole.x);
        assert_eq!(m.rollout_from(&prefix, &swa, &p), whole.x);
        for k in 3..7 {
            assert_eq!(tail.a(k), whole.a(k));
            assert_eq!(tail.b(k), whole.b(k));
        }
    }

    /// The forward sensitivities equal the chained interval Jacobians applied to the same
    /// input directions (S_(k+1) = A_k S_k + B_k dQ_k), over more directions than one pass
    /// holds, and the states equal the roll-out's.
    #[test]
    fn sensitivities_equal_the_chained_jacobians() {
        let m = model(2);
        let x = turning_state(&m, 22.0, 1.0, [10.0, 0.0, 5.0, 0.0]);
        let n = 7;
        let swa: Vec<f64> = (0..n).map(|k| 1.0 + 0.02 * k as f64).collect();
        let q: Vec<[f64; 4]> = (0..n)
            .map(|k| [30.0 + k as f64, 5.0, 10.0 + 2.0 * k as f64, 2.0])
            .collect();
        let prefix = m.rollout(&x, &swa[..2], &q[..2]);
        let ndir = SENSITIVITY_CHUNK + 3;
        let dq: Vec<Vec<[f64; 4]>> = (0..ndir)
            .map(|j| {
                (0..n)
                    .map(|k| std::array::from_fn(|w| ((j + 2 * k + 3 * w) % 5) as f64 * 0.3 - 0.4))
                    .collect()
            })
            .collect();
        let sens = m.sensitivities(&prefix, &swa, &q, &dq);
        let lin = m.linearise_from(&prefix, &swa, &q);
        assert_eq!(sens.start, 2);
        for (a, b) in sens.x.iter().zip(&lin.x) {
            for (u, v) in a.iter().zip(b) {
                assert!((u - v).abs() <= 1e-12 * (1.0 + v.abs()), "{u} vs {v}");
            }
        }
        for (j, dj) in dq.iter().enumerate() {
            let mut s = Vx::zeros();
            for (k, dqk) in dj.iter().enumerate().skip(2) {
                let dqk = SMatrix::<f64, 4, 1>::from_column_slice(dqk);
                s = lin.a(k) * s + lin.b(k) * dqk;
                for i in 0..NX {
                    let (fw, ch) = (sens.d[j][k + 1][i], s[i]);
                    assert!(
                        (fw - ch).abs() <= 1e-9 * (1.0 + ch.abs()),
                        "direction {j}, x_{} [{i}]: {fw} vs {ch}",
                        k + 1
                    );
                }
            }
            assert!(sens.d[j][..=2].iter().flatten().all(|&v| v == 0.0));
        }
    }

    /// The prediction grid (5 ms intervals, 2 Heun sub-steps of 2.5 ms) is stable from the
    /// filter's lowest active speed up, braked or not, with the filter's default prediction
    /// model (the calibrated set): the wheel-spin rows of the interval Jacobian contract
    /// ([`Model::grid_margin`]), and a 30 ms roll-out at the same points stays close to the
    /// same roll-out at 0.5 ms.
    #[test]
    fn prediction_grid_is_stable_above_min_speed() {
        let file = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/calibrated/params.toml"
        );
        let m = Model {
            params: *dynamics::ParameterSet::load(file).unwrap().params(),
            ..model(2)
        };
        let margin = m.grid_margin(10.0);
        assert!(!margin.unstable() && margin.multiplier < 1.0, "{margin:?}");
        let fine = Model {
            substeps: 10,
            ..m.clone()
        };
        for vx in GRID_SPEEDS {
            for swa in GRID_STEERING {
                for pb in GRID_PRESSURE {
                    let p = [pb, 0.0, pb * 0.5, 0.0];
                    let x = turning_state(&m, vx, swa, [0.0; 4]);
                    let lin = m.linearise(&x, &[swa; 6], &[p; 6]);
                    let reference = fine.rollout(&x, &[swa; 6], &[p; 6]);
                    let dr = (lin.x[6][m.layout.r] - reference[6][m.layout.r]).abs();
                    assert!(dr < 2e-3, "vx {vx} swa {swa} p {pb}: yaw rate off by {dr}");
                    for w in 0..4 {
                        let o = m.layout.omega[w];
                        let dw = (lin.x[6][o] - reference[6][o]).abs();
                        assert!(dw < 0.5, "vx {vx} swa {swa} p {pb} wheel {w}: {dw} rad/s");
                    }
                }
            }
        }
    }

    /// The margin depends on the car: the uncalibrated nominal mapping's outer front wheel,
    /// loaded to about 6 kN at 10 m/s and 1.5 rad of steering, makes 2 sub-steps unstable
    /// there (a multiplier of 1.17 where the converged grid's is far below 1: a wheel-speed
    /// error grows over the horizon), 3 stable; from 15 m/s up 2 suffice. The multiplier is
    /// the interval Jacobian's own entry.
    #[test]
    fn grid_margin_finds_the_unstable_car_and_the_sub_steps_that_fix_it() {
        let m2 = model(2);
        let two = m2.grid_margin(10.0);
        assert!(two.unstable() && two.multiplier > 1.1, "{two:?}");
        assert!(two.converged < 0.5, "{two:?}");
        assert_eq!((two.vx, two.steering), (10.0, 1.5), "{two:?}");
        let p = [two.pressure, 0.0, two.pressure * 0.5, 0.0];
        let x = m2.settled(two.vx, two.steering, [0.0; 4]);
        let lin = m2.linearise(&x, &[two.steering], &[p]);
        let o = m2.layout.omega[two.wheel];
        assert_eq!(lin.a(0)[(o, o)].abs(), two.multiplier);
        for m in [model(3).grid_margin(10.0), m2.grid_margin(15.0)] {
            assert!(!m.unstable(), "{m:?}");
        }
    }
}
