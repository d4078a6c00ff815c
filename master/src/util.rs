//! Small helpers: did-you-mean suggestions, name patterns, a timing histogram and
//! clock.

/// The closest candidate to `name`, if one is close enough to be a likely typo: at most
/// a third of its characters (at least 2, but fewer than all) edited (Levenshtein distance
/// by `strsim`, ignoring case); the first of equally close ones.
pub fn did_you_mean<'a, I>(name: &str, candidates: I) -> Option<String>
where
    I: IntoIterator<Item = &'a str>,
{
    let len = name.chars().count();
    let limit = (len / 3).max(2);
    let lower = name.to_lowercase();
    candidates
        .into_iter()
        .map(|c| (strsim::levenshtein(&lower, &c.to_lowercase()), c))
        // (an edit of every character is no suggestion: 'mu' is not a typo of 'vx')
        .filter(|(d, _)| *d <= limit && *d < len)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c.to_string())
}

/// Formats " (did you mean 'x'?)" or "".
pub fn suggestion<'a, I>(name: &str, candidates: I) -> String
where
    I: IntoIterator<Item = &'a str>,
{
    match did_you_mean(name, candidates) {
        Some(s) => format!(" (did you mean '{s}'?)"),
        None => String::new(),
    }
}

/// Matches `text` against a pattern with `*` (any run of characters) and `?`
/// (one character).
pub fn glob_match(pattern: &str, text: &str) -> bool {
    let p: Vec<char> = pattern.chars().collect();
    let t: Vec<char> = text.chars().collect();
    let (mut pi, mut ti) = (0usize, 0usize);
    let (mut star, mut mark) = (None::<usize>, 0usize);
    while ti < t.len() {
        if pi < p.len() && (p[pi] == '?' || p[pi] == t[ti]) {
            pi += 1;
            ti += 1;
        } else if pi < p.len() && p[pi] == '*' {
            star = Some(pi);
            mark = ti;
            pi += 1;
        } else if let Some(s) = star {
            pi = s + 1;
            mark += 1;
            ti = mark;
        } else {
            return false;
        }
    }
    while pi < p.len() && p[pi] == '*' {
        pi += 1;
    }
    pi == p.len()
}

/// A log-linear histogram of durations in nanoseconds: 64 sub-buckets per
/// power of two (relative resolution better than 1.6 %), fixed size, no
/// allocation when recording. Mean and max are exact.
#[derive(Clone)]
pub struct Histogram {
    buckets: Vec<u64>,
    count: u64,
    sum: u128,
    max: u64,
}

const SUB_BITS: u32 = 6;
const SUB: u64 = 1 << SUB_BITS;

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

impl Histogram {
    /// An empty histogram.
    pub fn new() -> Histogram {
        Histogram {
            buckets: vec![0; (64 * SUB) as usize],
            count: 0,
            sum: 0,
            max: 0,
        }
    }

    fn index(v: u64) -> usize {
        if v < SUB {
            return v as usize;
        }
        let msb = 63 - v.leading_zeros();
        let shift = msb - SUB_BITS;
        let sub = (v >> shift) - SUB;
        (((shift + 1) as u64) * SUB + sub) as usize
    }

    fn lower_bound(i: usize) -> u64 {
        let i = i as u64;
        if i < SUB {
            return i;
        }
        let shift = i / SUB - 1;
        let sub = i % SUB;
        (SUB + sub) << shift
    }

    /// Records one duration.
    #[inline]
    pub fn record(&mut self, ns: u64) {
        let i = Self::index(ns).min(self.buckets.len() - 1);
        self.buckets[i] += 1;
        self.count += 1;
        self.sum += u128::from(ns);
        if ns > self.max {
            self.max = ns;
        }
    }

    /// Number of samples.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Exact mean in ns.
    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum as f64 / self.count as f64
        }
    }

    /// Exact maximum in ns.
    pub fn max(&self) -> u64 {
        self.max
    }

    /// Quantile `q` in [0, 1] in ns (bucket midpoint, clamped to the max).
    pub fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((q * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (i, &c) in self.buckets.iter().enumerate() {
            seen += c;
            if seen >= rank {
                let lo = Self::lower_bound(i) as f64;
                let hi = Self::lower_bound(i + 1) as f64;
                return ((lo + hi - 1.0) / 2.0).max(lo).min(self.max as f64);
            }
        }
        self.max as f64
    }
}

/// A cheap monotonic tick counter for timing doStep: the time-stamp counter on
/// x86_64 (constant-rate on current CPUs; converted to ns by [`TickClock`]),
/// nanoseconds since the first call elsewhere.
#[inline]
pub fn ticks() -> u64 {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: RDTSC has no preconditions.
        unsafe { core::arch::x86_64::_rdtsc() }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        use std::sync::OnceLock;
        static EPOCH: OnceLock<std::time::Instant> = OnceLock::new();
        EPOCH
            .get_or_init(std::time::Instant::now)
            .elapsed()
            .as_nanos() as u64
    }
}

/// Converts [`ticks`] to nanoseconds by calibrating against `Instant` over an
/// interval (the whole run).
pub struct TickClock {
    t0: std::time::Instant,
    k0: u64,
}

impl Default for TickClock {
    fn default() -> Self {
        Self::start()
    }
}

impl TickClock {
    /// Starts the calibration interval.
    pub fn start() -> TickClock {
        TickClock {
            t0: std::time::Instant::now(),
            k0: ticks(),
        }
    }

    /// Nanoseconds per tick measured since `start` (1.0 when too short to tell).
    pub fn ns_per_tick(&self) -> f64 {
        // Make the interval long enough for a precise ratio.
        while self.t0.elapsed() < std::time::Duration::from_millis(2) {
            std::hint::spin_loop();
        }
        self.estimate()
    }

    /// [`TickClock::ns_per_tick`] without waiting: as precise as the time since `start`
    /// allows (good to about 1e-3 after 100 us).
    pub fn estimate(&self) -> f64 {
        let ns = self.t0.elapsed().as_nanos() as f64;
        let k = ticks().wrapping_sub(self.k0) as f64;
        if k > 0.0 {
            ns / k
        } else {
            1.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_and_suggestions() {
        assert_eq!(strsim::levenshtein("yaw_rate", "yaw_rate"), 0);
        assert_eq!(strsim::levenshtein("yaw_rat", "yaw_rate"), 1);
        assert_eq!(
            did_you_mean("yaw_rat", ["vx", "yaw_rate", "beta"]),
            Some("yaw_rate".into())
        );
        assert_eq!(did_you_mean("zzzzzz", ["vx", "yaw_rate"]), None);
    }

    #[test]
    fn globbing() {
        assert!(glob_match("*", "plant.vx"));
        assert!(glob_match("plant.*", "plant.vx"));
        assert!(!glob_match("plant.*", "policy.vx"));
        assert!(glob_match("*.slip_ratio_??", "plant.slip_ratio_fl"));
        assert!(glob_match("p*t.v?", "plant.vx"));
        assert!(!glob_match("plant.v", "plant.vx"));
    }

    #[test]
    fn histogram_quantiles() {
        let mut h = Histogram::new();
        for v in 1..=1000u64 {
            h.record(v * 100);
        }
        assert_eq!(h.count(), 1000);
        assert!((h.mean() - 50050.0).abs() < 1e-6);
        assert_eq!(h.max(), 100_000);
        let p50 = h.quantile(0.5);
        assert!((p50 - 50_000.0).abs() / 50_000.0 < 0.02, "{p50}");
        let p99 = h.quantile(0.99);
        assert!((p99 - 99_000.0).abs() / 99_000.0 < 0.02, "{p99}");
    }
}
