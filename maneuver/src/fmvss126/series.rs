//! The amplitude series of the full test (S7.9.2, S7.9.3): 1.5A in steps of 0.5A up to the
//! greater of 6.5A and 270 deg (never above 300 deg), counter-clockwise first, then
//! clockwise.

use super::DEG;
use crate::Direction;
use serde::{Deserialize, Serialize};

/// First series amplitude in units of A (S7.9.3: 1.5A).
pub const SERIES_START: f64 = 1.5;
/// Amplitude increment in units of A (S7.9.3: 0.5A).
pub const SERIES_STEP: f64 = 0.5;
/// The series runs to at least this many A ... (S7.9.3: 6.5A)
pub const SERIES_END_A: f64 = 6.5;
/// ... or to at least this steering angle, whichever is greater \[rad\] (S7.9.3: 270 deg) ...
pub const SERIES_END_MIN: f64 = 270.0 * DEG;
/// ... but never beyond this angle \[rad\] (S7.9.3: 300 deg).
pub const SERIES_END_MAX: f64 = 300.0 * DEG;
/// Lateral displacement applies to runs of at least this many A (S5.2.3: 5A and greater).
pub const RESPONSIVENESS_FROM_A: f64 = 5.0;

/// The amplitudes of one series [same unit as `a`, in rad]: 1.5A, 2A, ... in steps of 0.5A
/// up to the greater of 6.5A and 270 deg, the last run at exactly that value, never above
/// 300 deg (S7.9.3). `a` must be positive.
pub fn amplitude_series(a: f64) -> Vec<f64> {
    assert!(a > 0.0, "amplitude unit A must be positive, got {a}");
    let last = (SERIES_END_A * a).clamp(SERIES_END_MIN, SERIES_END_MAX);
    let mut out = Vec::new();
    let mut k = 0u32;
    loop {
        let amp = (SERIES_START + SERIES_STEP * k as f64) * a;
        // A relative tolerance so that 6.5A itself is not repeated through rounding.
        if amp >= last * (1.0 - 1e-9) {
            out.push(last);
            return out;
        }
        out.push(amp);
        k += 1;
    }
}

/// One run of the full test: its direction and amplitude \[rad\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SeriesRun {
    /// Direction of the first half-wave.
    pub direction: Direction,
    /// Amplitude \[rad\].
    pub amplitude: f64,
    /// Amplitude in units of A.
    pub in_a: f64,
}

impl SeriesRun {
    /// Whether the lateral-displacement criterion applies (5A and greater, S5.2.3).
    pub fn responsiveness_applies(&self) -> bool {
        self.in_a >= RESPONSIVENESS_FROM_A - 1e-9
    }
}

/// The whole test: the counter-clockwise (left-first) series, then the clockwise one
/// (S7.9.2), for amplitude unit `a` \[rad\].
pub fn test_runs(a: f64) -> Vec<SeriesRun> {
    [Direction::Left, Direction::Right]
        .into_iter()
        .flat_map(|direction| {
            amplitude_series(a)
                .into_iter()
                .map(move |amplitude| SeriesRun {
                    direction,
                    amplitude,
                    in_a: amplitude / a,
                })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deg(x: f64) -> f64 {
        x * DEG
    }

    #[test]
    fn amplitude_series_small_a_runs_to_270() {
        // A = 20 deg: 6.5A = 130 < 270, so 30, 40, ..., 260, then 270.
        let s: Vec<f64> = amplitude_series(deg(20.0))
            .iter()
            .map(|x| x / DEG)
            .collect();
        let mut expect: Vec<f64> = (3..=26).map(|k| 10.0 * k as f64).collect();
        expect.push(270.0);
        assert_eq!(s.len(), expect.len());
        for (x, y) in s.iter().zip(&expect) {
            assert!((x - y).abs() < 1e-9, "{s:?}");
        }
    }

    #[test]
    fn amplitude_series_large_a_ends_at_6_5a_or_300() {
        // A = 44 deg: 6.5A = 286 deg > 270: 66, 88, ..., 286.
        let s: Vec<f64> = amplitude_series(deg(44.0))
            .iter()
            .map(|x| x / DEG)
            .collect();
        assert_eq!(s.len(), 11);
        assert!((s[0] - 66.0).abs() < 1e-9 && (s[10] - 286.0).abs() < 1e-9);
        // A = 50 deg: 6.5A = 325 > 300: 75, 100, ..., 275, 300.
        let s: Vec<f64> = amplitude_series(deg(50.0))
            .iter()
            .map(|x| x / DEG)
            .collect();
        assert_eq!(s.last().copied(), Some(300.0));
        assert!((s[s.len() - 2] - 275.0).abs() < 1e-9);
        assert!(s.iter().all(|&x| x <= 300.0 + 1e-9));
        // A = 40 deg exactly: 6.5A = 260 < 270: ..., 260, 270 (no repeat of 260).
        let s: Vec<f64> = amplitude_series(deg(40.0))
            .iter()
            .map(|x| x / DEG)
            .collect();
        assert_eq!(s.len(), 12);
        assert!((s[10] - 260.0).abs() < 1e-9 && (s[11] - 270.0).abs() < 1e-9);
    }

    #[test]
    fn test_runs_both_directions_and_responsiveness() {
        let a = deg(44.0);
        let runs = test_runs(a);
        assert_eq!(runs.len(), 22);
        assert!(runs[..11].iter().all(|r| r.direction == Direction::Left));
        assert!(runs[11..].iter().all(|r| r.direction == Direction::Right));
        assert!(!runs[6].responsiveness_applies()); // 4.5A
        assert!(runs[7].responsiveness_applies()); // 5A
    }
}
