//! Recorded inputs replayed into the [`Tracker`] on their own clock — the bag's receive times —
//! stepping at `rate_hz` as the node does: the same bag gives the same commands, every time.
use std::fmt::Write as _;
use std::path::Path;

use plume_interfaces::plume_msgs::SmokeSegment;
use plume_interfaces::sensor_msgs::Image;

use crate::params::ControllerParams;
use crate::tracker::{Status, Tracker};

/// One recorded input message.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    Segment(SmokeSegment),
    Mask(Image),
}

/// An input with the time it was received (ns, the clock the replay runs on).
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    pub log_ns: i64,
    pub input: Input,
}

/// One step of a replay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayStep {
    pub t_ns: i64,
    pub status: Status,
    pub forward_mps: f64,
    pub left_mps: f64,
    pub up_mps: f64,
    pub eh: f64,
    pub ev: f64,
    /// Inputs refused so far.
    pub refused: usize,
}

/// Steps the tracker every 1/`rate_hz` from the first input's time to the last one's, feeding
/// each input when the clock has reached its receive time (inputs must be in time order).
pub fn replay(params: &ControllerParams, inputs: &[Recorded]) -> Vec<ReplayStep> {
    let mut tracker = Tracker::new(params.clone());
    let (Some(first), Some(last)) = (inputs.first(), inputs.last()) else { return Vec::new() };
    let period_ns = (1e9 / params.rate_hz) as i64;
    let mut next = 0;
    let mut refused = 0;
    let mut out = Vec::new();
    let mut t = first.log_ns;
    while t <= last.log_ns {
        while next < inputs.len() && inputs[next].log_ns <= t {
            let r = match &inputs[next].input {
                Input::Segment(s) => tracker.on_segment(s),
                Input::Mask(m) => tracker.check_mask(m),
            };
            refused += usize::from(r.is_err());
            next += 1;
        }
        let s = tracker.step(t);
        let c = s.command;
        out.push(ReplayStep { t_ns: t, status: s.status, forward_mps: c.forward_mps, left_mps: c.left_mps, up_mps: c.up_mps, eh: s.eh, ev: s.ev, refused });
        t += period_ns;
    }
    out
}

/// The decision right after each segment, at its receive time: what a step falling between that
/// segment and the next would send. A node stepping on another phase of the same clock (replayed
/// over DDS) sends only commands from this list.
pub fn responses(params: &ControllerParams, inputs: &[Recorded]) -> Vec<ReplayStep> {
    let mut tracker = Tracker::new(params.clone());
    let mut refused = 0;
    let mut out = Vec::new();
    for r in inputs {
        let res = match &r.input {
            Input::Segment(s) => tracker.on_segment(s),
            Input::Mask(m) => tracker.check_mask(m),
        };
        refused += usize::from(res.is_err());
        if let Input::Segment(_) = r.input {
            let s = tracker.step(r.log_ns);
            let c = s.command;
            out.push(ReplayStep {
                t_ns: r.log_ns,
                status: s.status,
                forward_mps: c.forward_mps,
                left_mps: c.left_mps,
                up_mps: c.up_mps,
                eh: s.eh,
                ev: s.ev,
                refused,
            });
        }
    }
    out
}

/// The steps as text, one line each, every number exact (Rust's shortest round-trip form): the
/// golden file format.
pub fn to_text(steps: &[ReplayStep]) -> String {
    let mut out = String::from("# t_ns status forward_mps left_mps up_mps eh ev refused\n");
    for s in steps {
        let status = s.status.name().replace(' ', "_").replace(',', "");
        let _ = writeln!(out, "{} {status} {:?} {:?} {:?} {:?} {:?} {}", s.t_ns, s.forward_mps, s.left_mps, s.up_mps, s.eh, s.ev, s.refused);
    }
    out
}

/// Why a bag could not be read.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: not a readable MCAP file: {source}")]
    Mcap { path: String, source: mcap::McapError },
    #[error("{path}: {topic} message at {log_ns} ns does not decode: {why}")]
    Decode { path: String, topic: String, log_ns: u64, why: String },
}

/// The `smoke/segment` and `smoke/mask` messages (topics ending so, in any namespace) of a
/// rosbag2 MCAP file, in receive-time order.
pub fn read_bag(mcap_file: &Path) -> Result<Vec<Recorded>, BagError> {
    let path = mcap_file.display().to_string();
    let bytes = std::fs::read(mcap_file).map_err(|source| BagError::Io { path: path.clone(), source })?;
    let stream = mcap::MessageStream::new(&bytes).map_err(|source| BagError::Mcap { path: path.clone(), source })?;
    let mut out = Vec::new();
    for m in stream {
        let m = m.map_err(|source| BagError::Mcap { path: path.clone(), source })?;
        let topic = m.channel.topic.as_str();
        let decode_err = |why: String| BagError::Decode { path: path.clone(), topic: topic.to_owned(), log_ns: m.log_time, why };
        // rosbag2 stores each message with its 4-byte CDR encapsulation header.
        let payload = m.data.get(4..).ok_or_else(|| decode_err("shorter than the CDR header".into()))?;
        let input = if topic.ends_with("smoke/segment") {
            Input::Segment(plume_interfaces::from_cdr(payload).map_err(|e| decode_err(e.to_string()))?)
        } else if topic.ends_with("smoke/mask") {
            Input::Mask(plume_interfaces::from_cdr(payload).map_err(|e| decode_err(e.to_string()))?)
        } else {
            continue;
        };
        out.push(Recorded { log_ns: m.log_time as i64, input });
    }
    out.sort_by_key(|r| r.log_ns);
    Ok(out)
}
