//! Fault injection for brake-pressure proposals: a deliberately faulty "AI" made from a good
//! controller, so that the safety filter's corrections can be seen before any RL policy
//! exists. Swapping left and right inverts the yaw moment of one-sided braking (the
//! paper's failure case: a yaw moment in the wrong direction).

use serde::{Deserialize, Serialize};

/// The fault applied to four wheel pressures (FL, FR, RL, RR).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Fault {
    /// No fault: the pressures pass unchanged.
    #[default]
    None,
    /// Left and right swapped (FL <-> FR, RL <-> RR): the yaw moment is inverted.
    SwapLeftRight,
    /// Front and rear swapped (FL <-> RL, FR <-> RR).
    SwapFrontRear,
    /// Every pressure released (a controller that has stopped acting).
    Release,
    /// Diagonals swapped (FL <-> RR, FR <-> RL): the yaw moment inverted and moved to the
    /// other axle (an outer-front oversteer intervention becomes an inner-rear one).
    SwapDiagonal,
}

impl Fault {
    /// All faults, in the order of their codes.
    pub const ALL: [Fault; 5] = [
        Fault::None,
        Fault::SwapLeftRight,
        Fault::SwapFrontRear,
        Fault::Release,
        Fault::SwapDiagonal,
    ];

    /// The FMI integer code (0 none, 1 swap left/right, 2 swap front/rear, 3 release,
    /// 4 swap diagonals).
    pub fn code(self) -> i32 {
        Fault::ALL.iter().position(|f| *f == self).unwrap_or(0) as i32
    }

    /// From the FMI integer code.
    pub fn from_code(c: i32) -> Option<Self> {
        usize::try_from(c)
            .ok()
            .and_then(|i| Fault::ALL.get(i).copied())
    }

    /// The faulty pressures.
    pub fn apply(self, p: [f64; 4]) -> [f64; 4] {
        match self {
            Fault::None => p,
            Fault::SwapLeftRight => [p[1], p[0], p[3], p[2]],
            Fault::SwapFrontRear => [p[2], p[3], p[0], p[1]],
            Fault::Release => [0.0; 4],
            Fault::SwapDiagonal => [p[3], p[2], p[1], p[0]],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_and_codes() {
        let p = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(Fault::None.apply(p), p);
        assert_eq!(Fault::SwapLeftRight.apply(p), [2.0, 1.0, 4.0, 3.0]);
        assert_eq!(Fault::SwapFrontRear.apply(p), [3.0, 4.0, 1.0, 2.0]);
        assert_eq!(Fault::Release.apply(p), [0.0; 4]);
        assert_eq!(Fault::SwapDiagonal.apply(p), [4.0, 3.0, 2.0, 1.0]);
        for f in Fault::ALL {
            assert_eq!(Fault::from_code(f.code()), Some(f));
        }
        assert_eq!(Fault::from_code(5), None);
        assert_eq!(Fault::from_code(-1), None);
    }

    /// Swapping sides inverts the yaw moment of braking: a brake force on a left wheel yaws
    /// the car left, on a right wheel right, so per axle the moment goes with p_left - p_right.
    #[test]
    fn swap_inverts_the_yaw_moment() {
        let moment = |p: [f64; 4]| (p[0] - p[1]) * 15.0 + (p[2] - p[3]) * 7.7;
        let p = [0.0, 0.0, 40.0, 0.0];
        assert!(moment(p) > 0.0);
        assert_eq!(moment(Fault::SwapLeftRight.apply(p)), -moment(p));
        let q = [40.0, 0.0, 0.0, 0.0];
        assert!(moment(Fault::SwapDiagonal.apply(q)) < 0.0 && moment(q) > 0.0);
    }
}
