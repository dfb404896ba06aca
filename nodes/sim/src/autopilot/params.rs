//! The autopilot's parameters: the firmware flavour, ids, timeouts, telemetry rates.

use super::*;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Flavour {
    /// ArduCopter semantics (the paper's field setup).
    #[default]
    Ardupilot,
    /// PX4 semantics (the paper's simulation setup).
    Px4,
}

impl std::fmt::Display for Flavour {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Flavour::Ardupilot => "ardupilot",
            Flavour::Px4 => "px4",
        })
    }
}

/// | parameter | default | source |
/// |---|---|---|
/// | `flavour` | ardupilot | the paper's field vehicle |
/// | `system_id`, `component_id` | 1, 1 | SYSID_THISMAV / MAV_SYS_ID; MAV_COMP_ID_AUTOPILOT1 |
/// | `guided_timeout_s` | 3 | ArduCopter GUID_TIMEOUT |
/// | `offboard_timeout_s` | 1 | PX4 COM_OF_LOSS_T |
/// | `offboard_min_rate_hz` | 2 | PX4 offboard docs: stream > 2 Hz before and during OFFBOARD |
/// | `takeoff_speed_mps` | 2.5 | ArduCopter WPNAV_SPEED_UP 250 cm/s |
/// | `rtl_altitude_m` | 15 | ArduCopter RTL_ALT 1500 cm |
/// | `disarm_delay_s` | 10 | ArduCopter DISARM_DELAY, PX4 COM_DISARM_PRFLT (0 = never) |
/// | `max_setpoint_speed_mps` | 50 | sanity limit for setpoints |
/// | `rate_heartbeat_hz` | 1 | both firmwares |
/// | `rate_sys_status_hz`, `rate_extended_sys_state_hz` | 2, 2 | SR_EXT_STAT 2 |
/// | `rate_local_position_hz`, `rate_global_position_hz` | 10, 10 | SR_POSITION 10 (companion link) |
/// | `rate_attitude_hz`, `rate_attitude_quaternion_hz` | 10, 10 | SR_EXTRA1 10 |
/// | `rate_mount_orientation_hz` | 10 | the mission's gimbal read-back |
/// | `airborne_mode` | "" | the mode of a vehicle that starts airborne: "" = GUIDED (ArduPilot) / AUTO.LOITER (PX4); a hold mode such as LOITER lets a launch script hand over to GUIDED as the pilot does |
///
/// A rate of 0 turns the stream off (HEARTBEAT must stay on).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutopilotParams {
    pub flavour: Flavour,
    pub system_id: u8,
    pub component_id: u8,
    pub guided_timeout_s: f64,
    pub offboard_timeout_s: f64,
    pub offboard_min_rate_hz: f64,
    pub takeoff_speed_mps: f64,
    pub rtl_altitude_m: f64,
    pub disarm_delay_s: f64,
    pub max_setpoint_speed_mps: f64,
    pub rate_heartbeat_hz: f64,
    pub rate_sys_status_hz: f64,
    pub rate_extended_sys_state_hz: f64,
    pub rate_local_position_hz: f64,
    pub rate_global_position_hz: f64,
    pub rate_attitude_hz: f64,
    pub rate_attitude_quaternion_hz: f64,
    pub rate_mount_orientation_hz: f64,
    pub airborne_mode: String,
}

impl Default for AutopilotParams {
    fn default() -> Self {
        AutopilotParams {
            flavour: Flavour::Ardupilot,
            system_id: 1,
            component_id: 1,
            guided_timeout_s: DEFAULT_GUIDED_TIMEOUT_S,
            offboard_timeout_s: DEFAULT_OFFBOARD_TIMEOUT_S,
            offboard_min_rate_hz: DEFAULT_OFFBOARD_MIN_RATE_HZ,
            takeoff_speed_mps: DEFAULT_TAKEOFF_SPEED_MPS,
            rtl_altitude_m: DEFAULT_RTL_ALTITUDE_M,
            disarm_delay_s: DEFAULT_DISARM_DELAY_S,
            max_setpoint_speed_mps: DEFAULT_MAX_SETPOINT_SPEED_MPS,
            rate_heartbeat_hz: DEFAULT_RATE_HEARTBEAT_HZ,
            rate_sys_status_hz: DEFAULT_RATE_EXT_STAT_HZ,
            rate_extended_sys_state_hz: DEFAULT_RATE_EXT_STAT_HZ,
            rate_local_position_hz: DEFAULT_RATE_POSITION_HZ,
            rate_global_position_hz: DEFAULT_RATE_POSITION_HZ,
            rate_attitude_hz: DEFAULT_RATE_EXTRA1_HZ,
            rate_attitude_quaternion_hz: DEFAULT_RATE_EXTRA1_HZ,
            rate_mount_orientation_hz: DEFAULT_RATE_MOUNT_HZ,
            airborne_mode: String::new(),
        }
    }
}

impl AutopilotParams {
    pub fn validate(&self) -> Result<(), String> {
        if self.system_id == 0 {
            return Err("autopilot.system_id must be 1..=255 (0 is the broadcast id)".into());
        }
        if self.component_id == 0 {
            return Err("autopilot.component_id must be 1..=255 (0 is MAV_COMP_ID_ALL)".into());
        }
        if !self.airborne_mode.is_empty() {
            match mode_by_name(self.flavour, &self.airborne_mode) {
                Some(m) if matches!(m.behaviour, Behaviour::Hold | Behaviour::Guided) => {}
                Some(_) => {
                    return Err(format!(
                        "autopilot.airborne_mode {}: not a mode that holds the vehicle (e.g. GUIDED, LOITER, BRAKE; PX4: AUTO.LOITER, POSCTL)",
                        self.airborne_mode
                    ))
                }
                None => return Err(format!("autopilot.airborne_mode {}: no such {} mode", self.airborne_mode, self.flavour)),
            }
        }
        let positive = [
            ("guided_timeout_s", self.guided_timeout_s),
            ("offboard_timeout_s", self.offboard_timeout_s),
            ("offboard_min_rate_hz", self.offboard_min_rate_hz),
            ("takeoff_speed_mps", self.takeoff_speed_mps),
            ("rtl_altitude_m", self.rtl_altitude_m),
            ("max_setpoint_speed_mps", self.max_setpoint_speed_mps),
            ("rate_heartbeat_hz", self.rate_heartbeat_hz),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("autopilot.{name} must be a finite number > 0, got {v}"));
            }
        }
        let non_negative = [
            ("disarm_delay_s", self.disarm_delay_s),
            ("rate_sys_status_hz", self.rate_sys_status_hz),
            ("rate_extended_sys_state_hz", self.rate_extended_sys_state_hz),
            ("rate_local_position_hz", self.rate_local_position_hz),
            ("rate_global_position_hz", self.rate_global_position_hz),
            ("rate_attitude_hz", self.rate_attitude_hz),
            ("rate_attitude_quaternion_hz", self.rate_attitude_quaternion_hz),
            ("rate_mount_orientation_hz", self.rate_mount_orientation_hz),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("autopilot.{name} must be a finite number >= 0, got {v}"));
            }
        }
        if self.rtl_altitude_m > MAX_TAKEOFF_ALT_M {
            return Err(format!("autopilot.rtl_altitude_m must be <= {MAX_TAKEOFF_ALT_M}, got {}", self.rtl_altitude_m));
        }
        Ok(())
    }
}
