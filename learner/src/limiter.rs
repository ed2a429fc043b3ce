//! The replay-ratio rate limiter, in the manner of Reverb's.

/// The replay-ratio rate limiter: sampled transitions (updates x batch) per inserted
/// transition stays within `tolerance` of `ratio`; `ratio == 0` runs free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateLimiter {
    /// Target sampled per inserted.
    pub ratio: f64,
    /// Allowed drift, in sampled transitions.
    pub tolerance: f64,
    /// Transitions needed before the first update.
    pub min_size: u64,
    /// Transitions per update.
    pub batch: u64,
}

impl RateLimiter {
    /// May another update run, given what has been inserted and updated?
    pub fn can_update(&self, inserted: u64, updates: u64) -> bool {
        inserted >= self.min_size
            && (self.ratio == 0.0
                || ((updates + 1) * self.batch) as f64
                    <= self.ratio * (inserted - self.min_size) as f64 + self.tolerance)
    }

    /// May more transitions be inserted?
    pub fn can_insert(&self, inserted: u64, updates: u64) -> bool {
        inserted < self.min_size
            || self.ratio == 0.0
            || self.ratio * (inserted - self.min_size) as f64
                <= (updates * self.batch) as f64 + self.tolerance
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_limiter_keeps_the_ratio_within_tolerance() {
        let l = RateLimiter { ratio: 32.0, tolerance: 128.0, min_size: 100, batch: 64 };
        assert!(!l.can_update(99, 0), "warm-up first");
        assert!(l.can_insert(99, 0));
        // Simulate: insert when allowed, update when allowed; the ratio stays in its band.
        let (mut inserted, mut updates) = (0u64, 0u64);
        for _ in 0..100_000 {
            if l.can_update(inserted, updates) {
                updates += 1;
            } else {
                assert!(l.can_insert(inserted, updates), "never both blocked");
                inserted += 1;
            }
            if inserted > 1000 {
                let drift = (updates * 64) as f64 - 32.0 * (inserted - 100) as f64;
                assert!(drift.abs() <= 128.0 + 64.0, "drift {drift}");
            }
        }
        let free = RateLimiter { ratio: 0.0, ..l };
        assert!(free.can_update(100, 1_000_000) && free.can_insert(1_000_000, 0));
    }
}
