//! Logging in the ROS 2 console format (`[INFO] [1700000000.123456789] [ns.node]: message`)
//! to stderr, and to `/rosout` (rcl_interfaces/Log) once the node's publisher exists.
//! plumetrack's own crates log at the `--log-level` (default info); the DDS crates (whose
//! warnings are mostly about datagram sizes) only errors, unless the level is debug, and each of
//! their modules at most one line per [`DDS_LINE_EVERY`]: a garbage datagram on the DDS ports
//! makes rustdds's discovery log an error, so a flood of them would otherwise fill the disk. The
//! lines held back are counted ([`dds_lines`], in every node's `/diagnostics`).
use std::{
    collections::BTreeMap,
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
    dds: Mutex<BTreeMap<String, DdsLines>>,
}

/// At most one line per this from each module of the DDS crates: enough to see that something
/// is wrong and what, while a flood of bad datagrams (one error line each) stays a few lines a
/// minute.
pub const DDS_LINE_EVERY: Duration = Duration::from_secs(10);

/// The lines one module of the DDS crates logged, and those held back.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DdsLines {
    pub logged: u64,
    pub held_back: u64,
    /// Held back since the last line that went out.
    pending: u64,
    last: Option<Instant>,
}

impl DdsLines {
    /// Counts a line at `now`: `Some(held back since the last one)` if it may go out.
    fn admit(&mut self, now: Instant) -> Option<u64> {
        if self.last.is_some_and(|t| now.duration_since(t) < DDS_LINE_EVERY) {
            self.held_back += 1;
            self.pending += 1;
            return None;
        }
        self.last = Some(now);
        self.logged += 1;
        Some(std::mem::take(&mut self.pending))
    }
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
        let own = own_crate(r.target());
        let held = if own {
            0
        } else {
            let Ok(mut dds) = self.dds.lock() else { return };
            match dds.entry(r.target().to_owned()).or_default().admit(Instant::now()) {
                Some(held) => held,
                None => return,
            }
        };
        let text = if held > 0 { format!("{} ({held} more lines from {} held back)", r.args(), r.target()) } else { r.args().to_string() };
        let (tag, level) = match r.level() {
            Level::Error => ("ERROR", LogMsg::ERROR),
            Level::Warn => ("WARN", LogMsg::WARN),
            Level::Info => ("INFO", LogMsg::INFO),
            Level::Debug | Level::Trace => ("DEBUG", LogMsg::DEBUG),
        };
        let now = self.clock.now();
        let name = if own { self.logger_name.clone() } else { format!("{}.{}", self.logger_name, r.target()) };
        if self.stdout {
            eprintln!("[{tag}] [{}.{:09}] [{name}]: {text}", now.sec, now.nanosec);
        }
        if let Ok(guard) = self.rosout.try_lock() {
            if let Some(p) = guard.as_ref() {
                let msg = LogMsg {
                    stamp: now,
                    level,
                    name,
                    msg: text,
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
    let logger = LOGGER.get_or_init(|| RosLogger {
        logger_name: logger_name.to_owned(),
        level,
        stdout,
        clock,
        rosout: Mutex::new(None),
        dds: Mutex::new(BTreeMap::new()),
    });
    if log::set_logger(logger).is_ok() {
        log::set_max_level(level);
    }
}

/// Per module of the DDS crates that logged: the lines that went out and those held back.
pub fn dds_lines() -> Vec<(String, DdsLines)> {
    LOGGER.get().and_then(|l| l.dds.lock().ok().map(|d| d.iter().map(|(k, v)| (k.clone(), v.clone())).collect())).unwrap_or_default()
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
    fn a_dds_module_logs_one_line_per_period_and_counts_the_rest() {
        let mut d = DdsLines::default();
        let t0 = Instant::now();
        assert_eq!(d.admit(t0), Some(0));
        for k in 1..=100 {
            assert_eq!(d.admit(t0 + Duration::from_millis(k * 10)), None);
        }
        assert_eq!(d.admit(t0 + DDS_LINE_EVERY + Duration::from_millis(1)), Some(100), "the next line says how many were held back");
        assert_eq!((d.logged, d.held_back), (2, 100));
        assert_eq!(d.admit(t0 + DDS_LINE_EVERY * 3), Some(0));
    }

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
