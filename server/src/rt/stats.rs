//! Tick timing: compute time in an HDR histogram, jitter of the tick start,
//! deadline misses. Recording never allocates (the histogram's range is fixed
//! at creation) and the summary is read by value.

use hdrhistogram::Histogram;

/// Latest figures, cheap to copy out of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct TickSummary {
    pub ticks: u64,
    pub deadline_misses: u64,
    /// Compute time of a tick (exchange to command), µs.
    pub compute_p50_us: f64,
    pub compute_p99_us: f64,
    pub compute_max_us: f64,
    /// Lateness of the tick start against its schedule, µs.
    pub jitter_p99_us: f64,
    pub jitter_max_us: f64,
    /// Longest controller swap on the control thread (activate the new one,
    /// retire the old), µs: what a swap adds to its tick.
    pub swap_max_us: f64,
}

#[derive(Debug)]
pub struct TickStats {
    compute: Histogram<u64>,
    jitter: Histogram<u64>,
    ticks: u64,
    misses: u64,
    swap_max_ns: u64,
}

impl Default for TickStats {
    fn default() -> Self {
        Self::new()
    }
}

impl TickStats {
    pub fn new() -> Self {
        // 1 ns … 10 s, 3 significant digits.
        let make =
            || Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds are valid");
        TickStats { compute: make(), jitter: make(), ticks: 0, misses: 0, swap_max_ns: 0 }
    }

    /// Records one tick: its compute time and its start's lateness, both in ns.
    pub fn record(&mut self, compute_ns: u64, late_ns: u64, missed: bool) {
        self.compute.saturating_record(compute_ns.max(1));
        self.jitter.saturating_record(late_ns.max(1));
        self.ticks += 1;
        self.misses += u64::from(missed);
    }

    /// Records the time a controller swap took on the control thread, ns.
    pub fn record_swap(&mut self, ns: u64) {
        self.swap_max_ns = self.swap_max_ns.max(ns);
    }

    pub fn summary(&self) -> TickSummary {
        let us = |ns: u64| ns as f64 / 1e3;
        TickSummary {
            ticks: self.ticks,
            deadline_misses: self.misses,
            compute_p50_us: us(self.compute.value_at_quantile(0.5)),
            compute_p99_us: us(self.compute.value_at_quantile(0.99)),
            compute_max_us: us(self.compute.max()),
            jitter_p99_us: us(self.jitter.value_at_quantile(0.99)),
            jitter_max_us: us(self.jitter.max()),
            swap_max_us: us(self.swap_max_ns),
        }
    }

    pub fn reset(&mut self) {
        self.compute.reset();
        self.jitter.reset();
        self.ticks = 0;
        self.misses = 0;
        self.swap_max_ns = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_a_known_distribution() {
        let mut s = TickStats::new();
        for k in 1..=1000u64 {
            s.record(k * 1000, 0, k > 990);
        }
        let sum = s.summary();
        assert_eq!(sum.ticks, 1000);
        assert_eq!(sum.deadline_misses, 10);
        // 3 significant digits: within 0.1 %.
        assert!((sum.compute_p50_us - 500.0).abs() <= 0.5, "{}", sum.compute_p50_us);
        assert!((sum.compute_p99_us - 990.0).abs() <= 1.0, "{}", sum.compute_p99_us);
        assert!((sum.compute_max_us - 1000.0).abs() <= 1.0);
        assert_eq!(sum.swap_max_us, 0.0);
    }

    #[test]
    fn the_longest_swap_is_kept_until_a_reset() {
        let mut s = TickStats::new();
        for ns in [4_000, 12_500, 7_000] {
            s.record_swap(ns);
        }
        assert_eq!(s.summary().swap_max_us, 12.5);
        s.reset();
        assert_eq!(s.summary().swap_max_us, 0.0);
    }
}
