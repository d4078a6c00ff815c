//! The right-hand side: the state terms (suspension, loads, the Magic Formula, kingpin
//! moments, radii, relaxation lengths: functions of the state only), then the rest (road-wheel
//! angles, velocities, slips, wheel spin, hydraulics, body) and the outputs.

use super::super::params::RefParams;
use super::derived::{Derived, MIRROR, SLIP_V_ABS_EPS, SLIP_V_ROUND};
use super::state::{four, idx, put, same_bits, REF_NX};
use super::vehicle::RefOutputs;
use crate::lanes::{self, sum4, swap_pairs, L4};
use crate::tyre::mf_full;
use crate::GRAVITY;

/// Per-substep quantities that only depend on inputs: kinematic steer, drive torques, the
/// delayed brake commands.
#[derive(Clone, Copy, Debug, Default)]
pub struct Prepared {
    /// Kinematic road-wheel angles [FL, FR] \[rad\].
    pub delta_kin: [f64; 2],
    /// Drive torques [N.m].
    pub drive: L4,
    /// Brake pressure commands after the dead time \[bar\].
    pub pressure_delayed: L4,
}

impl Prepared {
    /// True when every entry has the same bits in `other`.
    pub fn same_bits(&self, other: &Prepared) -> bool {
        let flat = |p: &Prepared| {
            let ([a, b], t, c) = (
                p.delta_kin,
                p.drive.to_array(),
                p.pressure_delayed.to_array(),
            );
            [a, b, t[0], t[1], t[2], t[3], c[0], c[1], c[2], c[3]]
        };
        same_bits(&flat(self), &flat(other))
    }
}

/// What an evaluation computes from the state alone, before the road-wheel angles enter:
/// body trigonometry, suspension forces, tyre loads, camber, the tyre forces (of the lagged
/// slips) and the kingpin moments, rolling radii and relaxation lengths. The steering-wheel
/// angle, drive torques and brake commands enter only after these ([`finish`]), so the AB2
/// memory keeps them and a new steering angle costs the rest of one evaluation, not a
/// restart ([`Ab2Memory`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StateTerms {
    /// sin roll, sin pitch, cos roll, cos pitch.
    pub trig: [f64; 4],
    /// Suspension compression from static \[m\].
    pub comp: L4,
    /// Spring and damper forces (static preload excluded) \[N\].
    pub fs: L4,
    /// Anti-roll bar forces \[N\].
    pub farb: L4,
    /// Tyre normal loads \[N\].
    pub fz: L4,
    /// Camber, outward positive \[rad\].
    pub camber: L4,
    /// Longitudinal tyre forces, wheel axes \[N\].
    pub fx: L4,
    /// Lateral tyre forces, wheel axes \[N\].
    pub fy: L4,
    /// Aligning moments [N.m].
    pub mz: L4,
    /// Moments about the kingpins [N.m] (front lanes; the rear ones are not used).
    pub mk: L4,
    /// Effective rolling radii \[m\].
    pub re: L4,
    /// Loaded radii \[m\].
    pub rl: L4,
    /// Longitudinal relaxation lengths \[m\].
    pub sig_k: L4,
    /// 1 + x^2 of the lateral relaxation length \[1\].
    pub q_a: L4,
    /// max(n, smin q): the lateral relaxation length times `q_a` \[m\].
    pub sig_a_q: L4,
}

/// The first part of an evaluation at state `s`: everything that depends on the state only
/// ([`StateTerms`]), with the four tyres in lanes of `V`.
#[inline(always)]
pub fn state_terms(p: &RefParams, d: &Derived, s: &[f64; REF_NX]) -> StateTerms {
    use idx::*;
    let sp = L4::splat;
    let tyre = &d.tyre_lanes;
    let mirror = MIRROR;
    let (zs, ws, phi, pr, th, q) = (s[ZS], s[WS], s[PHI], s[P], s[THETA], s[Q]);
    let (zu, wu, kap, tal) = (four(s, ZU), four(s, WU), four(s, KAPPA), four(s, TAN_ALPHA));
    // lanes 2, 3 (the rear wheels; lanes 0, 1 the front)
    let rear = lanes::lt(sp(0.5), L4::new([0.0, 0.0, 1.0, 1.0]));
    // sin and cos of roll and pitch in one kernel call
    let trig = lanes::sin_or_cos(L4::new([phi, th, phi, th]), rear).to_array();
    let (sphi, sth, cphi, cth) = (trig[0], trig[1], trig[2], trig[3]);
    let (xb, y) = (d.xb, d.y);

    // ---- suspension: compressions, spring + damper forces (static preload excluded)
    let zb = y.mul_add(sp(sphi), xb.mul_neg_add(sp(sth), sp(zs)));
    let wb = y.mul_add(sp(cphi * pr), xb.mul_neg_add(sp(cth * q), sp(ws)));
    let comp = zu - zb;
    let comp_rate = wu - wb;
    let fs = d.k.mul_add(comp, d.c * comp_rate);
    // anti-roll bars: K_arb / T^2 (c_left - c_right), the opposite force on the right wheel
    let farb = d.k_arb_lanes * (comp - swap_pairs(comp));

    // ---- tyre loads from the tyre deflections, camber
    let fz_static = d.fz_static;
    let fz = lanes::max_c(
        wu.mul_neg_add(sp(d.ct), zu.mul_neg_add(sp(d.kt), fz_static)),
        0.0,
    );
    let camber = d.camber_gain.mul_add(comp, mirror * phi);

    // ---- tyre forces from the lagged slips (left tyres mirrored)
    let f = mf_full(&tyre.consts, &tyre.extras, fz, mirror * tal, kap, camber);
    let (fx, fy, mz) = (f.fx, mirror * f.fy, mirror * f.mz);

    // ---- steering compliance: the moment about each front kingpin turns the wheel
    let mk = (mirror * fx).mul_add(
        sp(p.scrub_radius()),
        fy.mul_neg_add(sp(p.mechanical_trail()), mz),
    );

    // ---- rolling radii, relaxation lengths (PAC2002)
    let r0 = sp(p.tyre_r0());
    let rho = fz * d.inv_fz0;
    let re = lanes::atan(rho * p.breff())
        .mul_add(sp(p.dreff()), rho * p.freff())
        .mul_neg_add(sp(d.fz0_over_kt), r0);
    let rl = fz.mul_neg_add(sp(d.inv_kt), r0);
    let dfz = rho - 1.0;
    let smin = p.relaxation_length_min();
    let sig_k = lanes::max_c(
        fz * dfz.mul_add(sp(p.ptx2()), sp(p.ptx1())) * lanes::exp(dfz * -p.ptx3()) * d.r0_over_fz0,
        smin,
    );
    // sigma_alpha = max(n / q, smin) with q = xk^2 + 1 >= 1, i.e. max(n, smin q) / q
    let xk = fz * d.inv_pty2_fz0;
    let q_a = xk.mul_add(xk, sp(1.0));
    let n_a = xk * d.two_pty1_r0 * camber.abs().mul_neg_add(sp(p.pky3()), sp(1.0));
    let smin_q = q_a * smin;
    let sig_a_q = lanes::select(lanes::lt(n_a, smin_q), smin_q, n_a);
    StateTerms {
        trig,
        comp,
        fs,
        farb,
        fz,
        camber,
        fx,
        fy,
        mz,
        mk,
        re,
        rl,
        sig_k,
        q_a,
        sig_a_q,
    }
}

/// The model's right-hand side at state `s` (and, if `diag` is given, the outputs there),
/// with the four tyres in lanes.
#[inline(always)]
pub fn evaluate(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    diag: Option<&mut RefOutputs>,
) -> ([f64; REF_NX], StateTerms) {
    let t = state_terms(p, d, s);
    (finish(p, d, pre, s, &t, diag), t)
}

/// The second part of an evaluation: the right-hand side at state `s` from its
/// [`StateTerms`] `t` and the inputs `pre` (road-wheel angles, drive torques, delayed brake
/// commands); the outputs at `s` go to `diag` if given.
#[inline(always)]
pub fn finish(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    t: &StateTerms,
    diag: Option<&mut RefOutputs>,
) -> [f64; REF_NX] {
    use idx::*;
    let g = GRAVITY;
    let sp = L4::splat;
    let (vx, vy, r, yaw) = (s[VX], s[VY], s[R], s[YAW]);
    let (ws, pr, q) = (s[WS], s[P], s[Q]);
    let (wu, om, kap, tal, pb) = (
        four(s, WU),
        four(s, OMEGA),
        four(s, KAPPA),
        four(s, TAN_ALPHA),
        four(s, PRESSURE),
    );
    let [sphi, sth, cphi, cth] = t.trig;
    let (fz, fx, fy, mz) = (t.fz, t.fx, t.fy, t.mz);
    // lanes 0, 1 (the front wheels; lanes 2, 3 the rear)
    let front = lanes::lt(L4::new([0.0, 0.0, 1.0, 1.0]), sp(0.5));
    let (xb, y, x) = (d.xb, d.y, d.x);

    // lanes: the two front road-wheel angles, the yaw angle (mk * 0 adds nothing), 0; their
    // sines and cosines in one call, the rear lanes exactly (0, 1)
    let angles = t.mk.mul_add(
        d.kingpin_lanes,
        L4::new([pre.delta_kin[0], pre.delta_kin[1], yaw, 0.0]),
    );
    let (sdy, cdy) = lanes::sin_cos(angles);
    let sd = lanes::select(front, sdy, sp(0.0));
    let cd = lanes::select(front, cdy, sp(1.0));
    let (sy, cy) = (sdy.to_array()[2], cdy.to_array()[2]);

    // ---- forces in the yaw frame, contact-point velocities in wheel axes
    let fxb = fy.mul_neg_add(sd, fx * cd);
    let fyb = fx.mul_add(sd, fy * cd);
    let vxc = y.mul_neg_add(sp(r), sp(vx));
    let vyc = x.mul_add(sp(r), sp(vy));
    let vxw = vxc.mul_add(cd, vyc * sd);
    let vyw = vxc.mul_neg_add(sd, vyc * cd);
    let den = lanes::smooth_max(
        lanes::smooth_abs(vxw, SLIP_V_ABS_EPS),
        sp(p.slip_v_low()),
        SLIP_V_ROUND,
    );

    // ---- lagged slips: dkappa = a / sigma_kappa, dtan = b q / (sigma_alpha q): one
    //      division for both
    let (sig_k, sig_a_q) = (t.sig_k, t.sig_a_q);
    let slip_num = om.mul_add(t.re, -vxw);
    let inv = sp(1.0) / (sig_k * sig_a_q);
    let dkap = den.mul_neg_add(kap, slip_num) * (sig_a_q * inv);
    let dtal = den.mul_neg_add(tal, vyw) * (t.q_a * sig_k * inv);

    // ---- wheel spin, brakes
    let tb = d.brake_gain * lanes::max_c(pb, 0.0);
    let my = fz * d.qsy1_r0;
    let sgn = lanes::smooth_sign(om * d.inv_omega_eps);
    let dom = om.mul_neg_add(
        sp(p.wheel_damping()),
        t.rl.mul_neg_add(fx, (tb + my).mul_neg_add(sgn, pre.drive)),
    ) * d.inv_j;
    let dpb = (pre.pressure_delayed - pb) * d.inv_brake_lag;

    // ---- aero
    let v2 = vx * vx + vy * vy;
    let qa = 0.5 * p.air_density() * p.frontal_area();
    let drag = qa * p.drag_coefficient() * vx * v2.sqrt();
    let lift = [
        qa * p.lift_coefficient_front() * v2,
        qa * p.lift_coefficient_rear() * v2,
    ];

    // ---- whole car: forces and yaw moment; sprung mass: jacking, heave, roll (about the
    //      roll axis), pitch (ground-level axis). Wheel sums four at a time.
    let jack = d.jack * fyb;
    let fsa = t.fs + t.farb;
    let fv = fsa + jack;
    let sums1 = sum4(fxb, fyb, y.mul_neg_add(fxb, x * fyb), mz).to_array();
    let sums2 = sum4(fv, y * fsa, xb * fv, sp(0.0)).to_array();
    let sfx = sums1[0] - drag;
    let sfy = sums1[1];
    let smz = sums1[2] + sums1[3];
    let (m, ms) = (d.m, d.ms);
    let dws = (sums2[0] + lift[0] + lift[1]) * d.inv_ms;
    let mx = sums2[1];
    let my_p =
        -sums2[2] - d.xb.as_array()[0] * lift[0] - d.xb.as_array()[2] * lift[1] - drag * d.h_pitch;
    // lateral / roll: [m, -ms h c; -ms h c, Ix + ms h^2 c^2] [ay_o; p'] = [r1; r2]
    let h = d.h_roll;
    let b12 = -ms * h * cphi;
    let a22 = p.roll_inertia() + ms * h * h * cphi * cphi;
    let r1 = sfy - ms * h * pr * pr * sphi;
    let r2 = ms * g * h * sphi + mx + ms * h * h * cphi * sphi * pr * pr;
    let det = m * a22 - b12 * b12;
    // longitudinal / pitch: [m, ms h c; ms h c, Iy + ms h^2 c^2] [ax_o; q'] = [s1; s2]
    let hp = d.h_pitch;
    let c12 = ms * hp * cth;
    let b22 = p.pitch_inertia() + ms * hp * hp * cth * cth;
    let s1 = sfx + ms * hp * q * q * sth;
    let s2 = ms * g * hp * sth + my_p + ms * hp * hp * cth * sth * q * q;
    let det_p = m * b22 - c12 * c12;
    // one division for both determinants
    let inv = 1.0 / (det * det_p);
    let (inv_det, inv_det_p) = (det_p * inv, det * inv);
    let ay_o = (r1 * a22 - b12 * r2) * inv_det;
    let dp = (m * r2 - b12 * r1) * inv_det;
    let ax_o = (s1 * b22 - c12 * s2) * inv_det_p;
    let dq = (m * s2 - c12 * s1) * inv_det_p;

    // ---- unsprung masses (their own load transfer goes straight to the tyres)
    let du = d.du_lat * ay_o + d.du_lon * ax_o;
    let dwu = (fz - d.fz_static - t.fs - t.farb - jack - du) * d.inv_mu;

    // written four entries at a time, as the integrators read it (`LaneState`): a wider or
    // narrower read of entries just stored would wait for the stores (no store forwarding)
    let body = [
        [
            ax_o + vy * r,
            ay_o - vx * r,
            smz * d.inv_yaw_inertia,
            vx * cy - vy * sy,
        ],
        [vx * sy + vy * cy, r, ws, dws],
        [pr, dp, q, dq],
    ];
    let mut dx = [0.0; REF_NX];
    for (i, v) in body.into_iter().map(L4::new).enumerate() {
        put(&mut dx, 4 * i, v);
    }
    for (i, v) in [wu, dwu, dom, dkap, dtal, dpb].into_iter().enumerate() {
        put(&mut dx, ZU + 4 * i, v);
    }
    if let Some(o) = diag {
        // the outputs, in place (the state's own entries, then what was computed)
        let a = |v: L4| v.to_array();
        let st = |i: usize| [s[i], s[i + 1], s[i + 2], s[i + 3]];
        let delta = a(angles);
        let tan_slip = vyw / den;
        *o = RefOutputs {
            vx,
            vy,
            ax: sfx / m,
            ay: sfy / m,
            yaw_rate: r,
            yaw,
            x: s[X],
            y: s[Y],
            // atan2 by the lane kernel where v_x > 0 (the ratio is then finite), else libm's
            beta: if vx > 0.0 {
                lanes::atan(sp(vy / vx)).to_array()[0]
            } else {
                vy.atan2(vx)
            },
            roll: s[PHI],
            pitch: s[THETA],
            roll_rate: pr,
            pitch_rate: q,
            heave: s[ZS],
            wheel_speed: st(OMEGA),
            slip_ratio: a(slip_num / den),
            slip_angle: a(lanes::atan(tan_slip)),
            tyre_slip_ratio: st(KAPPA),
            tyre_slip_angle: a(lanes::atan(tal)),
            fz: a(fz),
            road_wheel_angle: [delta[0], delta[1]],
            brake_pressure_actual: st(PRESSURE),
            brake_torque: a(tb),
            tyre_fx: a(fx),
            tyre_fy: a(fy),
            tyre_mz: a(mz),
            camber: a(t.camber),
            suspension_compression: a(t.comp),
            rolling_radius: a(t.re),
            aero_drag: drag,
            aero_lift: lift,
        };
    }
    dx
}

/// One evaluation of the model ([`evaluate`]), compiled once: the integrators call it through
/// here, so the sub-step loop holds no inlined copies of the model (one copy fits the
/// instruction cache; five did not). Its [`StateTerms`] go to `terms` if given.
#[inline(never)]
pub fn eval(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    diag: Option<&mut RefOutputs>,
    terms: Option<&mut StateTerms>,
) -> [f64; REF_NX] {
    let (dx, t) = evaluate(p, d, pre, s, diag);
    if let Some(out) = terms {
        *out = t;
    }
    dx
}

/// [`finish`] alone, compiled once: the right-hand side at `s` from its known [`StateTerms`]
/// (the same bits as [`eval`] at `s`).
#[inline(never)]
pub fn eval_finish(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    terms: &StateTerms,
) -> [f64; REF_NX] {
    finish(p, d, pre, s, terms, None)
}

/// One evaluation of the model at `s` (the outputs there to `diag`, its [`StateTerms`] to
/// `terms`, if given).
pub fn evaluate_once(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    diag: Option<&mut RefOutputs>,
    terms: Option<&mut StateTerms>,
) -> [f64; REF_NX] {
    eval(p, d, pre, s, diag, terms)
}
