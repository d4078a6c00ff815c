//! Dual-number Jacobians of one step equal central finite differences (issue 3): state,
//! input and parameter derivatives at several operating points, high slip and low speed
//! included, for both integration schemes.
//!
//! Finite differences: 5-point central stencil, step 1e-3 of each variable's scale. Error
//! measure per column j, in scaled units J~_ij = J_ij sigma_j / s_i (s_i typical size of state
//! i, sigma_j of variable j): max_i |J~_ij - F~_ij| <= 1e-6 max_i |J~_ij| + 1e-11.

mod common;

use common::H;
use dynamics::{
    step_jacobian_with, step_param_jacobian_with, step_with, Input, Integrator, Params, State, NU,
    NX, N_PARAMS, P, PARAM_INFO,
};

const STATE_SCALE: [f64; NX] = [
    10.0, 1.0, 1.0, 10.0, 10.0, 1.0, 50.0, 50.0, 50.0, 50.0, 5.0, 5.0, 20.0, 20.0, 0.01, 0.1, 0.1,
    0.1, 0.1, 0.1,
];
const INPUT_SCALE: [f64; NU] = [0.1, 10.0, 10.0, 10.0, 10.0, 50.0, 50.0, 50.0, 50.0];

struct Point {
    name: &'static str,
    p: Params<f64>,
    x: State<f64>,
    u: Input<f64>,
}

fn wheels(vx: f64, p: &Params<f64>, f: [f64; 4]) -> [f64; 4] {
    f.map(|k| k * vx / p.wheel_radius())
}

fn points() -> Vec<Point> {
    let d = Params::defaults();
    let mut pts = Vec::new();
    // 1. straight, free rolling, light brake
    let mut u = Input::steer(0.0);
    u.brake_pressure = [0.5; 4];
    pts.push(Point {
        name: "straight 25 m/s",
        p: d,
        x: State::straight(&d, 25.0),
        u,
    });
    // 2. steady cornering at about 0.5 g, from a roll-out
    let mut x = State::straight(&d, 22.0);
    let uc = Input {
        steering_wheel_angle: 40f64.to_radians(),
        brake_pressure: [2.0, 1.0, 1.0, 3.0],
        drive_torque: [0.0, 0.0, 20.0, 20.0],
    };
    for _ in 0..1500 {
        x = step_with(Integrator::Heun, &d, &x, &uc, H);
    }
    pts.push(Point {
        name: "cornering",
        p: d,
        x,
        u: uc,
    });
    // 3. high combined slip: locked-ish front left, spinning rear left, big slip angles
    let vx = 20.0;
    pts.push(Point {
        name: "high slip",
        p: d,
        x: State {
            vx,
            vy: -2.5,
            yaw_rate: 0.7,
            x: 3.0,
            y: -1.0,
            yaw: 0.4,
            wheel_speed: wheels(vx, &d, [0.3, 0.85, 1.12, 1.0]),
            ax_load: -4.0,
            ay_load: 7.0,
            ay_load_rate: 0.0,
            tan_slip_angle: [0.0; 4],
            ax_load_rate: 0.0,
            heave: 0.0,
            heave_rate: 0.0,
        },
        u: Input {
            steering_wheel_angle: 1.5,
            brake_pressure: [80.0, 20.0, 1.0, 10.0],
            drive_torque: [0.0, 0.0, 300.0, 0.0],
        },
    });
    // 4. low speed, inside the slip and brake regularisation
    pts.push(Point {
        name: "low speed",
        p: d,
        x: State {
            vx: 2.0,
            vy: 0.3,
            yaw_rate: 0.2,
            x: 0.0,
            y: 0.0,
            yaw: -0.3,
            wheel_speed: [5.0, 6.0, 5.5, 7.0],
            ax_load: -2.0,
            ay_load: 0.5,
            ay_load_rate: 0.0,
            tan_slip_angle: [0.0; 4],
            ax_load_rate: 0.0,
            heave: 0.0,
            heave_rate: 0.0,
        },
        u: Input {
            steering_wheel_angle: 0.5,
            brake_pressure: [30.0, 30.0, 15.0, 15.0],
            drive_torque: [0.0; 4],
        },
    });
    // 5. non-default parameters: Ackermann, compliance steer, low friction, at high slip
    let mut q = d;
    q[P::ackermann] = 0.8;
    q[P::steering_compliance] = 4e-6;
    q[P::mu] = 0.6;
    pts.push(Point {
        name: "ackermann + compliance + mu 0.6",
        p: q,
        x: State {
            ax_load: -2.0,
            ay_load: 4.0,
            ..pts[2].x
        },
        u: pts[2].u,
    });
    // 6. tyre relaxation on, lagged slips away from the kinematic ones, at high slip, with
    //    compliance steer (the lag and the compliance angle both act on the front tyres)
    let mut r = q;
    r[P::relaxation_length_front] = 0.45;
    r[P::relaxation_length_rear] = 0.3;
    pts.push(Point {
        name: "relaxation + compliance, high slip",
        p: r,
        x: State {
            tan_slip_angle: [0.05, -0.02, 0.12, 0.08],
            ..pts[2].x
        },
        u: pts[2].u,
    });
    // 7. relaxation on at low speed (slip denominator held at slip_v_low)
    let mut r2 = d;
    r2[P::relaxation_length_front] = 0.5;
    r2[P::relaxation_length_rear] = 0.05;
    pts.push(Point {
        name: "relaxation, low speed",
        p: r2,
        x: State {
            tan_slip_angle: [0.1, 0.2, -0.05, 0.0],
            ..pts[3].x
        },
        u: pts[3].u,
    });
    // 8. roll mode on, rolling (ay_load_rate away from 0), at high slip with compliance steer
    let mut m = q;
    m[P::roll_frequency] = 1.3;
    m[P::roll_damping] = 0.3;
    pts.push(Point {
        name: "roll mode + compliance, high slip",
        p: m,
        x: State {
            ay_load_rate: -15.0,
            ..pts[4].x
        },
        u: pts[4].u,
    });
    // 9. roll mode and relaxation together
    let mut mr = r;
    mr[P::roll_frequency] = 2.0;
    mr[P::roll_damping] = 0.8;
    pts.push(Point {
        name: "roll mode + relaxation, high slip",
        p: mr,
        x: State {
            ay_load_rate: 25.0,
            ..pts[5].x
        },
        u: pts[5].u,
    });
    // 10, 11. a lifted inner rear wheel: the rear axle's transfer in the soft cap's blend
    //     (the roll moment moving to the front axle), and past it, roll mode on
    let mut lift = m;
    lift[P::roll_stiffness_front] = 0.4;
    let (ax_load, l) = (-2.0, lift.lf() + lift.lr());
    let mh = lift.mass() * lift.cg_height();
    let rear = lift.mass() * dynamics::GRAVITY * lift.lf() / (2.0 * l) + mh * ax_load / (2.0 * l);
    let ay_cap = rear * lift.track_rear() / (mh * (1.0 - lift.roll_stiffness_front()));
    for (name, ay_load) in [
        ("rear wheel lifting (soft cap)", ay_cap),
        ("rear wheel lifted", ay_cap + 1.5),
    ] {
        let x = State {
            ax_load,
            ay_load,
            ay_load_rate: 0.0,
            ..pts[4].x
        };
        // the inner (left) rear wheel carries less than the cap's width
        let fz = dynamics::outputs(&lift, &x, &pts[4].u).fz;
        assert!(
            fz[2] < dynamics::load_transfer::LIFT_ROUND,
            "{name}: {fz:?}"
        );
        pts.push(Point {
            name,
            p: lift,
            x,
            u: pts[4].u,
        });
    }
    // 12. pitch mode on (roll mode off), pitching (ax_load_rate away from 0), at high slip
    //     with compliance steer
    let mut pm = q;
    pm[P::pitch_frequency] = 1.3;
    pm[P::pitch_damping] = 0.32;
    pts.push(Point {
        name: "pitch mode + compliance, high slip",
        p: pm,
        x: State {
            ax_load_rate: -20.0,
            ..pts[4].x
        },
        u: pts[4].u,
    });
    // 13. heave mode on (pitch mode too), bouncing (heave and its rate away from their rest),
    //     at high slip with compliance steer
    let mut hv = pm;
    hv[P::heave_frequency] = 1.8;
    hv[P::heave_damping] = 0.25;
    hv[P::heave_pitch_gain] = 0.002;
    hv[P::heave_roll_gain] = 5e-5;
    pts.push(Point {
        name: "heave + pitch modes + compliance, high slip",
        p: hv,
        x: State {
            heave: -0.004,
            heave_rate: 0.03,
            ..pts[11].x
        },
        u: pts[11].u,
    });
    // 14. heave mode alone (no pitch mode)
    let mut h0 = q;
    h0[P::heave_frequency] = 2.2;
    h0[P::heave_damping] = 0.4;
    h0[P::heave_pitch_gain] = -0.003;
    h0[P::heave_roll_gain] = 1e-4;
    pts.push(Point {
        name: "heave mode alone, high slip",
        p: h0,
        x: State {
            heave: 0.006,
            heave_rate: -0.02,
            ..pts[4].x
        },
        u: pts[4].u,
    });
    // 15. pitch and roll modes and relaxation together, pitching and rolling
    let mut all = mr;
    all[P::pitch_frequency] = 1.1;
    all[P::pitch_damping] = 0.6;
    all[P::heave_frequency] = 1.5;
    all[P::heave_damping] = 0.3;
    all[P::heave_pitch_gain] = 0.0025;
    all[P::heave_roll_gain] = -4e-5;
    pts.push(Point {
        name: "every mode + relaxation, high slip",
        p: all,
        x: State {
            ax_load_rate: 30.0,
            heave: 0.002,
            heave_rate: -0.05,
            ..pts[8].x
        },
        u: pts[8].u,
    });
    pts
}

/// 5-point central difference of `f` at `v` with step `h` (one column).
fn fd(f: impl Fn(f64) -> [f64; NX], v: f64, h: f64) -> [f64; NX] {
    let (a, b, c, e) = (f(v + h), f(v - h), f(v + 2.0 * h), f(v - 2.0 * h));
    std::array::from_fn(|i| (8.0 * (a[i] - b[i]) - (c[i] - e[i])) / (12.0 * h))
}

/// Scaled column error / (1e-6 norm + 1e-11): must be <= 1.
fn column_badness(jd: &[f64; NX], jf: &[f64; NX], sigma: f64) -> f64 {
    let mut err = 0.0f64;
    let mut norm = 0.0f64;
    for i in 0..NX {
        let a = jd[i] * sigma / STATE_SCALE[i];
        let b = jf[i] * sigma / STATE_SCALE[i];
        err = err.max((a - b).abs());
        norm = norm.max(a.abs());
    }
    err / (1e-6 * norm + 1e-11)
}

#[test]
fn state_and_input_jacobians_match_finite_differences() {
    for method in [Integrator::Heun, Integrator::Rk4] {
        for pt in points() {
            let j = step_jacobian_with(method, &pt.p, &pt.x, &pt.u, H);
            assert_eq!(j.next, step_with(method, &pt.p, &pt.x, &pt.u, H));
            let xa = pt.x.to_array();
            let ua = pt.u.to_array();
            let mut worst = (0.0f64, "");
            for c in 0..NX {
                let f = |v: f64| {
                    let mut y = xa;
                    y[c] = v;
                    step_with(method, &pt.p, &State::from_array(&y), &pt.u, H).to_array()
                };
                let col = fd(f, xa[c], 1e-3 * STATE_SCALE[c]);
                let jd: [f64; NX] = std::array::from_fn(|i| j.dx[(i, c)]);
                let b = column_badness(&jd, &col, STATE_SCALE[c]);
                if b > worst.0 {
                    worst = (b, dynamics::STATE_NAMES[c]);
                }
            }
            for c in 0..NU {
                let f = |v: f64| {
                    let mut w = ua;
                    w[c] = v;
                    step_with(method, &pt.p, &pt.x, &Input::from_array(&w), H).to_array()
                };
                let col = fd(f, ua[c], 1e-3 * INPUT_SCALE[c]);
                let jd: [f64; NX] = std::array::from_fn(|i| j.du[(i, c)]);
                let b = column_badness(&jd, &col, INPUT_SCALE[c]);
                if b > worst.0 {
                    worst = (b, dynamics::INPUT_NAMES[c]);
                }
            }
            eprintln!(
                "{method:?} {}: worst column {} at {:.3} of the bound",
                pt.name, worst.1, worst.0
            );
            assert!(
                worst.0 <= 1.0,
                "{method:?} {}: column {} off by {} x bound",
                pt.name,
                worst.1,
                worst.0
            );
        }
    }
}

#[test]
fn parameter_jacobian_matches_finite_differences() {
    let all: Vec<usize> = (0..N_PARAMS).collect();
    for method in [Integrator::Heun, Integrator::Rk4] {
        for pt in points() {
            let (next, cols) = step_param_jacobian_with(method, &pt.p, &pt.x, &pt.u, H, &all);
            assert_eq!(next, step_with(method, &pt.p, &pt.x, &pt.u, H));
            let mut worst = (0.0f64, "");
            for (k, info) in PARAM_INFO.iter().enumerate() {
                let v = pt.p.v[k];
                if v == 0.0
                    && (info.name.starts_with("relaxation_length")
                        || info.name == "roll_frequency"
                        || info.name == "pitch_frequency")
                {
                    // 0 switches the lag (the roll or pitch mode) off: the model without it, derivative
                    // 0 by definition, and no two-sided difference exists
                    assert!(cols[k].iter().all(|&c| c == 0.0), "{}", info.name);
                    continue;
                }
                let sigma = v.abs().max(1e-2 * (info.max - info.min));
                let f = |w: f64| {
                    let mut q = pt.p;
                    q.v[k] = w;
                    step_with(method, &q, &pt.x, &pt.u, H).to_array()
                };
                let col = fd(f, v, 1e-3 * sigma);
                let b = column_badness(&cols[k], &col, sigma);
                if b > worst.0 {
                    worst = (b, info.name);
                }
            }
            eprintln!(
                "{method:?} {}: worst parameter {} at {:.3} of the bound",
                pt.name, worst.1, worst.0
            );
            assert!(
                worst.0 <= 1.0,
                "{method:?} {}: parameter {} off by {} x bound",
                pt.name,
                worst.1,
                worst.0
            );
        }
    }
}

/// The derivatives are exact, not just close: the tyre's chain-rule shortcut (constant
/// parameters) and the plain dual evaluation (parameters seeded) agree to rounding.
#[test]
fn chain_rule_shortcut_equals_plain_duals() {
    use num_dual::DualSVec64;
    type D = DualSVec64<2>;
    for pt in points() {
        // state directions only: shortcut path (parameters constant)
        let seed = |v: f64, k: usize| D::from_re(v).derivative(k);
        let xa = pt.x.to_array();
        let mut xd: [D; NX] = xa.map(D::from_re);
        xd[0] = seed(xa[0], 0);
        xd[6] = seed(xa[6], 1);
        let ud = Input::from_array(&pt.u.to_array().map(D::from_re));
        let pc: Params<D> = pt.p.cast();
        let a = step_with(Integrator::Heun, &pc, &State::from_array(&xd), &ud, H).to_array();
        // same, but a parameter carries a (zero-weight) derivative so the shortcut is off
        let mut pz = pc;
        pz.v[P::pcx1 as usize] = D::from_re(pt.p.pcx1()).derivative(0) * 0.0 + pt.p.pcx1();
        let mut pz2 = pz;
        pz2.v[P::pdx1 as usize] = D::from_re(pt.p.pdx1()).derivative(1) * 1e-300;
        pz2.v[P::pdx1 as usize] = pz2.v[P::pdx1 as usize] + pt.p.pdx1() - 0.0;
        let b = step_with(Integrator::Heun, &pz2, &State::from_array(&xd), &ud, H).to_array();
        for i in 0..NX {
            let ea = a[i].eps.0.unwrap_or_default();
            let eb = b[i].eps.0.unwrap_or_default();
            for k in 0..2 {
                let s = ea[k].abs().max(1e-300);
                assert!(
                    (ea[k] - eb[k]).abs() <= 1e-12 * s + 1e-250,
                    "{} state {i} dir {k}: {} vs {}",
                    pt.name,
                    ea[k],
                    eb[k]
                );
            }
        }
    }
}

/// The filter's state + brake-pressure Jacobian equals those columns of the full one (the
/// same dual arithmetic on fewer directions: to rounding), and its next state the step.
#[test]
fn brake_jacobian_is_the_full_ones_columns() {
    for pt in points() {
        let full = dynamics::step_jacobian(&pt.p, &pt.x, &pt.u, H);
        let (next, dx, dp) = dynamics::BrakeJacobian::new(&pt.p).step(&pt.x, &pt.u, H);
        assert_eq!(next, full.next, "{}", pt.name);
        for i in 0..NX {
            for j in 0..NX {
                let (a, b) = (dx[(i, j)], full.dx[(i, j)]);
                assert!(
                    (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                    "{}: dx[{i},{j}] {a} vs {b}",
                    pt.name
                );
            }
            for w in 0..4 {
                let (a, b) = (dp[(i, w)], full.du[(i, 1 + w)]);
                assert!(
                    (a - b).abs() <= 1e-12 * b.abs().max(1e-3),
                    "{}: dp[{i},{w}] {a} vs {b}",
                    pt.name
                );
            }
        }
    }
}
