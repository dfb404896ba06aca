//! Flight-mode names as MAVROS prints and accepts them, for ArduCopter and PX4, and the
//! `/mavros/set_mode` (mavros_msgs/SetMode) request → SET_MODE fields rule.
//!
//! Followed:
//! - `mavlink/mavros` 2.12.0 `mavros/src/lib/uas_stringify.cpp`: `arducopter_cmode_map`,
//!   `px4_cmode_map`, `str_mode_v10` (no CUSTOM_MODE_ENABLED → `MODE(0x%2X)` of the base mode;
//!   unknown custom mode → `CMODE(%u)`; PX4: reserved bits cleared, sub mode cleared unless the
//!   main mode is AUTO), `cmode_from_str` (upper-cases the request, looks the name up, else reads
//!   it as an integer with `std::stoi(s, 0, 0)`: decimal, `0x` hex or leading-`0` octal).
//! - `mavros/include/mavros/px4_custom_mode.hpp`: main mode in bits 16..23 of `custom_mode`,
//!   AUTO sub mode in bits 24..31.
//! - `mavros/src/plugins/sys_status.cpp` `set_mode_cb`: with a custom mode, base_mode gets
//!   CUSTOM_MODE_ENABLED plus the SAFETY_ARMED and HIL_ENABLED flags of the FCU's last HEARTBEAT;
//!   with an empty custom mode the request's base_mode goes out as is, custom_mode 0.
//! - ArduPilot `ArduCopter/mode.h` (`Mode::Number`) for the current ArduCopter numbers, and PX4
//!   `src/modules/commander/px4_custom_mode.h` for the current PX4 ones.
//!
//! Where MAVROS's tables lag the autopilots:
//! - ArduCopter: MAVROS stops at 20 (GUIDED_NOGPS); ArduPilot has added 21 SMART_RTL,
//!   22 FLOWHOLD, 23 FOLLOW, 24 ZIGZAG, 25 SYSTEMID, 26 AUTOROTATE, 27 AUTO_RTL, 28 TURTLE, which
//!   are here under ArduPilot's own names (MAVROS prints `CMODE(21)` … for them). 8 POSITION and
//!   10 OF_LOITER are no longer ArduCopter modes but MAVROS still lists them, so they are kept.
//! - PX4: sub mode 10 VTOL_TAKEOFF is added as `AUTO.VTOL_TAKEOFF` (MAVROS prints `CMODE(…)`).
//!   PX4 has renamed main mode 8 RATTITUDE_LEGACY and retired AUTO sub mode 7 (RTGS); MAVROS's
//!   names `RATTITUDE` and `AUTO.RTGS` are kept. PX4's newer main modes (SIMPLE, TERMINATION),
//!   POSCTL sub modes (ORBIT, SLOW — cleared as MAVROS does, so they print `POSCTL`) and the
//!   EXTERNAL sub modes have no MAVROS name and print as `CMODE(n)`.
//!
//! The numbers and names themselves are `mavlink_wire::modes`' (shared with the simulator).
//!
//! MAVROS picks the ArduPilot table from HEARTBEAT.type (copter types only); this bridge flies
//! copters, so [`Autopilot::ArduPilot`] always means the ArduCopter table.

use std::fmt;

use mavlink_wire::modes::{mode_flag, px4_main, ARDUCOPTER_MODES, MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4, PX4_MODES};
use thiserror::Error;

/// Which mode table applies, from the FCU's HEARTBEAT.autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Autopilot {
    /// MAV_AUTOPILOT_ARDUPILOTMEGA (3): the ArduCopter table.
    ArduPilot,
    /// MAV_AUTOPILOT_PX4 (12).
    Px4,
    /// Any other MAV_AUTOPILOT value (0 is GENERIC): no mode table, as in MAVROS.
    Other(u8),
}

impl Autopilot {
    /// The autopilot family from HEARTBEAT.autopilot.
    pub fn from_heartbeat(autopilot: u8) -> Self {
        match autopilot {
            MAV_AUTOPILOT_ARDUPILOTMEGA => Autopilot::ArduPilot,
            MAV_AUTOPILOT_PX4 => Autopilot::Px4,
            other => Autopilot::Other(other),
        }
    }

    /// The (custom_mode, name) table, or `None` for an autopilot without one.
    pub fn mode_table(self) -> Option<&'static [(u32, &'static str)]> {
        match self {
            Autopilot::ArduPilot => Some(ARDUCOPTER_MODES),
            Autopilot::Px4 => Some(PX4_MODES),
            Autopilot::Other(_) => None,
        }
    }
}

impl fmt::Display for Autopilot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Autopilot::ArduPilot => f.write_str("ArduPilot (ArduCopter)"),
            Autopilot::Px4 => f.write_str("PX4"),
            Autopilot::Other(n) => write!(f, "autopilot type {n}"),
        }
    }
}

/// The mode string `/mavros/state` carries for a HEARTBEAT (MAVROS `str_mode_v10`):
/// `MODE(0x%2X)` of the base mode when CUSTOM_MODE_ENABLED is not set (C's `%2X`: upper-case hex,
/// space-padded to two characters), else the table name, else `CMODE(<decimal>)`.
pub fn mode_name(autopilot: Autopilot, base_mode: u8, custom_mode: u32) -> String {
    if base_mode & mode_flag::CUSTOM_MODE_ENABLED == 0 {
        return format!("MODE(0x{base_mode:2X})");
    }
    let custom_mode = match autopilot {
        Autopilot::Px4 => px4_normalise(custom_mode),
        _ => custom_mode,
    };
    autopilot
        .mode_table()
        .and_then(|table| table.iter().find(|(n, _)| *n == custom_mode))
        .map_or_else(|| format!("CMODE({custom_mode})"), |(_, name)| (*name).to_owned())
}

/// MAVROS `str_mode_px4`: clear the reserved low 16 bits, and the sub mode unless main is AUTO.
fn px4_normalise(custom_mode: u32) -> u32 {
    let main = (custom_mode >> 16) & 0xFF;
    if main == u32::from(px4_main::AUTO) {
        custom_mode & 0xFFFF_0000
    } else {
        custom_mode & 0x00FF_0000
    }
}

/// The custom_mode of a mode name, upper-cased first as MAVROS does (`guided` = `GUIDED`);
/// names only — see [`parse_mode_request`] for numbers.
pub fn custom_mode_of(autopilot: Autopilot, name: &str) -> Option<u32> {
    let upper = name.to_ascii_uppercase();
    autopilot.mode_table()?.iter().find(|(_, n)| *n == upper).map(|(number, _)| *number)
}

/// The base_mode and custom_mode fields of the SET_MODE message for a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SetModeFields {
    /// SET_MODE.base_mode.
    pub base_mode: u8,
    /// SET_MODE.custom_mode.
    pub custom_mode: u32,
}

/// A `/mavros/set_mode` request that cannot be sent.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ModeError {
    /// Not a name in the table and not a number.
    #[error("unknown mode '{mode}' for {autopilot}; known modes: {known}")]
    UnknownMode {
        /// The mode as requested.
        mode: String,
        /// The FCU's autopilot.
        autopilot: Autopilot,
        /// The table's names, space-separated.
        known: String,
    },
    /// The FCU's autopilot has no mode table (MAVROS: "MODE: Unsupported FCU").
    #[error("cannot set mode '{mode}': {autopilot} has no custom mode table (only ArduPilot and PX4)")]
    UnsupportedAutopilot {
        /// The mode as requested.
        mode: String,
        /// The FCU's autopilot.
        autopilot: Autopilot,
    },
}

/// mavros_msgs/SetMode semantics (`set_mode_cb` + `cmode_from_str`).
///
/// - `custom_mode` empty: send `base_mode` as given, custom_mode 0.
/// - else `custom_mode` is a mode name (any case) or a number (decimal, `0x` hex, or octal with
///   a leading `0`, as `std::stoi(s, 0, 0)` reads it — but the whole string must be the number,
///   where `stoi` would take `"4abc"` as 4); base_mode = the request's `base_mode`
///   | CUSTOM_MODE_ENABLED | the SAFETY_ARMED and HIL_ENABLED bits of `fcu_base_mode`, the
///   base_mode of the FCU's latest HEARTBEAT.
pub fn parse_mode_request(autopilot: Autopilot, custom_mode: &str, base_mode: u8, fcu_base_mode: u8) -> Result<SetModeFields, ModeError> {
    if custom_mode.is_empty() {
        return Ok(SetModeFields { base_mode, custom_mode: 0 });
    }
    let Some(table) = autopilot.mode_table() else {
        return Err(ModeError::UnsupportedAutopilot { mode: custom_mode.to_owned(), autopilot });
    };
    let number = custom_mode_of(autopilot, custom_mode).or_else(|| parse_c_integer(custom_mode)).ok_or_else(|| ModeError::UnknownMode {
        mode: custom_mode.to_owned(),
        autopilot,
        known: table.iter().map(|(_, name)| *name).collect::<Vec<_>>().join(" "),
    })?;
    Ok(SetModeFields {
        base_mode: base_mode | mode_flag::CUSTOM_MODE_ENABLED | (fcu_base_mode & (mode_flag::SAFETY_ARMED | mode_flag::HIL_ENABLED)),
        custom_mode: number,
    })
}

/// An unsigned integer the way `strtol(s, _, 0)` reads it, the whole string: `0x`/`0X` hex,
/// leading `0` octal, else decimal. No sign, no spaces.
fn parse_c_integer(s: &str) -> Option<u32> {
    let (digits, radix) = if let Some(hex) = s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        (hex, 16)
    } else if s.len() > 1 && s.starts_with('0') {
        (&s[1..], 8)
    } else {
        (s, 10)
    };
    if digits.is_empty() || !digits.chars().all(|c| c.is_digit(radix)) {
        return None;
    }
    u32::from_str_radix(digits, radix).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    const CUSTOM: u8 = mode_flag::CUSTOM_MODE_ENABLED;

    #[test]
    fn every_table_entry_round_trips() {
        for ap in [Autopilot::ArduPilot, Autopilot::Px4] {
            let table = ap.mode_table().unwrap_or_default();
            assert!(!table.is_empty());
            for &(number, name) in table {
                assert_eq!(mode_name(ap, CUSTOM, number), name, "{ap}");
                assert_eq!(custom_mode_of(ap, name), Some(number), "{ap} {name}");
                assert_eq!(custom_mode_of(ap, &name.to_ascii_lowercase()), Some(number), "{ap} {name} lower-case");
                let sent = parse_mode_request(ap, name, 0, 0);
                assert_eq!(sent, Ok(SetModeFields { base_mode: CUSTOM, custom_mode: number }));
                // And by number.
                let sent = parse_mode_request(ap, &number.to_string(), 0, 0);
                assert_eq!(sent.map(|s| s.custom_mode), Ok(number));
            }
        }
    }

    #[test]
    fn arducopter_numbers() {
        let ap = Autopilot::ArduPilot;
        assert_eq!(custom_mode_of(ap, "GUIDED"), Some(4));
        assert_eq!(custom_mode_of(ap, "guided"), Some(4));
        assert_eq!(custom_mode_of(ap, "LAND"), Some(9));
        assert_eq!(custom_mode_of(ap, "SMART_RTL"), Some(21));
        assert_eq!(custom_mode_of(ap, "TURTLE"), Some(28));
        assert_eq!(custom_mode_of(ap, "OFFBOARD"), None);
        assert_eq!(mode_name(ap, CUSTOM | mode_flag::SAFETY_ARMED, 4), "GUIDED");
    }

    #[test]
    fn px4_encodings() {
        let ap = Autopilot::Px4;
        assert_eq!(custom_mode_of(ap, "OFFBOARD"), Some(0x0006_0000));
        assert_eq!(custom_mode_of(ap, "AUTO.LOITER"), Some(0x0304_0000));
        assert_eq!(custom_mode_of(ap, "POSCTL"), Some(0x0003_0000));
        assert_eq!(custom_mode_of(ap, "auto.takeoff"), Some(0x0204_0000));
        assert_eq!(custom_mode_of(ap, "AUTO.VTOL_TAKEOFF"), Some(0x0A04_0000));
        // Reserved bits and non-AUTO sub modes are cleared before lookup, as MAVROS does:
        // POSCTL ORBIT (main 3, sub 1) prints POSCTL.
        assert_eq!(mode_name(ap, CUSTOM, 0x0103_0000), "POSCTL");
        assert_eq!(mode_name(ap, CUSTOM, 0x0006_1234), "OFFBOARD");
        // An unknown AUTO sub mode keeps its sub mode in CMODE.
        assert_eq!(mode_name(ap, CUSTOM, 0x0B04_0000), format!("CMODE({})", 0x0B04_0000u32));
        // Main mode 10 (TERMINATION) has no MAVROS name.
        assert_eq!(mode_name(ap, CUSTOM, 0x000A_0000), format!("CMODE({})", 0x000A_0000u32));
        // Numeric forms as stoi(s, 0, 0): hex and decimal.
        assert_eq!(parse_mode_request(ap, "0x00060000", 0, 0).map(|s| s.custom_mode), Ok(0x0006_0000));
        assert_eq!(parse_mode_request(ap, "393216", 0, 0).map(|s| s.custom_mode), Ok(0x0006_0000));
    }

    #[test]
    fn unknown_custom_mode_and_base_mode_strings() {
        assert_eq!(mode_name(Autopilot::ArduPilot, CUSTOM, 12), "CMODE(12)");
        assert_eq!(mode_name(Autopilot::ArduPilot, CUSTOM, 99), "CMODE(99)");
        assert_eq!(mode_name(Autopilot::Other(0), CUSTOM, 4), "CMODE(4)");
        // No CUSTOM_MODE_ENABLED: MAVROS prints the base mode as MODE(0x%2X).
        assert_eq!(mode_name(Autopilot::ArduPilot, 0x50, 4), "MODE(0x50)");
        assert_eq!(mode_name(Autopilot::Px4, 0xC0, 0), "MODE(0xC0)");
        assert_eq!(mode_name(Autopilot::Px4, 0x04, 0), "MODE(0x 4)");
    }

    #[test]
    fn set_mode_base_mode_rule() {
        let ap = Autopilot::ArduPilot;
        // Armed FCU stays armed; HIL carried; other FCU flags (e.g. GUIDED 0x08) not copied.
        let armed_hb = mode_flag::SAFETY_ARMED | 0x08 | CUSTOM;
        assert_eq!(parse_mode_request(ap, "GUIDED", 0, armed_hb), Ok(SetModeFields { base_mode: 0x81, custom_mode: 4 }));
        assert_eq!(parse_mode_request(ap, "LAND", 0, mode_flag::HIL_ENABLED), Ok(SetModeFields { base_mode: 0x21, custom_mode: 9 }));
        // The request's base_mode is OR-ed in.
        assert_eq!(parse_mode_request(ap, "GUIDED", 0x08, 0).map(|s| s.base_mode), Ok(0x09));
        // Empty custom mode: base mode as is, even for an unknown autopilot.
        assert_eq!(parse_mode_request(Autopilot::Other(0), "", 216, mode_flag::SAFETY_ARMED), Ok(SetModeFields { base_mode: 216, custom_mode: 0 }));
        // Octal as stoi base 0 reads it.
        assert_eq!(parse_mode_request(ap, "010", 0, 0).map(|s| s.custom_mode), Ok(8));
    }

    #[test]
    fn bad_requests_name_mode_and_autopilot() {
        let e = parse_mode_request(Autopilot::ArduPilot, "OFFBOARD", 0, 0);
        let msg = e.as_ref().err().map(ToString::to_string).unwrap_or_default();
        assert!(msg.contains("'OFFBOARD'") && msg.contains("ArduPilot"), "{msg}");
        assert!(msg.contains("GUIDED"), "lists known modes: {msg}");
        let msg = parse_mode_request(Autopilot::Px4, "GUIDED", 0, 0).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(msg.contains("'GUIDED'") && msg.contains("PX4"), "{msg}");
        for bad in ["4abc", " 4", "-1", "+4", "0x", "09", "99999999999", "CMODE(4)"] {
            assert!(matches!(parse_mode_request(Autopilot::ArduPilot, bad, 0, 0), Err(ModeError::UnknownMode { .. })), "{bad}");
        }
        assert!(matches!(parse_mode_request(Autopilot::Other(0), "4", 0, 0), Err(ModeError::UnsupportedAutopilot { .. })));
    }

    #[test]
    fn autopilot_from_heartbeat() {
        assert_eq!(Autopilot::from_heartbeat(3), Autopilot::ArduPilot);
        assert_eq!(Autopilot::from_heartbeat(12), Autopilot::Px4);
        assert_eq!(Autopilot::from_heartbeat(0), Autopilot::Other(0));
    }
}
