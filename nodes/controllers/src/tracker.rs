//! The controller's logic with no DDS in it: it takes `smoke/segment` and `smoke/mask` messages
//! and the clock, and gives the command of each 20 Hz step. Inputs are checked first; a bad one
//! is refused with the reason and changes nothing.
use plume_interfaces::plume_msgs::SmokeSegment;
use plume_interfaces::sensor_msgs::Image;
use plume_runtime::clock::{order, out_of_date, Order};

use crate::params::ControllerParams;
use crate::pid::{Axis, BodyVelocity, InPlumePid, Limits};

/// Largest disagreement tolerated between a segment's `eh`/`ev` and its centroid (they are the
/// same number, `cx − 0.5` and `0.5 − cy`, rounded to f32 by the sender).
const ERROR_TOLERANCE: f32 = 1e-3;

/// Why an input message was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputError {
    #[error("smoke/segment: {0}")]
    Segment(String),
    #[error("smoke/mask: {0}")]
    Mask(String),
}

/// What the controller is doing this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Status {
    /// The newest segment is valid: the PID acts on it.
    Tracking,
    /// No valid segment since `for_s`: slow forward on the last estimate. How long is too long
    /// (the authors' end condition) is the mission supervisor's call (`smoke_lost_timeout_s`):
    /// it ends the run and stops forwarding these commands.
    Lost { for_s: f64 },
    /// No segment within `max_input_age_s` of now by its stamp (perception stopped, or a stamp
    /// ahead of the clock): hover.
    NoInput,
}

impl Status {
    pub fn name(&self) -> &'static str {
        match self {
            Status::Tracking => "tracking",
            Status::Lost { .. } => "smoke lost",
            Status::NoInput => "no input",
        }
    }
}

/// One step's decision of the PID.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    pub status: Status,
    pub command: BodyVelocity,
    /// The errors the command was made on (the last valid segment's; 0 before any).
    pub eh: f64,
    pub ev: f64,
}

/// The newest segment the controller holds.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Seen {
    stamp_ns: i64,
    valid: bool,
}

/// The in-plume tracker: input checks, the PID, smoke-lost and stale-input behaviour.
#[derive(Debug, Clone)]
pub struct Tracker {
    params: ControllerParams,
    pid: InPlumePid,
    newest: Option<Seen>,
    /// Since when smoke is lost: the stamp of the first invalid segment after a valid one (or of
    /// the first segment, when smoke was never seen); `None` while tracking.
    lost_since_ns: Option<i64>,
    /// The last valid segment's errors and the command made on them.
    last_estimate: Option<(f64, f64, BodyVelocity)>,
}

impl Tracker {
    pub fn new(params: ControllerParams) -> Tracker {
        let p = &params.pid;
        let l = &params.limits;
        let pid = InPlumePid {
            horizontal: Axis::new(p.kh, p.ki_h, p.kd_h, p.integral_limit),
            vertical: Axis::new(p.kv, p.ki_v, p.kd_v, p.integral_limit),
            forward_mps: p.forward_mps,
            limits: Limits { forward_mps: l.forward_mps, lateral_mps: l.lateral_mps, vertical_mps: l.vertical_mps },
        };
        Tracker { params, pid, newest: None, lost_since_ns: None, last_estimate: None }
    }

    /// New parameters at run time (`set_parameters`): gains, speeds, limits and timeouts take
    /// effect from the next command; the PID keeps its integral and derivative state, so a gain
    /// change does not bump the command. `controller` and `mask_side` are read-only and stay.
    pub fn set_params(&mut self, params: ControllerParams) {
        let (p, l) = (&params.pid, &params.limits);
        for (axis, kp, ki, kd) in [(&mut self.pid.horizontal, p.kh, p.ki_h, p.kd_h), (&mut self.pid.vertical, p.kv, p.ki_v, p.kd_v)] {
            axis.kp = kp;
            axis.ki = ki;
            axis.kd = kd;
            axis.integral_limit = p.integral_limit;
        }
        self.pid.forward_mps = p.forward_mps;
        self.pid.limits = Limits { forward_mps: l.forward_mps, lateral_mps: l.lateral_mps, vertical_mps: l.vertical_mps };
        self.params = params;
    }

    /// The speed limits every command is clamped to.
    pub fn limits(&self) -> Limits {
        self.pid.limits
    }

    /// Takes a segment. Refuses malformed ones and ones older than the newest held by up to
    /// [`plume_runtime::clock::CLOCK_BACK_S`]; one older by more starts afresh (the clock went
    /// back).
    pub fn on_segment(&mut self, s: &SmokeSegment) -> Result<(), InputError> {
        check_segment(s).map_err(InputError::Segment)?;
        let stamp_ns = s.header.stamp.as_nanos();
        match order(self.newest.map(|n| n.stamp_ns), stamp_ns) {
            Order::Newer => {}
            Order::Late => {
                let newest = self.newest.map_or(0, |n| n.stamp_ns);
                return Err(InputError::Segment(format!("stamp {stamp_ns} ns is older than the newest segment's ({newest} ns)")));
            }
            Order::ClockWentBack => {
                self.last_estimate = None;
                self.lost_since_ns = None;
                self.pid.reset();
            }
        }
        self.newest = Some(Seen { stamp_ns, valid: s.valid });
        if s.valid {
            let (eh, ev) = (s.eh as f64, s.ev as f64);
            if self.lost_since_ns.take().is_some() {
                self.pid.reset();
            }
            let cmd = self.pid.command(eh, ev, stamp_ns as f64 * 1e-9);
            self.last_estimate = Some((eh, ev, cmd));
        } else if self.lost_since_ns.is_none() {
            self.lost_since_ns = Some(stamp_ns);
        }
        Ok(())
    }

    fn lost_for_ns(&self, now_ns: i64) -> i64 {
        self.lost_since_ns.map_or(0, |t| now_ns - t)
    }

    /// Checks a mask (mono8, `mask_side` square, 0/255 only): the DRL policy's input, refused
    /// here with the reason before it reaches the policy.
    pub fn check_mask(&self, m: &Image) -> Result<(), InputError> {
        let side = self.params.mask_side as u32;
        let fail = |why: String| Err(InputError::Mask(why));
        if m.encoding != "mono8" {
            return fail(format!("encoding '{}', expected mono8", m.encoding));
        }
        if m.width != side || m.height != side {
            return fail(format!("{}x{}, expected {side}x{side} (mask_side)", m.width, m.height));
        }
        if m.step != m.width {
            return fail(format!("step {} for width {} (mono8 rows are width bytes)", m.step, m.width));
        }
        if m.data.len() != (m.step as usize) * (m.height as usize) {
            return fail(format!("{} data bytes, expected step x height = {}", m.data.len(), m.step as usize * m.height as usize));
        }
        if let Some(v) = m.data.iter().find(|&&v| v != 0 && v != 255) {
            return fail(format!("pixel value {v}: a mask holds 0 and 255 only"));
        }
        Ok(())
    }

    /// The decision at `now_ns` (the node clock).
    pub fn step(&self, now_ns: i64) -> Step {
        let (eh, ev, last_cmd) = self.last_estimate.unwrap_or((0.0, 0.0, BodyVelocity::default()));
        let hover = BodyVelocity::default();
        let max_age_ns = (self.params.max_input_age_s * 1e9) as i64;
        let status = match self.newest {
            None => Status::NoInput,
            Some(n) if out_of_date(now_ns, n.stamp_ns, max_age_ns) => Status::NoInput,
            Some(n) if n.valid => Status::Tracking,
            Some(_) => Status::Lost { for_s: self.lost_for_ns(now_ns) as f64 * 1e-9 },
        };
        let command = match status {
            Status::Tracking => last_cmd,
            Status::Lost { .. } => {
                let keep = self.params.lost.keep_last_estimate && self.last_estimate.is_some();
                let (left, up) = if keep { (last_cmd.left_mps, last_cmd.up_mps) } else { (0.0, 0.0) };
                self.pid.limits.clamp(BodyVelocity { forward_mps: self.params.lost.forward_mps, left_mps: left, up_mps: up })
            }
            Status::NoInput => hover,
        };
        Step { status, command, eh, ev }
    }
}

fn check_segment(s: &SmokeSegment) -> Result<(), String> {
    if s.image_width == 0 || s.image_height == 0 {
        return Err(format!("image size {}x{}", s.image_width, s.image_height));
    }
    if !(s.area_fraction.is_finite() && (0.0..=1.0).contains(&s.area_fraction)) {
        return Err(format!("area_fraction {} outside [0, 1]", s.area_fraction));
    }
    if !s.valid {
        return Ok(());
    }
    for (name, v) in [("centroid_x", s.centroid_x), ("centroid_y", s.centroid_y)] {
        if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
            return Err(format!("{name} {v} outside [0, 1]"));
        }
    }
    if !((s.eh - (s.centroid_x - 0.5)).abs() <= ERROR_TOLERANCE && (s.ev - (0.5 - s.centroid_y)).abs() <= ERROR_TOLERANCE) {
        return Err(format!("eh {} / ev {} disagree with the centroid ({}, {})", s.eh, s.ev, s.centroid_x, s.centroid_y));
    }
    Ok(())
}
