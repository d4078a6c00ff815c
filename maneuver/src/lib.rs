//! Maneuvers: the steering a driver applies in the tests the paper trains and evaluates on
//! (FMVSS 126 sine with dwell, J-turn, ISO 3888 double lane change, free driving), the
//! procedures and criteria around them (slowly increasing steer, BOS/COS, yaw-rate ratios,
//! lateral displacement, cone hits) and the filters the FMVSS 126 evaluation prescribes.
//! What a test procedure is, not a decision: the `driver` FMU is a thin adapter over
//! [`Maneuver`], the master's metrics call the criteria, and learning builds its episodes
//! from them. FMI-free; depends only on `dynamics` (gravity, and the vehicle models the
//! procedures are tested on, [`plants`]).
//!
//! Numbers come from ../shared/REFERENCE-DATA.md (which names the primary sources); each is
//! cited where it is defined.

#![warn(missing_docs)]

pub mod dlc;
pub mod filter;
pub mod fmvss126;
pub mod free;
pub mod jturn;
pub mod plants;

use serde::{Deserialize, Serialize};

/// Direction of a steering input: left is counter-clockwise at the steering wheel and a
/// positive angle (ISO 8855, CONVENTIONS.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Direction {
    /// Counter-clockwise, positive.
    Left,
    /// Clockwise, negative.
    Right,
}

impl Direction {
    /// +1 for left, -1 for right.
    pub fn sign(self) -> f64 {
        match self {
            Direction::Left => 1.0,
            Direction::Right => -1.0,
        }
    }

    /// Left for a positive (or zero) sign, right for a negative one.
    pub fn from_sign(s: f64) -> Self {
        if s < 0.0 {
            Direction::Right
        } else {
            Direction::Left
        }
    }
}

/// What a driver sees of the vehicle: ground-frame position and yaw, forward speed.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Ground-frame x \[m\].
    pub x: f64,
    /// Ground-frame y \[m\].
    pub y: f64,
    /// Yaw angle \[rad\].
    pub yaw: f64,
    /// Longitudinal speed [m/s].
    pub vx: f64,
}

/// One maneuver, as a steering program a driver runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[allow(clippy::large_enum_variant)]
pub enum Maneuver {
    /// No steering: straight ahead.
    Straight,
    /// FMVSS 126 sine with dwell.
    SineWithDwell(fmvss126::SineWithDwell),
    /// A ramp to an amplitude, held: the FMVSS 126 slowly increasing steer (13.5 deg/s).
    SteerRamp(jturn::RampHold),
    /// J-turn: a fast ramp to an amplitude, held.
    JTurn(jturn::RampHold),
    /// ISO 3888 double lane change, driven by the preview path follower.
    LaneChange(dlc::PathFollower),
    /// Human-like random steering.
    FreeDriving(free::HumanSteering),
    /// Replay of a recorded steering trace.
    Replay(free::SteeringTable),
}

/// Times a metric needs to place its windows; `None` when the maneuver has no such instant
/// known in advance.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Markers {
    /// Commanded beginning of steer: the steering first reaches 5 deg \[s\].
    pub bos_time: Option<f64>,
    /// Commanded completion of steer \[s\]: for the sine with dwell the return to zero after
    /// the dwell; for ramps the end of the ramp.
    pub cos_time: Option<f64>,
}

impl Maneuver {
    /// Prepares the maneuver for a run starting at `t` with the vehicle at `pose`.
    pub fn reset(&mut self, _t: f64, pose: &Pose) {
        if let Maneuver::LaneChange(f) = self {
            f.reset(pose);
        }
    }

    /// The steering-wheel angle \[rad\] at time `t`, `h` \[s\] after the previous call, with the
    /// vehicle at `pose` (only the path follower looks at it).
    pub fn steer(&mut self, t: f64, pose: &Pose, h: f64) -> f64 {
        match self {
            Maneuver::Straight => 0.0,
            Maneuver::SineWithDwell(s) => s.angle(t),
            Maneuver::SteerRamp(r) | Maneuver::JTurn(r) => r.angle(t),
            Maneuver::LaneChange(f) => f.steer(pose, h),
            Maneuver::FreeDriving(g) => g.angle(t),
            Maneuver::Replay(r) => r.angle(t),
        }
    }

    /// The maneuver's markers.
    pub fn markers(&self) -> Markers {
        match self {
            Maneuver::SineWithDwell(s) => Markers {
                bos_time: s.bos_time(),
                cos_time: Some(s.cos_time()),
            },
            Maneuver::SteerRamp(r) | Maneuver::JTurn(r) => Markers {
                bos_time: r.bos_time(),
                cos_time: Some(r.ramp_end()),
            },
            _ => Markers::default(),
        }
    }

    /// Whether the maneuver is under way at `t` with the vehicle at `pose`: for profiles from
    /// their start to their end (for the sine with dwell, to COS + 1.75 s, the last instant
    /// its criteria look at); for the lane change while the vehicle is on the course.
    pub fn active(&self, t: f64, pose: &Pose) -> bool {
        match self {
            Maneuver::Straight => false,
            Maneuver::SineWithDwell(s) => {
                t >= s.start_time && t <= s.cos_time() + fmvss126::RATIO_1750_TIME
            }
            Maneuver::SteerRamp(r) | Maneuver::JTurn(r) => t >= r.start_time,
            Maneuver::LaneChange(f) => {
                pose.x >= f.course.lanes[0].x_start && pose.x <= f.course.x_end()
            }
            Maneuver::FreeDriving(g) => {
                t >= g.params.start_time && t <= g.params.start_time + g.params.duration
            }
            Maneuver::Replay(r) => t >= r.time[0] && t <= r.time[r.time.len() - 1],
        }
    }
}

/// Linear interpolation of `v` sampled at increasing `t`, clamped at the ends.
pub fn interpolate(t: &[f64], v: &[f64], at: f64) -> f64 {
    match t.partition_point(|&x| x < at) {
        0 => v[0],
        i if i >= t.len() => v[t.len() - 1],
        i => {
            let (t0, t1) = (t[i - 1], t[i]);
            let s = if t1 > t0 { (at - t0) / (t1 - t0) } else { 1.0 };
            v[i - 1] + s * (v[i] - v[i - 1])
        }
    }
}
