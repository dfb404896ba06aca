//! Logging in the ROS 2 console format (`[INFO] [1700000000.123456789] [ns.node]: message`)
//! to stderr, and to `/rosout` (rcl_interfaces/Log) once the node's publisher exists.
//! plumetrack's own crates log at the `--log-level` (default info); the DDS crates (whose
//! warnings are mostly about datagram sizes) only errors, unless the level is debug.
use std::{
    sync::{Mutex, OnceLock},
    time::{Duration, Instant},
};

use log::{Level, LevelFilter, Log, Metadata, Record};
use plume_interfaces::rcl_interfaces::Log as LogMsg;
use ros2_client::Publisher;

use crate::clock::Clock;

struct RosLogger {
    logger_name: String,
    level: LevelFilter,
    stdout: bool,
    clock: Clock,
    rosout: Mutex<Option<Publisher<LogMsg>>>,
}

static LOGGER: OnceLock<RosLogger> = OnceLock::new();

/// Crates below the node whose chatter is not the operator's business.
const DDS_CRATES: &[&str] = &["rustdds", "ros2_client", "mio", "polling", "async_io", "speedy"];

fn own_crate(target: &str) -> bool {
    !DDS_CRATES.iter().any(|c| target.starts_with(c))
}

impl Log for RosLogger {
    fn enabled(&self, m: &Metadata) -> bool {
        let limit = if own_crate(m.target()) || self.level >= LevelFilter::Debug { self.level } else { LevelFilter::Error.min(self.level) };
        m.level() <= limit
    }

    fn log(&self, r: &Record) {
        if !self.enabled(r.metadata()) {
            return;
        }
        let (tag, level) = match r.level() {
            Level::Error => ("ERROR", LogMsg::ERROR),
            Level::Warn => ("WARN", LogMsg::WARN),
            Level::Info => ("INFO", LogMsg::INFO),
            Level::Debug | Level::Trace => ("DEBUG", LogMsg::DEBUG),
        };
        let now = self.clock.now();
        let name = if own_crate(r.target()) { self.logger_name.clone() } else { format!("{}.{}", self.logger_name, r.target()) };
        if self.stdout {
            eprintln!("[{tag}] [{}.{:09}] [{name}]: {}", now.sec, now.nanosec, r.args());
        }
        if let Ok(guard) = self.rosout.try_lock() {
            if let Some(p) = guard.as_ref() {
                let msg = LogMsg {
                    stamp: now,
                    level,
                    name,
                    msg: r.args().to_string(),
                    file: r.file().unwrap_or_default().to_owned(),
                    function: r.module_path().unwrap_or_default().to_owned(),
                    line: r.line().unwrap_or_default(),
                };
                // A failed rosout write must never take the node down or recurse into logging.
                let _ = p.publish(msg);
            }
        }
    }

    fn flush(&self) {}
}

/// Installs the logger once per process. `logger_name` is the node's fully qualified name
/// with dots (`drone1.talker`), as rcl names node loggers.
pub fn init(logger_name: &str, level: LevelFilter, stdout: bool, clock: Clock) {
    let logger = LOGGER.get_or_init(|| RosLogger { logger_name: logger_name.to_owned(), level, stdout, clock, rosout: Mutex::new(None) });
    if log::set_logger(logger).is_ok() {
        log::set_max_level(level);
    }
}

/// Starts copying log records to `/rosout`.
pub fn attach_rosout(p: Publisher<LogMsg>) {
    if let Some(l) = LOGGER.get() {
        if let Ok(mut g) = l.rosout.lock() {
            *g = Some(p);
        }
    }
}

/// Stops copying to `/rosout` (before the participant goes away).
pub fn detach_rosout() {
    if let Some(l) = LOGGER.get() {
        if let Ok(mut g) = l.rosout.lock() {
            *g = None;
        }
    }
}

/// A rate-limited warning: at most one line per `every`, saying how many were held back.
#[derive(Debug, Clone)]
pub struct Throttle {
    every: Duration,
    last: Option<Instant>,
    suppressed: u64,
}

impl Throttle {
    pub fn new(every: Duration) -> Throttle {
        Throttle { every, last: None, suppressed: 0 }
    }

    /// True if a line may go out now (and counts it); false if it is held back.
    pub fn allow(&mut self) -> bool {
        if self.last.is_some_and(|t| t.elapsed() < self.every) {
            self.suppressed += 1;
            return false;
        }
        self.last = Some(Instant::now());
        true
    }

    /// Logs `line` as a warning unless one went out less than `every` ago.
    pub fn warn(&mut self, line: &str) {
        let held = self.suppressed;
        if self.allow() {
            self.suppressed = 0;
            if held > 0 {
                log::warn!("{line} ({held} more since the last warning)");
            } else {
                log::warn!("{line}");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn throttle_lets_one_line_through_per_period() {
        let mut t = Throttle::new(Duration::from_millis(50));
        assert!(t.allow());
        assert!(!t.allow() && !t.allow());
        assert_eq!(t.suppressed, 2);
        std::thread::sleep(Duration::from_millis(60));
        assert!(t.allow());
    }
}
