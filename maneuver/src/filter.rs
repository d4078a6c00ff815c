//! Zero-phase ("phaseless") Butterworth low-pass filtering, as FMVSS 126 prescribes for its
//! data processing: "12-pole phaseless Butterworth" with 10 Hz cutoff for steering-wheel
//! angle and 6 Hz for yaw rate and lateral acceleration (49 CFR 571.126 S7.11;
//! ../shared/REFERENCE-DATA.md, "FMVSS 126").
//!
//! A 12-pole phaseless filter is realised, as is usual (and as MATLAB's `filtfilt` does), by
//! running a 6-pole Butterworth forward and then backward over the record: the phases cancel
//! and the magnitude is squared, |H(f)|^2, 12 poles in all. At the cutoff the magnitude is
//! therefore 1/2 (-6 dB), not 1/sqrt(2).
//!
//! The 6-pole filter is a cascade of three biquads, each the bilinear transform (with
//! frequency prewarping at the cutoff) of one conjugate pole pair of the analog prototype,
//! whose poles lie on the unit circle at angles pi(2k+1)/(2N) from the imaginary axis, so a
//! section is 1/(s^2 + s/Q_k + 1) with Q_k = 1/(2 sin(pi(2k+1)/(2N))) (Butterworth 1930;
//! e.g. Oppenheim & Schafer, Discrete-Time Signal Processing, 3rd ed., section 7.1).
//!
//! Written here rather than taken from a crate: `sci-rs` has `sosfiltfilt` but pulls
//! nalgebra 0.33 (a second copy next to the workspace's 0.35), ndarray and three more
//! crates; `biquad` has single sections only, no cascade design and no forward-backward
//! filtering. The code below is about a hundred lines and fully tested.

use std::f64::consts::PI;

/// One second-order section in transposed direct form II: y = b0 x + s1,
/// s1' = b1 x - a1 y + s2, s2' = b2 x - a2 y (a0 normalised to 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    /// Numerator coefficients b0, b1, b2.
    pub b: [f64; 3],
    /// Denominator coefficients a1, a2 (a0 = 1).
    pub a: [f64; 2],
}

impl Biquad {
    /// The low-pass section 1/(s^2 + s/q + 1) with its -3 dB-prototype frequency at
    /// `cutoff` \[Hz\], discretised at `sample_rate` \[Hz\] by the prewarped bilinear transform.
    pub fn lowpass(cutoff: f64, sample_rate: f64, q: f64) -> Self {
        let k = (PI * cutoff / sample_rate).tan();
        let k2 = k * k;
        let norm = 1.0 / (1.0 + k / q + k2);
        let b0 = k2 * norm;
        Biquad {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k2 - 1.0) * norm, (1.0 - k / q + k2) * norm],
        }
    }

    /// Gain at zero frequency.
    pub fn dc_gain(&self) -> f64 {
        (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1])
    }

    /// Filters `x` in place, starting from the steady state of a constant input `x[0]`
    /// (the initial condition `lfilter_zi` computes), so a constant record passes unchanged.
    fn run(&self, x: &mut [f64]) {
        let Some(&x0) = x.first() else { return };
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let y0 = self.dc_gain() * x0;
        let mut s2 = b2 * x0 - a2 * y0;
        let mut s1 = b1 * x0 - a1 * y0 + s2;
        for v in x.iter_mut() {
            let xi = *v;
            let y = b0 * xi + s1;
            s1 = b1 * xi - a1 * y + s2;
            s2 = b2 * xi - a2 * y;
            *v = y;
        }
    }

    /// Complex frequency response at `f` \[Hz\] as (re, im).
    pub fn response(&self, f: f64, sample_rate: f64) -> (f64, f64) {
        let w = 2.0 * PI * f / sample_rate;
        // z^-1 = e^{-jw}
        let (c1, s1) = (w.cos(), -w.sin());
        let (c2, s2) = ((2.0 * w).cos(), -(2.0 * w).sin());
        let num = (
            self.b[0] + self.b[1] * c1 + self.b[2] * c2,
            self.b[1] * s1 + self.b[2] * s2,
        );
        let den = (
            1.0 + self.a[0] * c1 + self.a[1] * c2,
            self.a[0] * s1 + self.a[1] * s2,
        );
        let d = den.0 * den.0 + den.1 * den.1;
        (
            (num.0 * den.0 + num.1 * den.1) / d,
            (num.1 * den.0 - num.0 * den.1) / d,
        )
    }
}

/// A Butterworth low-pass of even order as a cascade of biquads.
#[derive(Debug, Clone, PartialEq)]
pub struct Butterworth {
    /// The sections, in order.
    pub sections: Vec<Biquad>,
    /// Cutoff (-3 dB of one pass) \[Hz\].
    pub cutoff: f64,
    /// Sample rate \[Hz\].
    pub sample_rate: f64,
}

impl Butterworth {
    /// A low-pass of `order` poles (even, >= 2) with its -3 dB point at `cutoff` \[Hz\] for
    /// data sampled at `sample_rate` \[Hz\]. Panics on an odd order or a cutoff not below
    /// Nyquist: both are programming errors, not data errors.
    pub fn lowpass(order: usize, cutoff: f64, sample_rate: f64) -> Self {
        assert!(
            order >= 2 && order.is_multiple_of(2),
            "Butterworth order must be even, got {order}"
        );
        assert!(
            cutoff > 0.0 && cutoff < 0.5 * sample_rate,
            "cutoff {cutoff} Hz must lie in (0, {}) Hz",
            0.5 * sample_rate
        );
        let n = order as f64;
        let sections = (0..order / 2)
            .map(|k| {
                let q = 1.0 / (2.0 * (PI * (2.0 * k as f64 + 1.0) / (2.0 * n)).sin());
                Biquad::lowpass(cutoff, sample_rate, q)
            })
            .collect();
        Butterworth {
            sections,
            cutoff,
            sample_rate,
        }
    }

    /// Magnitude of one (causal) pass at `f` \[Hz\].
    pub fn magnitude(&self, f: f64) -> f64 {
        self.sections
            .iter()
            .map(|s| {
                let (re, im) = s.response(f, self.sample_rate);
                (re * re + im * im).sqrt()
            })
            .product()
    }

    /// Causal filtering of `x` in place (phase lag), from the steady state of `x[0]`.
    pub fn filter_in_place(&self, x: &mut [f64]) {
        for s in &self.sections {
            s.run(x);
        }
    }

    /// Zero-phase filtering: forward, then backward, with the record extended at both ends
    /// by its point reflection about the end values (as MATLAB/SciPy `filtfilt` do) over six
    /// periods of the cutoff (or the record's length if shorter), so the start-up transient
    /// has died out where the record begins.
    /// The result has magnitude |H|^2 and no phase shift.
    pub fn filtfilt(&self, x: &[f64]) -> Vec<f64> {
        let n = x.len();
        if n < 2 {
            return x.to_vec();
        }
        // The slowest pole of a 6-pole Butterworth decays at 2 pi fc sin(pi/12) ~ 1.6 fc 1/s:
        // six periods leave e^-9.8 ~ 6e-5 of a start-up transient.
        let want = (6.0 * self.sample_rate / self.cutoff).ceil() as usize;
        let pad = want.min(n - 1);
        let (first, last) = (x[0], x[n - 1]);
        let mut ext = Vec::with_capacity(n + 2 * pad);
        ext.extend((1..=pad).rev().map(|i| 2.0 * first - x[i]));
        ext.extend_from_slice(x);
        ext.extend((1..=pad).map(|i| 2.0 * last - x[n - 1 - i]));
        self.filter_in_place(&mut ext);
        ext.reverse();
        self.filter_in_place(&mut ext);
        ext.reverse();
        ext[pad..pad + n].to_vec()
    }
}

/// The FMVSS 126 "12-pole phaseless Butterworth" of `cutoff` \[Hz\]: a 6-pole Butterworth run
/// forward and backward (see the module documentation).
pub fn phaseless_12_pole(x: &[f64], cutoff: f64, sample_rate: f64) -> Vec<f64> {
    Butterworth::lowpass(6, cutoff, sample_rate).filtfilt(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    const FS: f64 = 1000.0;

    #[test]
    fn magnitude_of_one_pass_is_butterworth() {
        let f = Butterworth::lowpass(6, 6.0, FS);
        // |H| = 1/sqrt(1 + (f'/fc)^12) with the prewarped frequency f' (bilinear transform).
        for &freq in &[0.0, 1.0, 3.0, 6.0, 9.0, 20.0, 60.0] {
            let warp = |x: f64| (PI * x / FS).tan();
            let r = warp(freq) / warp(6.0);
            let expect = 1.0 / (1.0 + r.powi(12)).sqrt();
            assert!(
                (f.magnitude(freq) - expect).abs() < 1e-9,
                "f = {freq}: {} vs {expect}",
                f.magnitude(freq)
            );
        }
        assert!((f.magnitude(6.0) - 0.5f64.sqrt()).abs() < 1e-9);
    }

    fn sine(freq: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| (2.0 * PI * freq * i as f64 / FS).sin())
            .collect()
    }

    #[test]
    fn filtfilt_has_squared_magnitude_and_zero_phase() {
        let bw = Butterworth::lowpass(6, 6.0, FS);
        let n = 8000;
        for &freq in &[1.0, 4.0, 6.0, 8.0] {
            let x = sine(freq, n);
            let y = bw.filtfilt(&x);
            let expect_gain = bw.magnitude(freq).powi(2);
            // In the middle of the record: y = g x, in phase (no shift).
            let mid = 2000..6000;
            let num: f64 = mid.clone().map(|i| x[i] * y[i]).sum();
            let den: f64 = mid.clone().map(|i| x[i] * x[i]).sum();
            let g = num / den;
            assert!(
                (g - expect_gain).abs() < 2e-3,
                "{freq} Hz: gain {g} vs {expect_gain}"
            );
            let resid: f64 = mid.clone().map(|i| (y[i] - g * x[i]).powi(2)).sum::<f64>();
            assert!(resid.sqrt() / den.sqrt() < 1e-3, "{freq} Hz: phase shift");
        }
        // At the cutoff the phaseless filter halves the amplitude (-6 dB).
        assert!((bw.magnitude(6.0).powi(2) - 0.5).abs() < 1e-9);
    }

    #[test]
    fn constant_and_ramp_pass_unchanged_up_to_the_ends() {
        let bw = Butterworth::lowpass(6, 10.0, FS);
        let c = vec![3.5; 500];
        for v in bw.filtfilt(&c) {
            assert!((v - 3.5).abs() < 1e-12);
        }
        // A ramp is reflected into a ramp: the ends carry next to no transient.
        let r: Vec<f64> = (0..2000).map(|i| 0.01 * i as f64).collect();
        let y = bw.filtfilt(&r);
        for (a, b) in r.iter().zip(&y) {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
    }

    #[test]
    fn causal_filter_lags_filtfilt_does_not() {
        let bw = Butterworth::lowpass(6, 6.0, FS);
        // A smooth pulse centred at 1 s.
        let x: Vec<f64> = (0..2000)
            .map(|i| (-((i as f64 / FS - 1.0) / 0.1).powi(2)).exp())
            .collect();
        let argmax = |v: &[f64]| {
            v.iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .unwrap()
                .0
        };
        let y = bw.filtfilt(&x);
        assert_eq!(argmax(&y), 1000);
        let mut c = x.clone();
        bw.filter_in_place(&mut c);
        assert!(argmax(&c) > 1030);
    }

    #[test]
    fn short_records_are_safe() {
        let bw = Butterworth::lowpass(6, 6.0, FS);
        assert!(bw.filtfilt(&[]).is_empty());
        assert_eq!(bw.filtfilt(&[2.0]), vec![2.0]);
        let y = bw.filtfilt(&[1.0, 1.0, 1.0]);
        assert!(y.iter().all(|v| (v - 1.0).abs() < 1e-12));
    }
}
