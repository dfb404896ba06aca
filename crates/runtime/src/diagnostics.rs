//! `/diagnostics` helpers: a rate monitor (the first thing an operator asks for) and the
//! builder of a node's DiagnosticArray.
use std::collections::VecDeque;

use plume_interfaces::{
    builtin_interfaces::Time,
    diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue},
    std_msgs::Header,
};

/// Counts events (messages in or out) over a sliding window and rates them against the
/// expected band.
#[derive(Debug, Clone)]
pub struct RateMonitor {
    name: String,
    min_hz: f64,
    max_hz: f64,
    window_ns: i64,
    stamps: VecDeque<i64>,
    total: u64,
}

impl RateMonitor {
    /// `name` is the status name (`talker: chatter rate`); rates outside
    /// `[min_hz, max_hz]` warn, none at all in the window is an error.
    pub fn new(name: impl Into<String>, min_hz: f64, max_hz: f64, window_s: f64) -> RateMonitor {
        RateMonitor { name: name.into(), min_hz, max_hz, window_ns: (window_s * 1e9) as i64, stamps: VecDeque::new(), total: 0 }
    }

    pub fn tick(&mut self, now_ns: i64) {
        self.stamps.push_back(now_ns);
        self.total += 1;
        self.trim(now_ns);
    }

    fn trim(&mut self, now_ns: i64) {
        while self.stamps.front().is_some_and(|&t| now_ns - t > self.window_ns) {
            self.stamps.pop_front();
        }
    }

    /// Events per second over the window ending at `now_ns`.
    pub fn rate_hz(&mut self, now_ns: i64) -> f64 {
        self.trim(now_ns);
        self.stamps.len() as f64 / (self.window_ns as f64 * 1e-9)
    }

    pub fn status(&mut self, now_ns: i64, hardware_id: &str) -> DiagnosticStatus {
        let rate = self.rate_hz(now_ns);
        let (level, message) = if self.stamps.is_empty() {
            (DiagnosticStatus::ERROR, "no events in the window".to_owned())
        } else if rate < self.min_hz {
            (DiagnosticStatus::WARN, format!("rate {rate:.1} Hz below {:.1} Hz", self.min_hz))
        } else if rate > self.max_hz {
            (DiagnosticStatus::WARN, format!("rate {rate:.1} Hz above {:.1} Hz", self.max_hz))
        } else {
            (DiagnosticStatus::OK, format!("rate {rate:.1} Hz"))
        };
        DiagnosticStatus {
            level,
            name: self.name.clone(),
            message,
            hardware_id: hardware_id.to_owned(),
            values: vec![
                kv("rate_hz", format!("{rate:.3}")),
                kv("expected_min_hz", self.min_hz.to_string()),
                kv("expected_max_hz", self.max_hz.to_string()),
                kv("total", self.total.to_string()),
            ],
        }
    }
}

pub fn kv(key: &str, value: impl Into<String>) -> KeyValue {
    KeyValue { key: key.to_owned(), value: value.into() }
}

/// A DiagnosticArray stamped `stamp` holding `status`.
pub fn array(stamp: Time, status: Vec<DiagnosticStatus>) -> DiagnosticArray {
    DiagnosticArray { header: Header::new(stamp, ""), status }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    #[test]
    fn rate_levels() {
        let mut m = RateMonitor::new("t: chatter rate", 8.0, 12.0, 1.0);
        assert_eq!(m.status(0, "x").level, DiagnosticStatus::ERROR);
        for i in 0..10 {
            m.tick(i * S / 10);
        }
        let s = m.status(S - 1, "x");
        assert_eq!(s.level, DiagnosticStatus::OK, "{}", s.message);
        assert_eq!(s.values[3].value, "10");
        assert_eq!(m.status(S + S / 2, "x").level, DiagnosticStatus::WARN);
        assert_eq!(m.status(10 * S, "x").level, DiagnosticStatus::ERROR);
    }
}
