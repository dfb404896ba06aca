//! Firmware mode numbers, in one place for both ends of the link: ArduCopter's `custom_mode`
//! numbers and PX4's main and sub modes (and how PX4 packs them into `custom_mode`), with the
//! names MAVROS gives them; the HEARTBEAT `base_mode` flags and autopilot ids; and the MAVLink
//! version a link sends. MAVROS's string rules (`MODE(0x..)`, `CMODE(n)`, set_mode parsing)
//! stay in the bridge (`mavlink_bridge::modes`); what each mode does in the simulator stays in
//! its autopilot.
//!
//! Sources: ArduPilot `ArduCopter/mode.h` (`Mode::Number`), PX4
//! `src/modules/commander/px4_custom_mode.h`, MAVROS 2.12.0 `uas_stringify.cpp`
//! (`arducopter_cmode_map`, `px4_cmode_map`: the names), MAVLink `common.xml` (`MAV_MODE_FLAG`,
//! `MAV_AUTOPILOT`). Where MAVROS's tables lag the autopilots (ArduCopter 21..=28, PX4's
//! VTOL_TAKEOFF) the firmware's own names are used; 8 POSITION and 10 OF_LOITER are no longer
//! ArduCopter modes but MAVROS still lists them, so they are kept.

/// MAV_MODE_FLAG bits of HEARTBEAT.base_mode (common.xml).
pub mod mode_flag {
    /// custom_mode carries the autopilot's mode.
    pub const CUSTOM_MODE_ENABLED: u8 = 1;
    pub const TEST_ENABLED: u8 = 2;
    pub const AUTO_ENABLED: u8 = 4;
    pub const GUIDED_ENABLED: u8 = 8;
    pub const STABILIZE_ENABLED: u8 = 16;
    pub const HIL_ENABLED: u8 = 32;
    pub const MANUAL_INPUT_ENABLED: u8 = 64;
    pub const SAFETY_ARMED: u8 = 128;
}

/// MAV_AUTOPILOT_ARDUPILOTMEGA, HEARTBEAT.autopilot of every ArduPilot vehicle.
pub const MAV_AUTOPILOT_ARDUPILOTMEGA: u8 = 3;
/// MAV_AUTOPILOT_PX4.
pub const MAV_AUTOPILOT_PX4: u8 = 12;

/// ArduCopter custom_mode numbers (`Mode::Number`; 8 and 10 as MAVROS still lists them).
pub mod arducopter {
    pub const STABILIZE: u32 = 0;
    pub const ACRO: u32 = 1;
    pub const ALT_HOLD: u32 = 2;
    pub const AUTO: u32 = 3;
    pub const GUIDED: u32 = 4;
    pub const LOITER: u32 = 5;
    pub const RTL: u32 = 6;
    pub const CIRCLE: u32 = 7;
    pub const POSITION: u32 = 8;
    pub const LAND: u32 = 9;
    pub const OF_LOITER: u32 = 10;
    pub const DRIFT: u32 = 11;
    pub const SPORT: u32 = 13;
    pub const FLIP: u32 = 14;
    pub const AUTOTUNE: u32 = 15;
    pub const POSHOLD: u32 = 16;
    pub const BRAKE: u32 = 17;
    pub const THROW: u32 = 18;
    pub const AVOID_ADSB: u32 = 19;
    pub const GUIDED_NOGPS: u32 = 20;
    pub const SMART_RTL: u32 = 21;
    pub const FLOWHOLD: u32 = 22;
    pub const FOLLOW: u32 = 23;
    pub const ZIGZAG: u32 = 24;
    pub const SYSTEMID: u32 = 25;
    pub const AUTOROTATE: u32 = 26;
    pub const AUTO_RTL: u32 = 27;
    pub const TURTLE: u32 = 28;
}

/// ArduCopter custom_mode numbers and names (MAVROS `arducopter_cmode_map` 0..=20, then
/// ArduPilot `Mode::Number` 21..=28).
pub const ARDUCOPTER_MODES: &[(u32, &str)] = &[
    (arducopter::STABILIZE, "STABILIZE"),
    (arducopter::ACRO, "ACRO"),
    (arducopter::ALT_HOLD, "ALT_HOLD"),
    (arducopter::AUTO, "AUTO"),
    (arducopter::GUIDED, "GUIDED"),
    (arducopter::LOITER, "LOITER"),
    (arducopter::RTL, "RTL"),
    (arducopter::CIRCLE, "CIRCLE"),
    (arducopter::POSITION, "POSITION"),
    (arducopter::LAND, "LAND"),
    (arducopter::OF_LOITER, "OF_LOITER"),
    (arducopter::DRIFT, "DRIFT"),
    (arducopter::SPORT, "SPORT"),
    (arducopter::FLIP, "FLIP"),
    (arducopter::AUTOTUNE, "AUTOTUNE"),
    (arducopter::POSHOLD, "POSHOLD"),
    (arducopter::BRAKE, "BRAKE"),
    (arducopter::THROW, "THROW"),
    (arducopter::AVOID_ADSB, "AVOID_ADSB"),
    (arducopter::GUIDED_NOGPS, "GUIDED_NOGPS"),
    (arducopter::SMART_RTL, "SMART_RTL"),
    (arducopter::FLOWHOLD, "FLOWHOLD"),
    (arducopter::FOLLOW, "FOLLOW"),
    (arducopter::ZIGZAG, "ZIGZAG"),
    (arducopter::SYSTEMID, "SYSTEMID"),
    (arducopter::AUTOROTATE, "AUTOROTATE"),
    (arducopter::AUTO_RTL, "AUTO_RTL"),
    (arducopter::TURTLE, "TURTLE"),
];

/// PX4 main modes (`px4_custom_mode.hpp` MAIN_MODE).
pub mod px4_main {
    /// MANUAL.
    pub const MANUAL: u8 = 1;
    /// ALTCTL.
    pub const ALTCTL: u8 = 2;
    /// POSCTL.
    pub const POSCTL: u8 = 3;
    /// AUTO (the sub mode says which).
    pub const AUTO: u8 = 4;
    /// ACRO.
    pub const ACRO: u8 = 5;
    /// OFFBOARD.
    pub const OFFBOARD: u8 = 6;
    /// STABILIZED.
    pub const STABILIZED: u8 = 7;
    /// RATTITUDE (PX4 now: RATTITUDE_LEGACY).
    pub const RATTITUDE: u8 = 8;
}

/// PX4 AUTO sub modes (`px4_custom_mode.hpp` SUB_MODE_AUTO; VTOL_TAKEOFF from PX4's header).
pub mod px4_auto {
    /// AUTO.READY.
    pub const READY: u8 = 1;
    /// AUTO.TAKEOFF.
    pub const TAKEOFF: u8 = 2;
    /// AUTO.LOITER.
    pub const LOITER: u8 = 3;
    /// AUTO.MISSION.
    pub const MISSION: u8 = 4;
    /// AUTO.RTL.
    pub const RTL: u8 = 5;
    /// AUTO.LAND.
    pub const LAND: u8 = 6;
    /// AUTO.RTGS (retired in PX4, kept by MAVROS).
    pub const RTGS: u8 = 7;
    /// AUTO.FOLLOW_TARGET.
    pub const FOLLOW_TARGET: u8 = 8;
    /// AUTO.PRECLAND.
    pub const PRECLAND: u8 = 9;
    /// AUTO.VTOL_TAKEOFF (not in MAVROS).
    pub const VTOL_TAKEOFF: u8 = 10;
}

/// PX4 custom_mode from a main and a sub mode (`px4::define_mode`): main in bits 16..23, sub in
/// bits 24..31, the low 16 bits reserved (zero).
pub const fn px4_custom_mode(main: u8, sub: u8) -> u32 {
    ((main as u32) << 16) | ((sub as u32) << 24)
}

/// PX4 custom_mode values and names (MAVROS `px4_cmode_map`, plus AUTO.VTOL_TAKEOFF).
pub const PX4_MODES: &[(u32, &str)] = &[
    (px4_custom_mode(px4_main::MANUAL, 0), "MANUAL"),
    (px4_custom_mode(px4_main::ACRO, 0), "ACRO"),
    (px4_custom_mode(px4_main::ALTCTL, 0), "ALTCTL"),
    (px4_custom_mode(px4_main::POSCTL, 0), "POSCTL"),
    (px4_custom_mode(px4_main::OFFBOARD, 0), "OFFBOARD"),
    (px4_custom_mode(px4_main::STABILIZED, 0), "STABILIZED"),
    (px4_custom_mode(px4_main::RATTITUDE, 0), "RATTITUDE"),
    (px4_custom_mode(px4_main::AUTO, px4_auto::MISSION), "AUTO.MISSION"),
    (px4_custom_mode(px4_main::AUTO, px4_auto::LOITER), "AUTO.LOITER"),
    (px4_custom_mode(px4_main::AUTO, px4_auto::RTL), "AUTO.RTL"),
    (px4_custom_mode(px4_main::AUTO, px4_auto::LAND), "AUTO.LAND"),
    (px4_custom_mode(px4_main::AUTO, px4_auto::RTGS), "AUTO.RTGS"),
    (px4_custom_mode(px4_main::AUTO, px4_auto::READY), "AUTO.READY"),
    (px4_custom_mode(px4_main::AUTO, px4_auto::TAKEOFF), "AUTO.TAKEOFF"),
    (px4_custom_mode(px4_main::AUTO, px4_auto::FOLLOW_TARGET), "AUTO.FOLLOW_TARGET"),
    (px4_custom_mode(px4_main::AUTO, px4_auto::PRECLAND), "AUTO.PRECLAND"),
    (px4_custom_mode(px4_main::AUTO, px4_auto::VTOL_TAKEOFF), "AUTO.VTOL_TAKEOFF"),
];

/// Which MAVLink version a link sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VersionPolicy {
    /// Always MAVLink 1.
    V1,
    /// Always MAVLink 2 (ArduPilot SERIALn_PROTOCOL = 2).
    V2,
    /// MAVLink 1 until a valid MAVLink 2 frame is heard (how PX4 with MAV_PROTO_VER = 0 and
    /// MAVROS start a link).
    Auto,
}

impl VersionPolicy {
    /// A `mavlink_version` parameter: 0 (auto), 1 or 2.
    pub fn from_param(v: i64) -> Result<Self, String> {
        match v {
            0 => Ok(VersionPolicy::Auto),
            1 => Ok(VersionPolicy::V1),
            2 => Ok(VersionPolicy::V2),
            other => Err(format!("expected 0 (auto), 1 or 2, got {other}")),
        }
    }

    /// Whether a frame goes out as MAVLink 2, given whether a MAVLink 2 frame has been heard.
    pub fn sends_v2(self, heard_v2: bool) -> bool {
        match self {
            VersionPolicy::V1 => false,
            VersionPolicy::V2 => true,
            VersionPolicy::Auto => heard_v2,
        }
    }
}

/// One autopilot's mode table and the two modes of a handover, by the names MAVROS prints: where
/// the pilot parks the vehicle (a position hold) and the mode the companion commands it in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AutopilotModes {
    /// `ardupilot` or `px4`, as the simulator's `autopilot.flavour` and the launch scripts'
    /// `--autopilot` name it.
    pub name: &'static str,
    pub modes: &'static [(u32, &'static str)],
    pub hold: &'static str,
    pub handover: &'static str,
}

/// ArduCopter hands over from LOITER to GUIDED; PX4 from AUTO.LOITER (its Hold mode) to OFFBOARD.
pub const AUTOPILOTS: [AutopilotModes; 2] = [
    AutopilotModes { name: "ardupilot", modes: ARDUCOPTER_MODES, hold: "LOITER", handover: "GUIDED" },
    AutopilotModes { name: "px4", modes: PX4_MODES, hold: "AUTO.LOITER", handover: "OFFBOARD" },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constants_match_the_mavlink_crate() {
        use mavlink::dialects::ardupilotmega::{MavAutopilot, MavModeFlag};
        let flags = [
            (MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode_flag::CUSTOM_MODE_ENABLED),
            (MavModeFlag::MAV_MODE_FLAG_TEST_ENABLED, mode_flag::TEST_ENABLED),
            (MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED, mode_flag::AUTO_ENABLED),
            (MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED, mode_flag::GUIDED_ENABLED),
            (MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED, mode_flag::STABILIZE_ENABLED),
            (MavModeFlag::MAV_MODE_FLAG_HIL_ENABLED, mode_flag::HIL_ENABLED),
            (MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED, mode_flag::MANUAL_INPUT_ENABLED),
            (MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED, mode_flag::SAFETY_ARMED),
        ];
        for (theirs, ours) in flags {
            assert_eq!(theirs.bits(), ours, "{theirs:?}");
        }
        assert_eq!(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA as u32, u32::from(MAV_AUTOPILOT_ARDUPILOTMEGA));
        assert_eq!(MavAutopilot::MAV_AUTOPILOT_PX4 as u32, u32::from(MAV_AUTOPILOT_PX4));
    }

    #[test]
    fn the_handover_modes_are_in_their_tables() {
        for a in AUTOPILOTS {
            for m in [a.hold, a.handover] {
                assert!(a.modes.iter().any(|(_, n)| *n == m), "{}: {m} is not in its table", a.name);
            }
        }
    }

    #[test]
    fn arducopter_numbers() {
        let number = |name: &str| ARDUCOPTER_MODES.iter().find(|(_, n)| *n == name).map(|(v, _)| *v);
        assert_eq!(number("GUIDED"), Some(4));
        assert_eq!(number("LOITER"), Some(5));
        assert_eq!(number("LAND"), Some(9));
        assert_eq!(number("SMART_RTL"), Some(21));
        assert_eq!(number("TURTLE"), Some(28));
        assert_eq!(arducopter::GUIDED, 4);
        let mut seen = std::collections::BTreeSet::new();
        assert!(ARDUCOPTER_MODES.iter().all(|(v, _)| seen.insert(*v)), "numbers are unique");
    }

    #[test]
    fn px4_encodings() {
        let number = |name: &str| PX4_MODES.iter().find(|(_, n)| *n == name).map(|(v, _)| *v);
        assert_eq!(number("OFFBOARD"), Some(0x0006_0000));
        assert_eq!(number("AUTO.LOITER"), Some(0x0304_0000));
        assert_eq!(number("POSCTL"), Some(0x0003_0000));
        assert_eq!(number("AUTO.TAKEOFF"), Some(0x0204_0000));
        assert_eq!(number("AUTO.VTOL_TAKEOFF"), Some(0x0A04_0000));
        assert_eq!(px4_custom_mode(px4_main::AUTO, px4_auto::LAND), 0x0604_0000);
    }

    #[test]
    fn version_policy() {
        assert_eq!(VersionPolicy::from_param(0), Ok(VersionPolicy::Auto));
        assert_eq!(VersionPolicy::from_param(2), Ok(VersionPolicy::V2));
        assert!(VersionPolicy::from_param(3).unwrap_err().contains("got 3"));
        assert!(!VersionPolicy::Auto.sends_v2(false) && VersionPolicy::Auto.sends_v2(true));
        assert!(VersionPolicy::V2.sends_v2(false) && !VersionPolicy::V1.sends_v2(true));
    }
}
