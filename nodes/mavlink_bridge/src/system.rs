//! The MAVROS `sys_status` concern as pure logic: FCU HEARTBEAT → `/mavros/state`, the
//! connection timeout, EXTENDED_SYS_STATE → `extended_state`, SYS_STATUS → `battery`,
//! STATUSTEXT → `statustext/recv` (with the log level MAVROS logs it at), and the companion's
//! own 1 Hz HEARTBEAT. No sockets, no DDS, no clock: [`SystemState`] is fed decoded MAVLink
//! messages with the sender's ids and a time, and returns what to publish or send.
//!
//! Followed: `mavlink/mavros` 2.x (ROS 2) `mavros/src/plugins/sys_status.cpp`
//! (`SystemStatusPlugin`):
//! - `handle_heartbeat`: only the target system passes the plugin filter (`SystemAndOk`), and only
//!   the target component (`uas->is_my_target(sysid, compid)`) updates the UAS and publishes; the
//!   State is `connected = true`, `armed` = SAFETY_ARMED, `guided` = GUIDED_ENABLED,
//!   `manual_input` = MANUAL_INPUT_ENABLED, `mode` = `str_mode_v10`, `system_status` as sent —
//!   published on every such heartbeat, which also restarts the `conn_timeout` timer (10 s).
//! - `timeout_cb` → `UAS::update_connection_status(false)` (`mavros/src/lib/uas_data.cpp`): the
//!   connection callbacks run only when the status changes, and `connection_cb(false)` calls
//!   `publish_disconnection()` (connected/armed/guided false, mode "", system_status UNINIT),
//!   so the disconnected State goes out once per loss. It is also published once at start-up
//!   ([`SystemState::initial_state`]).
//! - `handle_extended_sys_state`: vtol_state, landed_state copied.
//! - `handle_sys_status`: ignored from MAV_COMP_ID_GIMBAL; voltage mV → V, current cA → A with
//!   the sign flipped (ROS: negative when discharging), remaining % → 0..1, charge/capacity/
//!   design_capacity NaN, DISCHARGING, health and technology UNKNOWN, present, no cells, empty
//!   location and serial number.
//! - `handle_statustext` + `process_statustext_normal`: EMERGENCY..ERROR → ERROR, WARNING and
//!   NOTICE → WARN, INFO → INFO, DEBUG → DEBUG, anything else WARN as `UNK(n): text`; the text
//!   ends at the first NUL (`mavlink::to_string`).
//! - `heartbeat_cb` (`heartbeat_rate` 1.0 Hz, 0 = off; `heartbeat_mav_type` ONBOARD_CONTROLLER):
//!   type, autopilot INVALID, base_mode MAV_MODE_MANUAL_ARMED (192), custom_mode 0,
//!   system_status ACTIVE.
//! - `HeartbeatStatus` (diagnostics "Heartbeat", window 10): heartbeats since start-up and the
//!   rate over the window.
//!
//! Deviations, on purpose:
//! - `mode`: MAVROS computes the mode string before `update_heartbeat`, i.e. with the autopilot
//!   of the *previous* heartbeat, so its first State after start-up says `CMODE(4)` for
//!   ArduCopter GUIDED. Here the heartbeat's own autopilot is used, so it is `GUIDED` at once.
//! - Battery sentinels: MAVROS turns `current_battery = -1` into +0.01 A and
//!   `battery_remaining = -1` into -0.01; here they are NaN, as sensor_msgs/BatteryState asks for
//!   unmeasured values. `voltage_battery = UINT16_MAX` (unknown, common.xml) is NaN too (MAVROS:
//!   65.535 V).
//! - Not covered (yet): BATTERY_STATUS (MAVROS prefers it over SYS_STATUS once battery id 0 is
//!   seen), `sys_status` (mavros_msgs/SysStatus), ESTIMATOR_STATUS, EVENT, AUTOPILOT_VERSION,
//!   `statustext/send`, the per-vehicle `vehicle_info` table.
//! - The outgoing heartbeat is scheduled on the injected clock, never in bursts: after a jump
//!   forward (or backward) it is sent once and the next one is a full period later.

use std::collections::VecDeque;

use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, EXTENDED_SYS_STATE_DATA, HEARTBEAT_DATA, STATUSTEXT_DATA, SYS_STATUS_DATA,
};
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::mavros_msgs::{ExtendedState, State, StatusText};
use plume_interfaces::sensor_msgs::BatteryState;
use plume_interfaces::std_msgs::Header;
use thiserror::Error;

use mavlink_wire::modes::mode_flag;

use crate::modes::{self, Autopilot};

/// MAVROS `conn_timeout` (ROS 1 `conn/timeout`): seconds without a target heartbeat before the
/// link counts as lost.
pub const DEFAULT_CONN_TIMEOUT_S: f64 = 10.0;
/// MAVROS `heartbeat_rate`: the companion's own HEARTBEAT rate (DESIGN §4: 1 Hz).
pub const DEFAULT_HEARTBEAT_RATE_HZ: f64 = 1.0;
/// MAVROS's `HeartbeatStatus` window: 10 diagnostic periods of 1 s.
pub const DEFAULT_RATE_WINDOW_S: f64 = 10.0;
/// MAV_MODE_MANUAL_ARMED (common.xml MAV_MODE = 192): the base_mode MAVROS's `heartbeat_cb`
/// puts in the companion heartbeat. Autopilots do not act on a companion's base_mode.
pub const MAVROS_HEARTBEAT_BASE_MODE: u8 = 192;
/// HEARTBEAT.mavlink_version: MAVLink 2 C libraries fill in 3 (`uint8_t_mavlink_version`).
pub const HEARTBEAT_MAVLINK_VERSION: u8 = 3;
/// MAV_COMP_ID_GIMBAL: MAVROS ignores SYS_STATUS from a gimbal (its battery is not the
/// vehicle's).
pub const MAV_COMP_ID_GIMBAL: u8 = 154;
/// MAV_STATE_UNINIT: the system_status of the disconnected State.
pub const MAV_STATE_UNINIT: u8 = 0;
/// SYS_STATUS.voltage_battery "unknown" (UINT16_MAX).
const VOLTAGE_UNKNOWN_MV: u16 = u16::MAX;
/// SYS_STATUS.current_battery "not measured".
const CURRENT_UNKNOWN_CA: i16 = -1;
/// SYS_STATUS.battery_remaining "not measured".
const REMAINING_UNKNOWN_PCT: i8 = -1;

const NANOS_PER_S: f64 = 1e9;

/// The system concern's parameters (MAVROS `tgt_system`, `tgt_component`, `sys` plugin
/// `conn_timeout`, `heartbeat_rate`, `heartbeat_mav_type`).
#[derive(Debug, Clone, PartialEq)]
pub struct SystemConfig {
    /// The FCU's system id (MAVROS `tgt_system`, default 1).
    pub tgt_system: u8,
    /// The FCU's component id (MAVROS `tgt_component`, default 1 = MAV_COMP_ID_AUTOPILOT1).
    pub tgt_component: u8,
    /// Seconds without a target heartbeat until `connected = false`.
    pub conn_timeout_s: f64,
    /// Companion HEARTBEAT rate in Hz; 0 sends none (as MAVROS).
    pub heartbeat_rate_hz: f64,
    /// HEARTBEAT.type of the companion heartbeat.
    pub heartbeat_mav_type: MavType,
    /// HEARTBEAT.base_mode of the companion heartbeat (MAVROS: [`MAVROS_HEARTBEAT_BASE_MODE`]).
    pub heartbeat_base_mode: u8,
    /// Window of [`SystemState::heartbeat_rate_hz`], seconds.
    pub rate_window_s: f64,
}

impl Default for SystemConfig {
    fn default() -> Self {
        SystemConfig {
            tgt_system: 1,
            tgt_component: 1,
            conn_timeout_s: DEFAULT_CONN_TIMEOUT_S,
            heartbeat_rate_hz: DEFAULT_HEARTBEAT_RATE_HZ,
            heartbeat_mav_type: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            heartbeat_base_mode: MAVROS_HEARTBEAT_BASE_MODE,
            rate_window_s: DEFAULT_RATE_WINDOW_S,
        }
    }
}

/// A parameter of [`SystemConfig`] out of range.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SystemConfigError {
    /// `conn_timeout_s` must be finite and > 0.
    #[error("conn_timeout_s must be a finite number of seconds > 0, got {0}")]
    ConnTimeout(f64),
    /// `heartbeat_rate_hz` must be finite and >= 0.
    #[error("heartbeat_rate_hz must be finite and >= 0 (0 = no heartbeat), got {0}")]
    HeartbeatRate(f64),
    /// `rate_window_s` must be finite and > 0.
    #[error("rate_window_s must be a finite number of seconds > 0, got {0}")]
    RateWindow(f64),
}

impl SystemConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), SystemConfigError> {
        if !(self.conn_timeout_s.is_finite() && self.conn_timeout_s > 0.0) {
            return Err(SystemConfigError::ConnTimeout(self.conn_timeout_s));
        }
        if !(self.heartbeat_rate_hz.is_finite() && self.heartbeat_rate_hz >= 0.0) {
            return Err(SystemConfigError::HeartbeatRate(self.heartbeat_rate_hz));
        }
        if !(self.rate_window_s.is_finite() && self.rate_window_s > 0.0) {
            return Err(SystemConfigError::RateWindow(self.rate_window_s));
        }
        Ok(())
    }
}

/// The rosout level MAVROS logs a STATUSTEXT at (`process_statustext_normal`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FcuLogLevel {
    /// RCLCPP_DEBUG.
    Debug,
    /// RCLCPP_INFO.
    Info,
    /// RCLCPP_WARN.
    Warn,
    /// RCLCPP_ERROR.
    Error,
}

/// MAV_SEVERITY → log level as MAVROS maps it; `None` for a severity outside 0..=7 (MAVROS
/// logs those at WARN as `UNK(n)`, see [`statustext_log_line`]).
pub fn statustext_log_level(severity: u8) -> Option<FcuLogLevel> {
    match severity {
        StatusText::EMERGENCY | StatusText::ALERT | StatusText::CRITICAL | StatusText::ERROR => Some(FcuLogLevel::Error),
        StatusText::WARNING | StatusText::NOTICE => Some(FcuLogLevel::Warn),
        StatusText::INFO => Some(FcuLogLevel::Info),
        StatusText::DEBUG => Some(FcuLogLevel::Debug),
        _ => None,
    }
}

/// The level and line MAVROS logs for a STATUSTEXT: `FCU: <text>`, or at WARN
/// `FCU: UNK(<n>): <text>` for an unknown severity.
pub fn statustext_log_line(severity: u8, text: &str) -> (FcuLogLevel, String) {
    match statustext_log_level(severity) {
        Some(level) => (level, format!("FCU: {text}")),
        None => (FcuLogLevel::Warn, format!("FCU: UNK({severity}): {text}")),
    }
}

/// A received STATUSTEXT: the message for `statustext/recv` and the log line MAVROS writes.
#[derive(Debug, Clone, PartialEq)]
pub struct FcuText {
    /// For `statustext/recv`.
    pub msg: StatusText,
    /// The rosout level.
    pub level: FcuLogLevel,
    /// The rosout line (`FCU: …`).
    pub line: String,
}

/// What one received message gives to publish.
#[derive(Debug, Clone, PartialEq)]
pub enum SystemOutput {
    /// `/mavros/state`.
    State(State),
    /// `/mavros/extended_state`.
    ExtendedState(ExtendedState),
    /// `/mavros/battery`.
    Battery(BatteryState),
    /// `/mavros/statustext/recv`, plus the log line.
    StatusText(FcuText),
}

/// What [`SystemState::tick`] gives.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TickOutput {
    /// The disconnected State, once per link loss.
    pub state: Option<State>,
    /// The companion HEARTBEAT to send, when due.
    pub heartbeat: Option<MavMessage>,
}

/// Counters for `/diagnostics`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SystemCounters {
    /// Heartbeats from the target system and component ("Heartbeats since startup").
    pub heartbeats: u64,
    /// Heartbeats from any other system or component, ignored.
    pub heartbeats_ignored: u64,
    /// EXTENDED_SYS_STATE, SYS_STATUS and STATUSTEXT from another system (or SYS_STATUS from a
    /// gimbal), ignored.
    pub messages_ignored: u64,
    /// Connection losses (timeouts).
    pub disconnects: u64,
    /// Connections (first heartbeat and each one after a loss).
    pub connects: u64,
    /// Companion heartbeats handed out by [`SystemState::tick`].
    pub heartbeats_sent: u64,
}

/// The FCU's system state as the bridge knows it, and the companion heartbeat schedule.
#[derive(Debug, Clone)]
pub struct SystemState {
    config: SystemConfig,
    timeout_ns: i64,
    period_ns: Option<i64>,
    connected: bool,
    last_hb_ns: Option<i64>,
    autopilot: Autopilot,
    vehicle_type: u8,
    base_mode: u8,
    custom_mode: u32,
    system_status: u8,
    mode: String,
    next_hb_ns: Option<i64>,
    hb_times_ns: VecDeque<i64>,
    started_ns: Option<i64>,
    counters: SystemCounters,
}

impl SystemState {
    /// A state for `config`: not connected, autopilot GENERIC, as MAVROS starts.
    pub fn new(config: SystemConfig) -> Result<Self, SystemConfigError> {
        config.validate()?;
        let timeout_ns = seconds_to_nanos(config.conn_timeout_s);
        let period_ns = if config.heartbeat_rate_hz > 0.0 { Some(seconds_to_nanos(1.0 / config.heartbeat_rate_hz).max(1)) } else { None };
        Ok(SystemState {
            config,
            timeout_ns,
            period_ns,
            connected: false,
            last_hb_ns: None,
            autopilot: Autopilot::Other(0),
            vehicle_type: 0,
            base_mode: 0,
            custom_mode: 0,
            system_status: MAV_STATE_UNINIT,
            mode: String::new(),
            next_hb_ns: None,
            hb_times_ns: VecDeque::new(),
            started_ns: None,
            counters: SystemCounters::default(),
        })
    }

    /// The parameters.
    pub fn config(&self) -> &SystemConfig {
        &self.config
    }

    /// The State MAVROS publishes at start-up (`publish_disconnection`), to latch on
    /// `/mavros/state` before any heartbeat.
    pub fn initial_state(&mut self, now: Time) -> State {
        self.mark_started(now);
        disconnected_state(now)
    }

    /// Any message: dispatches HEARTBEAT, EXTENDED_SYS_STATE, SYS_STATUS and STATUSTEXT; other
    /// messages give `None`. `sysid`/`compid` are the sender's, from the MAVLink header.
    pub fn handle(&mut self, sysid: u8, compid: u8, msg: &MavMessage, now: Time) -> Option<SystemOutput> {
        match msg {
            MavMessage::HEARTBEAT(hb) => self.on_heartbeat(sysid, compid, hb, now).map(SystemOutput::State),
            MavMessage::EXTENDED_SYS_STATE(es) => self.on_extended_sys_state(sysid, es, now).map(SystemOutput::ExtendedState),
            MavMessage::SYS_STATUS(st) => self.on_sys_status(sysid, compid, st, now).map(SystemOutput::Battery),
            MavMessage::STATUSTEXT(t) => self.on_statustext(sysid, t, now).map(SystemOutput::StatusText),
            _ => None,
        }
    }

    /// A HEARTBEAT: from the target system and component, updates the state and returns the
    /// State to publish (every one, connected); from anyone else, counted and ignored.
    pub fn on_heartbeat(&mut self, sysid: u8, compid: u8, hb: &HEARTBEAT_DATA, now: Time) -> Option<State> {
        self.mark_started(now);
        if sysid != self.config.tgt_system || compid != self.config.tgt_component {
            self.counters.heartbeats_ignored += 1;
            return None;
        }
        let now_ns = now.as_nanos();
        let base_mode = hb.base_mode.bits();
        self.autopilot = Autopilot::from_heartbeat(hb.autopilot as u8);
        self.vehicle_type = hb.mavtype as u8;
        self.base_mode = base_mode;
        self.custom_mode = hb.custom_mode;
        self.system_status = hb.system_status as u8;
        self.mode = modes::mode_name(self.autopilot, base_mode, hb.custom_mode);
        self.last_hb_ns = Some(now_ns);
        if !self.connected {
            self.connected = true;
            self.counters.connects += 1;
        }
        self.counters.heartbeats += 1;
        self.hb_times_ns.push_back(now_ns);
        self.prune_rate_window(now_ns);
        Some(State {
            header: stamped(now),
            connected: true,
            armed: base_mode & mode_flag::SAFETY_ARMED != 0,
            guided: base_mode & mode_flag::GUIDED_ENABLED != 0,
            manual_input: base_mode & mode_flag::MANUAL_INPUT_ENABLED != 0,
            mode: self.mode.clone(),
            system_status: self.system_status,
        })
    }

    /// EXTENDED_SYS_STATE from the target system → `extended_state`.
    pub fn on_extended_sys_state(&mut self, sysid: u8, es: &EXTENDED_SYS_STATE_DATA, now: Time) -> Option<ExtendedState> {
        self.mark_started(now);
        if !self.accept_system(sysid) {
            return None;
        }
        Some(ExtendedState { header: stamped(now), vtol_state: es.vtol_state as u8, landed_state: es.landed_state as u8 })
    }

    /// SYS_STATUS from the target system (not from its gimbal) → `battery`.
    pub fn on_sys_status(&mut self, sysid: u8, compid: u8, st: &SYS_STATUS_DATA, now: Time) -> Option<BatteryState> {
        self.mark_started(now);
        if !self.accept_system(sysid) {
            return None;
        }
        if compid == MAV_COMP_ID_GIMBAL {
            self.counters.messages_ignored += 1;
            return None;
        }
        Some(battery_from_sys_status(st, now))
    }

    /// STATUSTEXT from the target system → `statustext/recv` and a log line.
    pub fn on_statustext(&mut self, sysid: u8, t: &STATUSTEXT_DATA, now: Time) -> Option<FcuText> {
        self.mark_started(now);
        if !self.accept_system(sysid) {
            return None;
        }
        let severity = t.severity as u8;
        let text = statustext_text(&t.text[..]);
        let (level, line) = statustext_log_line(severity, &text);
        Some(FcuText { msg: StatusText { header: stamped(now), severity, text }, level, line })
    }

    /// Call often (≥ 10 Hz): the connection timeout and the companion heartbeat.
    pub fn tick(&mut self, now: Time) -> TickOutput {
        self.mark_started(now);
        let now_ns = now.as_nanos();
        let mut out = TickOutput::default();
        if self.connected {
            if let Some(last) = self.last_hb_ns {
                if now_ns.saturating_sub(last) >= self.timeout_ns {
                    self.connected = false;
                    self.counters.disconnects += 1;
                    out.state = Some(disconnected_state(now));
                }
            }
        }
        if let Some(period) = self.period_ns {
            let due = match self.next_hb_ns {
                None => true,
                // A clock that went back by more than a period (sim reset): send and restart.
                Some(next) => now_ns >= next || next.saturating_sub(now_ns) > period,
            };
            if due {
                let next = self.next_hb_ns.map_or(now_ns, |n| n.saturating_add(period));
                // Late by more than a period, or a jump: no catch-up burst.
                self.next_hb_ns = Some(if next <= now_ns || next.saturating_sub(now_ns) > period { now_ns.saturating_add(period) } else { next });
                self.counters.heartbeats_sent += 1;
                out.heartbeat = Some(self.companion_heartbeat());
            }
        }
        self.prune_rate_window(now_ns);
        out
    }

    /// The companion HEARTBEAT as MAVROS's `heartbeat_cb` builds it.
    pub fn companion_heartbeat(&self) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: self.config.heartbeat_mav_type,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::from_bits_retain(self.config.heartbeat_base_mode),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: HEARTBEAT_MAVLINK_VERSION,
        })
    }

    /// The FCU's autopilot family from its latest heartbeat (GENERIC, `Other(0)`, before one).
    pub fn autopilot(&self) -> Autopilot {
        self.autopilot
    }

    /// HEARTBEAT.type of the FCU's latest heartbeat (0 = GENERIC before one).
    pub fn vehicle_type(&self) -> u8 {
        self.vehicle_type
    }

    /// Armed per the latest heartbeat, and only while connected.
    pub fn armed(&self) -> bool {
        self.connected && self.base_mode & mode_flag::SAFETY_ARMED != 0
    }

    /// The mode string of the latest heartbeat; "" while disconnected (as the State says).
    pub fn mode_name(&self) -> &str {
        if self.connected {
            &self.mode
        } else {
            ""
        }
    }

    /// Whether a target heartbeat came within `conn_timeout_s` (as of the last `tick`).
    pub fn is_connected(&self) -> bool {
        self.connected
    }

    /// HEARTBEAT.base_mode of the FCU's latest heartbeat (0 before one), kept over a link
    /// loss as MAVROS's UAS keeps it: the SetMode request carries its SAFETY_ARMED and
    /// HIL_ENABLED bits ([`modes::parse_mode_request`]).
    pub fn last_base_mode(&self) -> u8 {
        self.base_mode
    }

    /// HEARTBEAT.custom_mode of the FCU's latest heartbeat.
    pub fn last_custom_mode(&self) -> u32 {
        self.custom_mode
    }

    /// HEARTBEAT.system_status of the FCU's latest heartbeat.
    pub fn system_status(&self) -> u8 {
        self.system_status
    }

    /// Seconds since the latest target heartbeat, `None` before one.
    pub fn since_last_heartbeat_s(&self, now: Time) -> Option<f64> {
        self.last_hb_ns.map(|t| now.as_nanos().saturating_sub(t) as f64 / NANOS_PER_S)
    }

    /// Target heartbeats per second over the last `rate_window_s` (or since the first message
    /// or tick, when that is shorter), as MAVROS's "Frequency (Hz)".
    pub fn heartbeat_rate_hz(&self, now: Time) -> f64 {
        let now_ns = now.as_nanos();
        let window_ns = seconds_to_nanos(self.config.rate_window_s);
        let from = now_ns.saturating_sub(window_ns);
        let n = self.hb_times_ns.iter().filter(|&&t| t > from && t <= now_ns).count();
        let span_ns = match self.started_ns {
            Some(start) => now_ns.saturating_sub(start).min(window_ns),
            None => return 0.0,
        };
        if span_ns <= 0 {
            return 0.0;
        }
        n as f64 / (span_ns as f64 / NANOS_PER_S)
    }

    /// The counters.
    pub fn counters(&self) -> SystemCounters {
        self.counters
    }

    fn accept_system(&mut self, sysid: u8) -> bool {
        if sysid == self.config.tgt_system {
            true
        } else {
            self.counters.messages_ignored += 1;
            false
        }
    }

    fn mark_started(&mut self, now: Time) {
        if self.started_ns.is_none() {
            self.started_ns = Some(now.as_nanos());
        }
    }

    fn prune_rate_window(&mut self, now_ns: i64) {
        let from = now_ns.saturating_sub(seconds_to_nanos(self.config.rate_window_s));
        while self.hb_times_ns.front().is_some_and(|&t| t <= from) {
            self.hb_times_ns.pop_front();
        }
    }
}

/// MAVROS `publish_disconnection`.
fn disconnected_state(now: Time) -> State {
    State { header: stamped(now), connected: false, armed: false, guided: false, manual_input: false, mode: String::new(), system_status: MAV_STATE_UNINIT }
}

/// SYS_STATUS → sensor_msgs/BatteryState, MAVROS `handle_sys_status` with NaN for unmeasured.
pub fn battery_from_sys_status(st: &SYS_STATUS_DATA, now: Time) -> BatteryState {
    let voltage = if st.voltage_battery == VOLTAGE_UNKNOWN_MV { f32::NAN } else { f32::from(st.voltage_battery) / 1000.0 };
    let current = if st.current_battery == CURRENT_UNKNOWN_CA { f32::NAN } else { -(f32::from(st.current_battery) / 100.0) };
    let percentage = if st.battery_remaining == REMAINING_UNKNOWN_PCT { f32::NAN } else { f32::from(st.battery_remaining) / 100.0 };
    BatteryState {
        header: stamped(now),
        voltage,
        // MAVROS leaves it at the message default (0) — SYS_STATUS has no temperature; NaN
        // says "unmeasured" as the message definition asks.
        temperature: f32::NAN,
        current,
        charge: f32::NAN,
        capacity: f32::NAN,
        design_capacity: f32::NAN,
        percentage,
        power_supply_status: BatteryState::POWER_SUPPLY_STATUS_DISCHARGING,
        power_supply_health: BatteryState::POWER_SUPPLY_HEALTH_UNKNOWN,
        power_supply_technology: BatteryState::POWER_SUPPLY_TECHNOLOGY_UNKNOWN,
        present: true,
        cell_voltage: Vec::new(),
        cell_temperature: Vec::new(),
        location: String::new(),
        serial_number: String::new(),
    }
}

/// STATUSTEXT.text up to the first NUL; invalid UTF-8 replaced, never dropped.
fn statustext_text(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

fn stamped(now: Time) -> Header {
    Header { stamp: now, frame_id: String::new() }
}

fn seconds_to_nanos(s: f64) -> i64 {
    // Validated finite and positive; `as` saturates on overflow.
    (s * NANOS_PER_S).round() as i64
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{MavLandedState, MavSeverity, MavSysStatusSensor, MavVtolState};
    use mavlink_wire::modes::{px4_custom_mode, px4_main};

    fn t(s: f64) -> Time {
        Time::from_nanos((s * 1e9).round() as i64)
    }

    fn sys() -> SystemState {
        match SystemState::new(SystemConfig::default()) {
            Ok(s) => s,
            Err(e) => panic!("default config: {e}"),
        }
    }

    fn hb(autopilot: MavAutopilot, base_mode: u8, custom_mode: u32, status: MavState) -> HEARTBEAT_DATA {
        HEARTBEAT_DATA {
            custom_mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot,
            base_mode: MavModeFlag::from_bits_retain(base_mode),
            system_status: status,
            mavlink_version: 3,
        }
    }

    fn copter_guided_armed() -> HEARTBEAT_DATA {
        // ArduCopter in GUIDED, armed: CUSTOM_MODE | STABILIZE | GUIDED | SAFETY_ARMED.
        hb(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, 0x01 | 0x10 | 0x08 | 0x80, 4, MavState::MAV_STATE_ACTIVE)
    }

    fn sys_status(mv: u16, ca: i16, pct: i8) -> SYS_STATUS_DATA {
        SYS_STATUS_DATA {
            onboard_control_sensors_present: MavSysStatusSensor::empty(),
            onboard_control_sensors_enabled: MavSysStatusSensor::empty(),
            onboard_control_sensors_health: MavSysStatusSensor::empty(),
            load: 0,
            voltage_battery: mv,
            current_battery: ca,
            drop_rate_comm: 0,
            errors_comm: 0,
            errors_count1: 0,
            errors_count2: 0,
            errors_count3: 0,
            errors_count4: 0,
            battery_remaining: pct,
        }
    }

    fn text(severity: MavSeverity, s: &str) -> STATUSTEXT_DATA {
        STATUSTEXT_DATA { severity, text: s.into() }
    }

    #[test]
    fn arducopter_guided_armed_state_on_every_heartbeat() {
        let mut s = sys();
        let init = s.initial_state(t(0.0));
        assert!(!init.connected);
        assert_eq!(init.mode, "");
        assert_eq!(init.system_status, MAV_STATE_UNINIT);
        for i in 0..5 {
            let now = t(1.0 + f64::from(i));
            let st = s.on_heartbeat(1, 1, &copter_guided_armed(), now);
            let Some(st) = st else { panic!("no state for heartbeat {i}") };
            assert!(st.connected);
            assert!(st.armed);
            assert!(st.guided);
            assert!(!st.manual_input);
            assert_eq!(st.mode, "GUIDED");
            assert_eq!(st.system_status, MavState::MAV_STATE_ACTIVE as u8);
            assert_eq!(st.header.stamp, now);
        }
        assert_eq!(s.autopilot(), Autopilot::ArduPilot);
        assert!(s.armed());
        assert!(s.is_connected());
        assert_eq!(s.mode_name(), "GUIDED");
        assert_eq!(s.last_base_mode(), 0x99);
        assert_eq!(s.counters().heartbeats, 5);
        assert_eq!(s.counters().connects, 1);
        // The SetMode request builds on it.
        let set = modes::parse_mode_request(s.autopilot(), "LAND", 0, s.last_base_mode());
        assert_eq!(set.map(|f| (f.base_mode, f.custom_mode)), Ok((0x81, 9)));
        // system_status is passed through; manual_input from its flag.
        let st = s.on_heartbeat(1, 1, &hb(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, 0x01 | 0x40, 0, MavState::MAV_STATE_STANDBY), t(6.0));
        let Some(st) = st else { panic!("no state") };
        assert_eq!((st.armed, st.guided, st.manual_input), (false, false, true));
        assert_eq!(st.mode, "STABILIZE");
        assert_eq!(st.system_status, MavState::MAV_STATE_STANDBY as u8);
        assert!(!s.armed());
    }

    #[test]
    fn px4_offboard() {
        let mut s = sys();
        let beat = hb(
            MavAutopilot::MAV_AUTOPILOT_PX4,
            mode_flag::CUSTOM_MODE_ENABLED | 0x80 | 0x08 | 0x10 | 0x04,
            px4_custom_mode(px4_main::OFFBOARD, 0),
            MavState::MAV_STATE_ACTIVE,
        );
        let out = s.handle(1, 1, &MavMessage::HEARTBEAT(beat), t(0.5));
        let Some(SystemOutput::State(st)) = out else { panic!("{out:?}") };
        assert_eq!(st.mode, "OFFBOARD");
        assert!(st.armed && st.guided && st.connected);
        assert_eq!(s.autopilot(), Autopilot::Px4);
        // Disarmed, AUTO.LOITER.
        let beat = hb(MavAutopilot::MAV_AUTOPILOT_PX4, mode_flag::CUSTOM_MODE_ENABLED, 0x0304_0000, MavState::MAV_STATE_STANDBY);
        let Some(st) = s.on_heartbeat(1, 1, &beat, t(1.5)) else { panic!() };
        assert_eq!(st.mode, "AUTO.LOITER");
        assert!(!st.armed);
    }

    #[test]
    fn heartbeats_from_other_ids_are_ignored_and_counted() {
        let mut s = sys();
        // A GCS (255/190), another vehicle (2/1), a camera on the FCU's system (1/100).
        for (sysid, compid) in [(255, 190), (2, 1), (1, 100), (1, 191)] {
            assert_eq!(s.on_heartbeat(sysid, compid, &copter_guided_armed(), t(1.0)), None);
        }
        assert!(!s.is_connected());
        assert_eq!(s.autopilot(), Autopilot::Other(0));
        assert_eq!(s.last_base_mode(), 0);
        assert_eq!(s.counters().heartbeats_ignored, 4);
        assert_eq!(s.counters().heartbeats, 0);
        // Other messages: target system only (any component), SYS_STATUS not from a gimbal.
        let es = EXTENDED_SYS_STATE_DATA { vtol_state: MavVtolState::MAV_VTOL_STATE_MC, landed_state: MavLandedState::MAV_LANDED_STATE_IN_AIR };
        assert_eq!(s.on_extended_sys_state(2, &es, t(1.0)), None);
        let Some(e) = s.on_extended_sys_state(1, &es, t(1.0)) else { panic!() };
        assert_eq!((e.vtol_state, e.landed_state), (3, ExtendedState::LANDED_STATE_IN_AIR));
        assert_eq!(s.on_sys_status(1, MAV_COMP_ID_GIMBAL, &sys_status(12000, 100, 50), t(1.0)), None);
        assert_eq!(s.on_statustext(3, &text(MavSeverity::MAV_SEVERITY_INFO, "x"), t(1.0)), None);
        assert_eq!(s.counters().messages_ignored, 3);
        // Other ids for the target: configurable.
        let mut s = SystemState::new(SystemConfig { tgt_system: 2, tgt_component: 1, ..SystemConfig::default() }).unwrap_or_else(|e| panic!("{e}"));
        assert!(s.on_heartbeat(1, 1, &copter_guided_armed(), t(0.0)).is_none());
        assert!(s.on_heartbeat(2, 1, &copter_guided_armed(), t(0.0)).is_some());
    }

    #[test]
    fn disconnect_after_ten_seconds_once_then_reconnect() {
        let mut s = sys();
        // Ticks before any heartbeat never publish a disconnection (nothing changed).
        for i in 0..30 {
            assert_eq!(s.tick(t(f64::from(i) * 0.5)).state, None);
        }
        assert!(s.on_heartbeat(1, 1, &copter_guided_armed(), t(20.0)).is_some());
        // 9.9 s later: still connected.
        assert_eq!(s.tick(t(29.9)).state, None);
        assert!(s.is_connected());
        // Exactly 10 s: the disconnected State, once.
        let Some(st) = s.tick(t(30.0)).state else { panic!("no disconnection at 10 s") };
        assert!(!st.connected && !st.armed && !st.guided && !st.manual_input);
        assert_eq!(st.mode, "");
        assert_eq!(st.system_status, MAV_STATE_UNINIT);
        assert_eq!(st.header.stamp, t(30.0));
        assert!(!s.is_connected());
        assert!(!s.armed());
        assert_eq!(s.mode_name(), "");
        // The base mode survives for a SetMode after reconnecting, as MAVROS's UAS keeps it.
        assert_eq!(s.last_base_mode(), 0x99);
        for i in 1..100 {
            assert_eq!(s.tick(t(30.0 + f64::from(i) * 0.1)).state, None, "tick {i}");
        }
        assert_eq!(s.counters().disconnects, 1);
        // Reconnect: a connected State at once, and the timeout runs again.
        let Some(st) = s.on_heartbeat(1, 1, &copter_guided_armed(), t(50.0)) else { panic!() };
        assert!(st.connected);
        assert!(s.is_connected());
        assert_eq!(s.counters().connects, 2);
        // Regular heartbeats keep it up.
        for i in 1..=30 {
            let now = t(50.0 + f64::from(i));
            assert!(s.on_heartbeat(1, 1, &copter_guided_armed(), now).is_some());
            assert_eq!(s.tick(now).state, None);
        }
        assert!(s.tick(t(90.0)).state.is_some());
        assert_eq!(s.counters().disconnects, 2);
        // A clock that went backwards does not time out.
        let mut s = sys();
        assert!(s.on_heartbeat(1, 1, &copter_guided_armed(), t(100.0)).is_some());
        assert_eq!(s.tick(t(5.0)).state, None);
        assert!(s.is_connected());
    }

    #[test]
    fn custom_conn_timeout_and_bad_config() {
        let mut s = SystemState::new(SystemConfig { conn_timeout_s: 2.5, ..SystemConfig::default() }).unwrap_or_else(|e| panic!("{e}"));
        assert!(s.on_heartbeat(1, 1, &copter_guided_armed(), t(0.0)).is_some());
        assert!(s.tick(t(2.4)).state.is_none());
        assert!(s.tick(t(2.5)).state.is_some());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let cfg = SystemConfig { conn_timeout_s: bad, ..SystemConfig::default() };
            assert!(matches!(SystemState::new(cfg), Err(SystemConfigError::ConnTimeout(_))));
        }
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            let cfg = SystemConfig { heartbeat_rate_hz: bad, ..SystemConfig::default() };
            assert!(matches!(SystemState::new(cfg), Err(SystemConfigError::HeartbeatRate(_))));
        }
        let cfg = SystemConfig { rate_window_s: 0.0, ..SystemConfig::default() };
        assert!(matches!(SystemState::new(cfg), Err(SystemConfigError::RateWindow(_))));
    }

    #[test]
    fn battery_from_sys_status_conversions() {
        let mut s = sys();
        let out = s.handle(1, 1, &MavMessage::SYS_STATUS(sys_status(12_345, 1_520, 87)), t(3.0));
        let Some(SystemOutput::Battery(b)) = out else { panic!("{out:?}") };
        assert_eq!(b.voltage, 12.345);
        // 15.2 A drawn: negative (discharging).
        assert_eq!(b.current, -15.2);
        assert_eq!(b.percentage, 0.87);
        assert!(b.charge.is_nan() && b.capacity.is_nan() && b.design_capacity.is_nan());
        assert!(b.temperature.is_nan());
        assert_eq!(b.power_supply_status, BatteryState::POWER_SUPPLY_STATUS_DISCHARGING);
        assert_eq!(b.power_supply_health, BatteryState::POWER_SUPPLY_HEALTH_UNKNOWN);
        assert_eq!(b.power_supply_technology, BatteryState::POWER_SUPPLY_TECHNOLOGY_UNKNOWN);
        assert!(b.present);
        assert!(b.cell_voltage.is_empty() && b.cell_temperature.is_empty());
        assert_eq!((b.location.as_str(), b.serial_number.as_str()), ("", ""));
        assert_eq!(b.header.stamp, t(3.0));
        // Sentinels: -1 current, -1 remaining, UINT16_MAX voltage → NaN.
        let b = battery_from_sys_status(&sys_status(u16::MAX, -1, -1), t(0.0));
        assert!(b.voltage.is_nan() && b.current.is_nan() && b.percentage.is_nan());
        // Charging current and an empty battery stay numbers; 0 mV is a reading.
        let b = battery_from_sys_status(&sys_status(0, -250, 0), t(0.0));
        assert_eq!((b.voltage, b.current, b.percentage), (0.0, 2.5, 0.0));
        let b = battery_from_sys_status(&sys_status(16_800, 0, 100), t(0.0));
        assert_eq!((b.voltage, b.current, b.percentage), (16.8, 0.0, 1.0));
    }

    #[test]
    fn statustext_severity_mapping() {
        use MavSeverity::*;
        let cases = [
            (MAV_SEVERITY_EMERGENCY, FcuLogLevel::Error),
            (MAV_SEVERITY_ALERT, FcuLogLevel::Error),
            (MAV_SEVERITY_CRITICAL, FcuLogLevel::Error),
            (MAV_SEVERITY_ERROR, FcuLogLevel::Error),
            (MAV_SEVERITY_WARNING, FcuLogLevel::Warn),
            (MAV_SEVERITY_NOTICE, FcuLogLevel::Warn),
            (MAV_SEVERITY_INFO, FcuLogLevel::Info),
            (MAV_SEVERITY_DEBUG, FcuLogLevel::Debug),
        ];
        let mut s = sys();
        for (sev, level) in cases {
            let out = s.handle(1, 1, &MavMessage::STATUSTEXT(text(sev, "PreArm: GPS")), t(2.0));
            let Some(SystemOutput::StatusText(ft)) = out else { panic!("{out:?}") };
            assert_eq!(ft.level, level, "{sev:?}");
            assert_eq!(ft.msg.severity, sev as u8);
            assert_eq!(ft.msg.text, "PreArm: GPS");
            assert_eq!(ft.line, "FCU: PreArm: GPS");
            assert_eq!(ft.msg.header.stamp, t(2.0));
        }
        // MAV_SEVERITY matches the StatusText constants.
        assert_eq!(MAV_SEVERITY_EMERGENCY as u8, StatusText::EMERGENCY);
        assert_eq!(MAV_SEVERITY_DEBUG as u8, StatusText::DEBUG);
        // An unknown severity (only reachable as a raw u8): WARN with UNK(n).
        assert_eq!(statustext_log_level(9), None);
        assert_eq!(statustext_log_line(9, "hi"), (FcuLogLevel::Warn, "FCU: UNK(9): hi".to_owned()));
        // A full 50-byte text (no NUL) is kept whole; invalid UTF-8 is replaced, not dropped.
        let full = "x".repeat(50);
        let Some(ft) = s.on_statustext(1, &text(MAV_SEVERITY_INFO, &full), t(2.0)) else { panic!() };
        assert_eq!(ft.msg.text, full);
        let mut raw = [0u8; 50];
        raw[..4].copy_from_slice(&[b'o', 0xFF, b'k', 0]);
        raw[5] = b'z'; // after the NUL: not part of the text
        let st = STATUSTEXT_DATA { severity: MAV_SEVERITY_INFO, text: raw.into() };
        let Some(ft) = s.on_statustext(1, &st, t(2.0)) else { panic!() };
        assert_eq!(ft.msg.text, "o\u{FFFD}k");
    }

    #[test]
    fn outgoing_heartbeat_fields() {
        let s = sys();
        let MavMessage::HEARTBEAT(h) = s.companion_heartbeat() else { panic!("not a heartbeat") };
        assert_eq!(h.mavtype, MavType::MAV_TYPE_ONBOARD_CONTROLLER);
        assert_eq!(h.mavtype as u8, 18);
        assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_INVALID);
        assert_eq!(h.autopilot as u8, 8);
        assert_eq!(h.base_mode.bits(), 192);
        // MAV_MODE is deprecated in common.xml (2025-02), but it is what MAVROS sends.
        #[allow(deprecated)]
        let manual_armed = mavlink::dialects::ardupilotmega::MavMode::MAV_MODE_MANUAL_ARMED as u8;
        assert_eq!(h.base_mode.bits(), manual_armed);
        assert_eq!(h.custom_mode, 0);
        assert_eq!(h.system_status, MavState::MAV_STATE_ACTIVE);
        assert_eq!(h.mavlink_version, 3);
        // base_mode 0 on request.
        let s = SystemState::new(SystemConfig { heartbeat_base_mode: 0, ..SystemConfig::default() }).unwrap_or_else(|e| panic!("{e}"));
        let MavMessage::HEARTBEAT(h) = s.companion_heartbeat() else { panic!() };
        assert_eq!(h.base_mode.bits(), 0);
    }

    fn sent_at(s: &mut SystemState, times: impl IntoIterator<Item = f64>) -> Vec<f64> {
        times.into_iter().filter(|&x| s.tick(t(x)).heartbeat.is_some()).collect()
    }

    #[test]
    fn heartbeat_one_hz_without_bursts() {
        let mut s = sys();
        // 20 Hz ticks for 5 s: one at 0, 1, 2, 3, 4 (each within the tick period).
        let ticks: Vec<f64> = (0..100).map(|i| f64::from(i) * 0.05).collect();
        let sent = sent_at(&mut s, ticks);
        assert_eq!(sent.len(), 5, "{sent:?}");
        for (k, x) in sent.iter().enumerate() {
            assert!((x - k as f64).abs() < 1e-6, "{sent:?}");
        }
        // Jitter does not drift: ticks at 5.03, 6.02, 6.99 (early: not yet), 7.01.
        assert_eq!(sent_at(&mut s, [5.03, 6.02, 6.99, 7.01]), vec![5.03, 6.02, 7.01]);
        // A jump of 60 s: one heartbeat, then a full period later, no catch-up burst.
        let sent = sent_at(&mut s, [67.5, 67.55, 67.6, 68.0, 68.49, 68.5]);
        assert_eq!(sent, vec![67.5, 68.5]);
        // A clock that went back (sim reset): one at once, then 1 Hz again.
        let sent = sent_at(&mut s, [1.0, 1.5, 1.99, 2.0, 2.5, 3.0]);
        assert_eq!(sent, vec![1.0, 2.0, 3.0]);
        assert_eq!(s.counters().heartbeats_sent, 5 + 3 + 2 + 3);
        // Rate 0: none.
        let mut s = SystemState::new(SystemConfig { heartbeat_rate_hz: 0.0, ..SystemConfig::default() }).unwrap_or_else(|e| panic!("{e}"));
        assert!(sent_at(&mut s, (0..50).map(f64::from)).is_empty());
        // 2 Hz.
        let mut s = SystemState::new(SystemConfig { heartbeat_rate_hz: 2.0, ..SystemConfig::default() }).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(sent_at(&mut s, (0..20).map(|i| f64::from(i) * 0.25)).len(), 10);
    }

    #[test]
    fn heartbeat_rate_over_the_window() {
        let mut s = sys();
        assert_eq!(s.heartbeat_rate_hz(t(0.0)), 0.0);
        s.tick(t(0.0));
        for i in 1..=20 {
            s.on_heartbeat(1, 1, &copter_guided_armed(), t(f64::from(i)));
            s.on_heartbeat(7, 1, &copter_guided_armed(), t(f64::from(i))); // not counted
        }
        assert!((s.heartbeat_rate_hz(t(20.0)) - 1.0).abs() < 1e-9);
        // Before a full window: over the time since start.
        let mut s2 = sys();
        s2.tick(t(0.0));
        for i in 1..=4 {
            s2.on_heartbeat(1, 1, &copter_guided_armed(), t(f64::from(i)));
        }
        assert!((s2.heartbeat_rate_hz(t(4.0)) - 1.0).abs() < 1e-9);
        // Heartbeats stop: the rate decays to 0 over the window.
        assert!((s.heartbeat_rate_hz(t(25.0)) - 0.5).abs() < 1e-9);
        s.tick(t(31.0));
        assert_eq!(s.heartbeat_rate_hz(t(31.0)), 0.0);
        assert_eq!(s.since_last_heartbeat_s(t(31.0)), Some(11.0));
        assert_eq!(s.counters().heartbeats, 20);
        assert_eq!(s.counters().heartbeats_ignored, 20);
    }
}
