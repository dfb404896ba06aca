//! builtin_interfaces: Time, Duration.
use serde::{Deserialize, Serialize};

/// builtin_interfaces/msg/Time: seconds and nanoseconds since the epoch (or of sim time).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

/// builtin_interfaces/msg/Duration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds; saturates at the i32 seconds range.
    pub fn from_nanos(ns: i64) -> Time {
        let sec = ns.div_euclid(1_000_000_000);
        Time { sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32, nanosec: ns.rem_euclid(1_000_000_000) as u32 }
    }
    pub fn as_nanos(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
    pub fn as_secs_f64(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

crate::ros_message!(Time => "builtin_interfaces/msg/Time", Duration => "builtin_interfaces/msg/Duration");

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn nanos_round_trip() {
        for ns in [0i64, 1, 999_999_999, 1_000_000_000, 1_700_000_000_123_456_789, -1] {
            assert_eq!(Time::from_nanos(ns).as_nanos(), ns);
        }
        assert_eq!(Time::from_nanos(-1), Time { sec: -1, nanosec: 999_999_999 });
    }
}
