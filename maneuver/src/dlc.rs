//! ISO 3888 double lane change: the cone courses of ISO 3888-1 (severe lane change) and
//! ISO 3888-2 (obstacle avoidance), a smooth reference path through them, a preview
//! path-following driver, and the cone-hit count that scores a run.
//!
//! Course dimensions (b = vehicle width), from ../shared/REFERENCE-DATA.md, "ISO 3888 double
//! lane change":
//!
//! | | lane 1 | gap | lane 2 | gap | lane 3 | offset of lane 2 |
//! |---|---|---|---|---|---|---|
//! | ISO 3888-1 | 15 m, 1.1b+0.25 | 30 m | 25 m, 1.2b+0.25 | 25 m | 15 m, 1.3b+0.25 | 3.5 m |
//! | ISO 3888-2 | 12 m, 1.1b+0.25 | 13.5 m | 11 m, b+1 | 12.5 m | 12 m, 3 m | 1 m beyond lane 1 edge |
//!
//! Lane 1 is centred on y = 0 and the change is to the left (+y). Our reading of the
//! offsets (the edges they are measured between are not in REFERENCE-DATA.md; unverified
//! against the standards' figures): ISO 3888-1 lane 2's right edge lies 3.5 m left of lane 1's
//! right edge; ISO 3888-2 lane 2's right edge lies 1 m left of lane 1's left edge; in both,
//! lane 3's right edge is in line with lane 1's right edge.

use super::Pose;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Which standard's course.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DlcStandard {
    /// ISO 3888-1, double lane change (severe lane change).
    Iso3888_1,
    /// ISO 3888-2, obstacle avoidance lane change.
    Iso3888_2,
}

/// One cone-lined lane section: the vehicle must stay inside y_min..y_max over x_start..x_end.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lane {
    /// Where the section begins \[m\].
    pub x_start: f64,
    /// Where it ends \[m\].
    pub x_end: f64,
    /// Right boundary \[m\].
    pub y_min: f64,
    /// Left boundary \[m\].
    pub y_max: f64,
}

impl Lane {
    /// Centre line \[m\].
    pub fn centre(&self) -> f64 {
        0.5 * (self.y_min + self.y_max)
    }
    /// Width \[m\].
    pub fn width(&self) -> f64 {
        self.y_max - self.y_min
    }
}

/// A quintic (minimum-jerk) transition of the reference path from `y0` at `x0` to `y1` at
/// `x1`: y = y0 + (y1 - y0) S(u), S(u) = 10u^3 - 15u^4 + 6u^5, continuous in slope and
/// curvature at both ends.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// Start \[m\].
    pub x0: f64,
    /// End \[m\].
    pub x1: f64,
    /// Lateral position before \[m\].
    pub y0: f64,
    /// Lateral position after \[m\].
    pub y1: f64,
}

fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
}

impl Transition {
    fn y(&self, x: f64) -> f64 {
        self.y0 + (self.y1 - self.y0) * smoothstep((x - self.x0) / (self.x1 - self.x0))
    }
}

/// A double-lane-change course and its reference path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DlcCourse {
    /// The standard.
    pub standard: DlcStandard,
    /// Vehicle width b \[m\].
    pub vehicle_width: f64,
    /// The three lanes, in order along x.
    pub lanes: [Lane; 3],
    /// The two transitions of the reference path (lane 1 -> 2, lane 2 -> 3).
    pub transitions: [Transition; 2],
}

/// Share of a lane's free width (lane width minus vehicle width, per side) the reference
/// path may use where a transition reaches into a lane; ours: half, which leaves the other
/// half as margin for the driver's tracking error.
pub const PATH_SLACK_SHARE: f64 = 0.5;

impl DlcCourse {
    /// The course of `standard` for a vehicle of width `b` \[m\], lane 1 starting at `x0` \[m\].
    pub fn new(standard: DlcStandard, b: f64, x0: f64) -> Self {
        // (length of lane 1, gap 1, lane 2, gap 2, lane 3) and widths, REFERENCE-DATA.md.
        let (l1, g1, l2, g2, l3, w1, w2, w3) = match standard {
            DlcStandard::Iso3888_1 => (
                15.0,
                30.0,
                25.0,
                25.0,
                15.0,
                1.1 * b + 0.25,
                1.2 * b + 0.25,
                1.3 * b + 0.25,
            ),
            DlcStandard::Iso3888_2 => (12.0, 13.5, 11.0, 12.5, 12.0, 1.1 * b + 0.25, b + 1.0, 3.0),
        };
        let lane1 = Lane {
            x_start: x0,
            x_end: x0 + l1,
            y_min: -0.5 * w1,
            y_max: 0.5 * w1,
        };
        let lane2_right = match standard {
            DlcStandard::Iso3888_1 => lane1.y_min + 3.5,
            DlcStandard::Iso3888_2 => lane1.y_max + 1.0,
        };
        let lane2 = Lane {
            x_start: lane1.x_end + g1,
            x_end: lane1.x_end + g1 + l2,
            y_min: lane2_right,
            y_max: lane2_right + w2,
        };
        let lane3 = Lane {
            x_start: lane2.x_end + g2,
            x_end: lane2.x_end + g2 + l3,
            y_min: lane1.y_min,
            y_max: lane1.y_min + w3,
        };
        let lanes = [lane1, lane2, lane3];
        let transitions = [
            Self::transition(&lane1, &lane2, b, l2 * 0.5),
            Self::transition(&lane2, &lane3, b, l2 * 0.5),
        ];
        DlcCourse {
            standard,
            vehicle_width: b,
            lanes,
            transitions,
        }
    }

    /// The transition between the centre lines of lanes `a` and `c`, reaching into both
    /// lanes by the same length e (at most `max_reach`), the largest for which the path stays
    /// within PATH_SLACK_SHARE of each lane's free width at the lane's end or start.
    fn transition(a: &Lane, c: &Lane, b: f64, max_reach: f64) -> Transition {
        let h = (c.centre() - a.centre()).abs();
        let gap = c.x_start - a.x_end;
        let slack = |l: &Lane| (0.5 * (l.width() - b)).max(0.0) * PATH_SLACK_SHARE;
        let allowed = slack(a).min(slack(c));
        // Largest u0 with h S(u0) <= allowed (S increases on [0, 1/2]).
        let (mut lo, mut hi) = (0.0, 0.5);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if h * smoothstep(mid) <= allowed {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        // u0 = e / (gap + 2e)  =>  e = u0 gap / (1 - 2 u0)
        let e = (lo * gap / (1.0 - 2.0 * lo)).min(max_reach);
        Transition {
            x0: a.x_end - e,
            x1: c.x_start + e,
            y0: a.centre(),
            y1: c.centre(),
        }
    }

    /// Lateral position of the reference path at `x` \[m\]: lane 1's centre line before the
    /// course, the transitions, lane 3's centre line after it.
    pub fn reference_y(&self, x: f64) -> f64 {
        let [t1, t2] = &self.transitions;
        if x < t2.x0 {
            t1.y(x)
        } else {
            t2.y(x)
        }
    }

    /// Heading of the reference path at `x` \[rad\].
    pub fn reference_heading(&self, x: f64) -> f64 {
        let d = 1e-3;
        ((self.reference_y(x + d) - self.reference_y(x - d)) / (2.0 * d)).atan()
    }

    /// Where the course ends \[m\].
    pub fn x_end(&self) -> f64 {
        self.lanes[2].x_end
    }

    /// The cones: both boundaries of every lane, at its start, its end, and evenly in between
    /// no more than `max_spacing` \[m\] apart. (The standards place cones at fixed stations;
    /// this even layout is ours and counts a body that leaves a lane between stations too.)
    pub fn cones(&self, max_spacing: f64) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        for l in &self.lanes {
            let n = ((l.x_end - l.x_start) / max_spacing).ceil().max(1.0) as usize;
            for i in 0..=n {
                let x = l.x_start + (l.x_end - l.x_start) * i as f64 / n as f64;
                out.push((x, l.y_min));
                out.push((x, l.y_max));
            }
        }
        out
    }

    /// Number of distinct cones a rectangular body (`length` x `width` \[m\], centred on the
    /// pose's position and aligned with its yaw) touches along `trajectory`; cones are
    /// points placed as [`DlcCourse::cones`] with spacing 3 m, inflated by `cone_radius` \[m\].
    pub fn cone_hits(
        &self,
        trajectory: &[(f64, f64, f64)],
        length: f64,
        width: f64,
        cone_radius: f64,
    ) -> usize {
        let cones = self.cones(3.0);
        let mut hit = vec![false; cones.len()];
        for &(x, y, yaw) in trajectory {
            let (s, c) = yaw.sin_cos();
            for (k, &(cx, cy)) in cones.iter().enumerate() {
                if hit[k] || (cx - x).abs() > length {
                    continue;
                }
                // Cone in the body frame.
                let (dx, dy) = (cx - x, cy - y);
                let (bx, by) = (c * dx + s * dy, -s * dx + c * dy);
                if bx.abs() <= 0.5 * length + cone_radius && by.abs() <= 0.5 * width + cone_radius {
                    hit[k] = true;
                }
            }
        }
        hit.iter().filter(|&&h| h).count()
    }

    /// Smallest clearance \[m\] between the lane boundaries and the body's corners over the
    /// samples of `trajectory` whose corners lie within a lane section (negative: outside).
    pub fn min_clearance(&self, trajectory: &[(f64, f64, f64)], length: f64, width: f64) -> f64 {
        let mut best = f64::INFINITY;
        for &(x, y, yaw) in trajectory {
            let (s, c) = yaw.sin_cos();
            for (px, py) in [(0.5, 0.5), (0.5, -0.5), (-0.5, 0.5), (-0.5, -0.5)] {
                let (lx, ly) = (px * length, py * width);
                let (cx, cy) = (x + c * lx - s * ly, y + s * lx + c * ly);
                for l in &self.lanes {
                    if (l.x_start..=l.x_end).contains(&cx) {
                        best = best.min(cy - l.y_min).min(l.y_max - cy);
                    }
                }
            }
        }
        best
    }
}

/// Settings of the preview path follower.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FollowerParams {
    /// Preview time \[s\]: the look-ahead distance is max(min_preview, preview_time vx).
    /// Ours: 0.15 s, shorter than a human's preview (pure pursuit cuts corners in proportion
    /// to its look-ahead, and the ISO 3888-2 lanes leave 0.2 m either side; tested below).
    pub preview_time: f64,
    /// Minimum look-ahead distance \[m\] (ours).
    pub min_preview: f64,
    /// Wheelbase \[m\] (BMW 320i of REFERENCE-DATA.md: 1.156 + 1.423).
    pub wheelbase: f64,
    /// Understeer gradient used to turn path curvature into steer [s^2/m] (the target
    /// yaw-rate default of the `control` crate's target).
    pub understeer_gradient: f64,
    /// Steering ratio \[1\] (REFERENCE-DATA.md, typical 15).
    pub steering_ratio: f64,
    /// Largest steering-wheel angle \[rad\]: 540 deg (human drivers reached 578 deg in NHTSA's
    /// lane-change study, DOT HS 809 875).
    pub max_angle: f64,
    /// Largest steering-wheel rate [rad/s]: 1200 deg/s, about the peak of the FMVSS 126
    /// sine at 270 deg (REFERENCE-DATA.md: 1190 deg/s), which steering robots and quick
    /// human drivers reach.
    pub max_rate: f64,
}

impl Default for FollowerParams {
    fn default() -> Self {
        FollowerParams {
            preview_time: 0.15,
            min_preview: 3.0,
            wheelbase: 2.579,
            understeer_gradient: 0.0024,
            steering_ratio: 15.0,
            max_angle: 540.0 * PI / 180.0,
            max_rate: 1200.0 * PI / 180.0,
        }
    }
}

/// A pure-pursuit driver with preview (Coulter, "Implementation of the Pure Pursuit Path
/// Tracking Algorithm", CMU-RI-TR-92-01, 1992): it aims at the point of the reference path
/// one look-ahead distance ahead, steers the arc through it, curvature k = 2 sin(alpha)/Ld
/// (alpha: bearing of the point in the vehicle frame), and turns the curvature into a
/// road-wheel angle with the steady-state single-track relation delta = (L + K_us vx^2) k,
/// i.e. it asks for the yaw rate vx k. Angle and rate limits stand for the driver's arms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathFollower {
    /// The course it follows.
    pub course: DlcCourse,
    /// Its settings.
    pub params: FollowerParams,
    /// The last steering-wheel angle \[rad\] (for the rate limit).
    pub last: f64,
}

impl PathFollower {
    /// A follower at rest on `course`.
    pub fn new(course: DlcCourse, params: FollowerParams) -> Self {
        PathFollower {
            course,
            params,
            last: 0.0,
        }
    }

    /// The unlimited steering-wheel angle \[rad\] for `pose`.
    pub fn demand(&self, pose: &Pose) -> f64 {
        let p = &self.params;
        let ld = p.min_preview.max(p.preview_time * pose.vx.abs());
        // The path is a graph y(x) nearly along +x: the point at distance ld from the vehicle.
        let (mut lo, mut hi) = (pose.x, pose.x + 2.0 * ld);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            let d = (mid - pose.x).hypot(self.course.reference_y(mid) - pose.y);
            if d < ld {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let tx = 0.5 * (lo + hi);
        let ty = self.course.reference_y(tx);
        let alpha = (ty - pose.y).atan2(tx - pose.x) - pose.yaw;
        let kappa = 2.0 * alpha.sin() / ld;
        let delta = (p.wheelbase + p.understeer_gradient * pose.vx * pose.vx) * kappa;
        p.steering_ratio * delta
    }

    /// The steering-wheel angle \[rad\] for `pose` after a step of `h` \[s\] from the last
    /// output, within the angle and rate limits.
    pub fn steer(&mut self, pose: &Pose, h: f64) -> f64 {
        let p = &self.params;
        let want = self.demand(pose).clamp(-p.max_angle, p.max_angle);
        let dmax = p.max_rate * h;
        self.last += (want - self.last).clamp(-dmax, dmax);
        self.last
    }

    /// Starts the rate limiter at the unlimited demand of `pose` (no start-up ramp).
    pub fn reset(&mut self, pose: &Pose) {
        let p = &self.params;
        self.last = self.demand(pose).clamp(-p.max_angle, p.max_angle);
    }

    /// Signed distance of `pose` from the reference path, positive to the left \[m\].
    pub fn lateral_error(&self, pose: &Pose) -> f64 {
        pose.y - self.course.reference_y(pose.x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamics::bicycle::{SingleTrack, SingleTrackParams};

    const B: f64 = 1.61;

    #[test]
    fn iso3888_2_geometry() {
        let c = DlcCourse::new(DlcStandard::Iso3888_2, B, 10.0);
        let [l1, l2, l3] = c.lanes;
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(l1.x_start, 10.0) && close(l1.x_end, 22.0));
        assert!(close(l2.x_start, 35.5) && close(l2.x_end, 46.5));
        assert!(close(l3.x_start, 59.0) && close(l3.x_end, 71.0));
        assert!(close(l1.width(), 1.1 * B + 0.25));
        assert!(close(l2.width(), B + 1.0));
        assert!(close(l3.width(), 3.0));
        assert!(close(l1.centre(), 0.0));
        assert!(close(l2.y_min, l1.y_max + 1.0));
        assert!(close(l3.y_min, l1.y_min));
    }

    #[test]
    fn iso3888_1_geometry() {
        let c = DlcCourse::new(DlcStandard::Iso3888_1, B, 0.0);
        let [l1, l2, l3] = c.lanes;
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(l1.x_end, 15.0) && close(l2.x_start, 45.0) && close(l2.x_end, 70.0));
        assert!(close(l3.x_start, 95.0) && close(l3.x_end, 110.0));
        assert!(close(l1.width(), 1.1 * B + 0.25));
        assert!(close(l2.width(), 1.2 * B + 0.25));
        assert!(close(l3.width(), 1.3 * B + 0.25));
        assert!(close(l2.y_min - l1.y_min, 3.5));
        assert!(close(c.x_end(), 110.0));
    }

    #[test]
    fn reference_path_stays_inside_every_lane_with_a_margin() {
        for std in [DlcStandard::Iso3888_1, DlcStandard::Iso3888_2] {
            let c = DlcCourse::new(std, B, 0.0);
            for l in &c.lanes {
                let mut x = l.x_start;
                while x <= l.x_end {
                    let y = c.reference_y(x);
                    let slack = 0.5 * (l.width() - B);
                    assert!(
                        y - 0.5 * B >= l.y_min + 0.49 * slack - 1e-9
                            && y + 0.5 * B <= l.y_max - 0.49 * slack + 1e-9,
                        "{std:?}: x {x}, y {y}, lane {l:?}"
                    );
                    x += 0.05;
                }
            }
            // Continuous and flat at both ends.
            assert_eq!(c.reference_y(-50.0), 0.0);
            assert!((c.reference_y(c.x_end() + 50.0) - c.lanes[2].centre()).abs() < 1e-12);
        }
    }

    #[test]
    fn cones_and_hits() {
        let c = DlcCourse::new(DlcStandard::Iso3888_2, B, 0.0);
        let cones = c.cones(3.0);
        assert!(cones.contains(&(0.0, c.lanes[0].y_min)));
        assert!(cones.contains(&(c.x_end(), c.lanes[2].y_max)));
        // Driving straight on through touches no cone but bypasses lane 2: the clearance
        // (corners against the boundaries of the lane they are in) is negative.
        let straight: Vec<_> = (0..800).map(|i| (i as f64 * 0.1, 0.0, 0.0)).collect();
        assert_eq!(c.cone_hits(&straight, 4.5, B, 0.0), 0);
        assert!(c.min_clearance(&straight, 4.5, B) < -1.0);
        // A body driving along lane 2's right boundary knocks down its cones.
        let y2 = c.lanes[1].y_min;
        let along: Vec<_> = (0..800).map(|i| (i as f64 * 0.1, y2, 0.0)).collect();
        let n_lane2 = cones.iter().filter(|(_, y)| *y == y2).count();
        assert!(c.cone_hits(&along, 4.5, B, 0.0) >= n_lane2);
    }

    /// The kinematic bicycle (rear-axle reference): x' = v cos psi, y' = v sin psi,
    /// psi' = v tan(delta) / L.
    fn kinematic_run(course: &DlcCourse, speed: f64) -> Vec<(f64, f64, f64)> {
        let p = FollowerParams {
            understeer_gradient: 0.0,
            ..FollowerParams::default()
        };
        let mut f = PathFollower::new(course.clone(), p);
        let (mut x, mut y, mut psi) = (-30.0, 0.0, 0.0);
        let h = 1e-3;
        let mut out = vec![];
        f.reset(&Pose {
            x,
            y,
            yaw: psi,
            vx: speed,
        });
        while x < course.x_end() + 20.0 {
            let swa = f.steer(
                &Pose {
                    x,
                    y,
                    yaw: psi,
                    vx: speed,
                },
                h,
            );
            let delta = swa / p.steering_ratio;
            x += speed * psi.cos() * h;
            y += speed * psi.sin() * h;
            psi += speed * delta.tan() / p.wheelbase * h;
            out.push((x, y, psi));
        }
        out
    }

    #[test]
    fn follower_stays_inside_iso3888_2_lanes_on_a_kinematic_bicycle_at_80_kmh() {
        let c = DlcCourse::new(DlcStandard::Iso3888_2, B, 0.0);
        let traj = kinematic_run(&c, 80.0 / 3.6);
        assert_eq!(c.cone_hits(&traj, 4.5, B, 0.0), 0);
        let clear = c.min_clearance(&traj, 4.5, B);
        assert!(clear > 0.0, "clearance {clear}");
    }

    #[test]
    fn follower_stays_inside_iso3888_1_lanes_on_a_kinematic_bicycle_at_80_kmh() {
        let c = DlcCourse::new(DlcStandard::Iso3888_1, B, 0.0);
        let traj = kinematic_run(&c, 80.0 / 3.6);
        assert_eq!(c.cone_hits(&traj, 4.5, B, 0.0), 0);
        assert!(c.min_clearance(&traj, 4.5, B) > 0.0);
    }

    fn single_track_run(std: DlcStandard, speed: f64) -> (DlcCourse, Vec<(f64, f64, f64)>) {
        let c = DlcCourse::new(std, B, 0.0);
        let mut f = PathFollower::new(c.clone(), FollowerParams::default());
        let mut v = SingleTrack::new(SingleTrackParams::default(), speed);
        v.x = -30.0;
        f.reset(&Pose::from(&v));
        let mut traj = vec![];
        while v.x < c.x_end() + 10.0 {
            let swa = f.steer(&Pose::from(&v), 1e-3);
            v.advance(swa, 1e-3);
            traj.push((v.x, v.y, v.yaw));
        }
        (c, traj)
    }

    #[test]
    fn follower_drives_the_iso3888_1_course_on_the_single_track_model_at_80_kmh() {
        // ISO 3888-1 at 80 km/h is within the friction limit; the dynamic single-track model
        // with the follower's understeer compensation stays inside the lanes.
        let (c, traj) = single_track_run(DlcStandard::Iso3888_1, 80.0 / 3.6);
        assert_eq!(c.cone_hits(&traj, 4.5, B, 0.0), 0);
        assert!(c.min_clearance(&traj, 4.5, B) > 0.05);
    }

    #[test]
    fn follower_drives_the_iso3888_2_course_on_the_single_track_model_at_50_kmh() {
        // ISO 3888-2's lateral offset over 13.5 m needs more than 1 g at 80 km/h on this path,
        // so a friction-limited plant leaves the lanes there (the kinematic model does not);
        // at 50 km/h the single-track model (mu 1) stays inside.
        let (c, traj) = single_track_run(DlcStandard::Iso3888_2, 50.0 / 3.6);
        assert_eq!(c.cone_hits(&traj, 4.5, B, 0.0), 0);
        assert!(c.min_clearance(&traj, 4.5, B) > 0.05);
        let (c, traj) = single_track_run(DlcStandard::Iso3888_2, 80.0 / 3.6);
        assert!(c.cone_hits(&traj, 4.5, B, 0.0) > 0);
    }
}
