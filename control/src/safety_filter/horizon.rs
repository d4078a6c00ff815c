//! Horizon construction from one-step inputs: the filter sees only the present steering angle
//! and target yaw rate, so it extends them over the horizon from a short history (the last
//! invocation's sample) by holding them or by first-order extrapolation.

use serde::{Deserialize, Serialize};

/// How a one-step signal is extended over the horizon.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Extrapolation {
    /// Zero-order hold: the present value over the whole horizon.
    #[default]
    Hold,
    /// First-order: the present value plus its slope from the last two samples.
    Linear,
}

impl Extrapolation {
    /// The FMI integer code (0 hold, 1 linear).
    pub fn code(self) -> i32 {
        match self {
            Extrapolation::Hold => 0,
            Extrapolation::Linear => 1,
        }
    }

    /// From the FMI integer code.
    pub fn from_code(c: i32) -> Option<Self> {
        match c {
            0 => Some(Extrapolation::Hold),
            1 => Some(Extrapolation::Linear),
            _ => None,
        }
    }
}

/// The history of one signal: its previous sample and when it was taken.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct History {
    last: Option<(f64, f64)>,
}

impl History {
    /// Records sample `value` at time `t` and returns the slope [unit/s] against the previous
    /// sample (0 at the first sample or when no time has passed).
    pub fn push(&mut self, t: f64, value: f64) -> f64 {
        let slope = match self.last {
            Some((t0, v0)) if t > t0 => (value - v0) / (t - t0),
            _ => 0.0,
        };
        self.last = Some((t, value));
        slope
    }

    /// Forgets the history (a new run).
    pub fn clear(&mut self) {
        self.last = None;
    }
}

/// Values of a signal with present value `value` and slope `slope` at times `t_k = k dt`
/// after now, k = `from`..`from + n` (`from` = 0 includes the present), by `how`.
pub fn extend(
    how: Extrapolation,
    value: f64,
    slope: f64,
    dt: f64,
    from: f64,
    n: usize,
) -> Vec<f64> {
    (0..n)
        .map(|k| match how {
            Extrapolation::Hold => value,
            Extrapolation::Linear => value + slope * dt * (from + k as f64),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hold_and_linear_extension() {
        let mut h = History::default();
        assert_eq!(h.push(0.0, 1.0), 0.0);
        let s = h.push(0.005, 1.5);
        assert!((s - 100.0).abs() < 1e-9);
        assert_eq!(
            extend(Extrapolation::Hold, 1.5, s, 0.005, 0.5, 3),
            vec![1.5; 3]
        );
        let l = extend(Extrapolation::Linear, 1.5, s, 0.005, 1.0, 3);
        for (k, v) in l.iter().enumerate() {
            assert!((v - (1.5 + 0.5 * (k + 1) as f64)).abs() < 1e-12, "{l:?}");
        }
        // a repeated time gives no slope (no division by zero)
        assert_eq!(h.push(0.005, 3.0), 0.0);
        h.clear();
        assert_eq!(h.push(1.0, 9.0), 0.0);
    }
}
