//! Clocks: wall time, simulated time from `/clock`, and a mock clock for tests. Node logic
//! takes a [`Clock`] and never reads the system time itself.
use std::{
    sync::{
        atomic::{AtomicI64, Ordering},
        Arc,
    },
    time::{SystemTime, UNIX_EPOCH},
};

use plume_interfaces::builtin_interfaces::Time;

#[derive(Debug, Clone)]
enum Source {
    Wall,
    /// Nanoseconds set from outside: by `/clock` messages (sim) or by a test (mock).
    Set(Arc<AtomicI64>),
}

/// A ROS clock. Cheap to clone; clones share the time source.
#[derive(Debug, Clone)]
pub struct Clock {
    source: Source,
    simulated: bool,
}

/// Moves a mock or sim clock.
#[derive(Debug, Clone)]
pub struct ClockHandle(Arc<AtomicI64>);

impl ClockHandle {
    pub fn set(&self, t: Time) {
        self.0.store(t.as_nanos(), Ordering::Release);
    }
    pub fn set_nanos(&self, ns: i64) {
        self.0.store(ns, Ordering::Release);
    }
    pub fn advance_nanos(&self, ns: i64) {
        self.0.fetch_add(ns, Ordering::AcqRel);
    }
}

impl Clock {
    /// The system clock.
    pub fn wall() -> Clock {
        Clock { source: Source::Wall, simulated: false }
    }

    /// Simulated time: zero until the first `/clock` message arrives, as in ROS 2.
    pub fn sim() -> (Clock, ClockHandle) {
        let a = Arc::new(AtomicI64::new(0));
        (Clock { source: Source::Set(a.clone()), simulated: true }, ClockHandle(a))
    }

    /// A clock that only moves when told to, starting at `start_ns`.
    pub fn mock(start_ns: i64) -> (Clock, ClockHandle) {
        let a = Arc::new(AtomicI64::new(start_ns));
        (Clock { source: Source::Set(a.clone()), simulated: false }, ClockHandle(a))
    }

    pub fn is_simulated(&self) -> bool {
        self.simulated
    }

    pub fn now_nanos(&self) -> i64 {
        match &self.source {
            Source::Wall => SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos().min(i64::MAX as u128) as i64),
            Source::Set(a) => a.load(Ordering::Acquire),
        }
    }

    pub fn now(&self) -> Time {
        Time::from_nanos(self.now_nanos())
    }

    pub fn now_secs(&self) -> f64 {
        self.now_nanos() as f64 * 1e-9
    }
}

/// An input stamped more than this before the newest one held means the clock went back (a
/// restarted simulation under `use_sim_time`, a stepped system clock): what was held belongs to
/// the old run. One less late than that is out of order.
pub const CLOCK_BACK_S: f64 = 1.0;

/// How an input's stamp stands against the newest one held.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Order {
    /// As new as the newest, or newer (or nothing held yet): take it.
    Newer,
    /// Older by up to [`CLOCK_BACK_S`]: out of order, drop it.
    Late,
    /// Older by more: the clock went back; forget what was held, then take it.
    ClockWentBack,
}

/// Where `stamp_ns` stands against `newest_ns`.
pub fn order(newest_ns: Option<i64>, stamp_ns: i64) -> Order {
    match newest_ns {
        Some(n) if stamp_ns < n => {
            if (n - stamp_ns) as f64 * 1e-9 <= CLOCK_BACK_S {
                Order::Late
            } else {
                Order::ClockWentBack
            }
        }
        _ => Order::Newer,
    }
}

/// Whether an input stamped `stamp_ns` is too old, or too far ahead, at `now_ns` to act on: more
/// than `max_age_ns` either way (one from the future is a clock that went back since, or a bad
/// stamp; taken as fresh, it would stay fresh until the clock caught up with it).
pub fn out_of_date(now_ns: i64, stamp_ns: i64, max_age_ns: i64) -> bool {
    (now_ns - stamp_ns).abs() > max_age_ns
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stamp_is_newer_late_or_from_before_the_clock_went_back() {
        const S: i64 = 1_000_000_000;
        assert_eq!(order(None, 5 * S), Order::Newer);
        assert_eq!(order(Some(5 * S), 5 * S), Order::Newer);
        assert_eq!(order(Some(5 * S), 4 * S), Order::Late);
        assert_eq!(order(Some(5 * S), 4 * S - 1), Order::ClockWentBack);
        assert!(!out_of_date(10 * S, 10 * S - S / 2, S / 2) && out_of_date(10 * S, 10 * S - S / 2 - 1, S / 2));
        assert!(!out_of_date(10 * S, 10 * S + S / 2, S / 2) && out_of_date(10 * S, 10 * S + S / 2 + 1, S / 2));
    }

    #[test]
    fn mock_moves_only_when_told() {
        let (c, h) = Clock::mock(5);
        assert_eq!(c.now_nanos(), 5);
        h.advance_nanos(1_000_000_000);
        assert_eq!(c.clone().now(), Time { sec: 1, nanosec: 5 });
        h.set(Time { sec: 7, nanosec: 0 });
        assert_eq!(c.now_secs(), 7.0);
    }

    #[test]
    fn sim_starts_at_zero_and_wall_is_recent() {
        let (c, _) = Clock::sim();
        assert!(c.is_simulated());
        assert_eq!(c.now_nanos(), 0);
        assert!(Clock::wall().now().sec > 1_700_000_000);
    }
}
