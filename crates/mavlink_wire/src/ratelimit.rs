//! Warnings of one kind at most every [`LOG_EVERY`], with the number suppressed in between.
use std::time::{Duration, Instant};

/// Minimum time between two warnings of one kind: often enough to see a problem persist, rare
/// enough that a flood of bad frames cannot flood the log.
pub const LOG_EVERY: Duration = Duration::from_secs(5);

#[derive(Debug, Default, Clone)]
pub struct Limited {
    last: Option<Instant>,
    suppressed: u64,
}

impl Limited {
    /// `Some(n)` when it is time to log again (n = how many were suppressed since the last one).
    pub fn ready(&mut self) -> Option<u64> {
        self.ready_at(Instant::now())
    }

    pub fn ready_at(&mut self, now: Instant) -> Option<u64> {
        if self.last.is_some_and(|t| now.duration_since(t) < LOG_EVERY) {
            self.suppressed += 1;
            return None;
        }
        self.last = Some(now);
        Some(std::mem::take(&mut self.suppressed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_and_counts() {
        let mut l = Limited::default();
        let t0 = Instant::now();
        assert_eq!(l.ready_at(t0), Some(0));
        assert_eq!(l.ready_at(t0 + Duration::from_secs(1)), None);
        assert_eq!(l.ready_at(t0 + Duration::from_secs(2)), None);
        assert_eq!(l.ready_at(t0 + LOG_EVERY), Some(2));
        assert_eq!(l.ready_at(t0 + LOG_EVERY * 2), Some(0));
    }
}
