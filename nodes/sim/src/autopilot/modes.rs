//! The mode tables: every ArduCopter and PX4 mode with its number, flags and what the
//! simulation does in it.

use super::*;

/// What a mode does in the simulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Behaviour {
    /// Hold position and heading.
    Hold,
    /// ArduCopter GUIDED: setpoints, NAV_TAKEOFF.
    Guided,
    /// PX4 OFFBOARD.
    Offboard,
    /// PX4 AUTO.TAKEOFF.
    Takeoff,
    Rtl,
    Land,
    /// A real mode the simulator refuses to enter.
    NotSimulated,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModeDef {
    pub name: &'static str,
    /// The HEARTBEAT custom_mode.
    pub custom_mode: u32,
    pub behaviour: Behaviour,
    pub armable: bool,
    /// base_mode flags the firmware sets in this mode (without CUSTOM_MODE_ENABLED / SAFETY_ARMED).
    pub(super) base_flags: u8,
}

pub(super) const F_MANUAL: u8 = mode_flag::MANUAL_INPUT_ENABLED;
pub(super) const F_STABILIZE: u8 = mode_flag::STABILIZE_ENABLED;
pub(super) const F_GUIDED: u8 = mode_flag::GUIDED_ENABLED;
pub(super) const F_AUTO: u8 = mode_flag::AUTO_ENABLED;
pub(super) const F_CUSTOM: u8 = mode_flag::CUSTOM_MODE_ENABLED;
pub(super) const F_ARMED: u8 = mode_flag::SAFETY_ARMED;

pub(super) const fn ac(name: &'static str, n: u32, behaviour: Behaviour, armable: bool, guided_flag: bool) -> ModeDef {
    ModeDef { name, custom_mode: n, behaviour, armable, base_flags: F_STABILIZE | F_MANUAL | if guided_flag { F_GUIDED } else { 0 } }
}

pub(super) const fn px(name: &'static str, main: u8, sub: u8, behaviour: Behaviour, armable: bool) -> ModeDef {
    let base_flags = match main {
        px4_main::MANUAL | px4_main::ALTCTL | px4_main::POSCTL | px4_main::STABILIZED => F_MANUAL | F_STABILIZE,
        px4_main::ACRO | px4_main::RATTITUDE => F_MANUAL,
        _ => F_AUTO | F_GUIDED | F_STABILIZE,
    };
    ModeDef { name, custom_mode: px4_custom_mode(main, sub), behaviour, armable, base_flags }
}

use Behaviour::{Guided as G, Hold as H, Land as L, NotSimulated as N, Offboard as O, Rtl as R, Takeoff as T};

/// ArduCopter's modes as simulated (the numbers: `mavlink_wire::modes`, ArduCopter/mode.h
/// `Mode::Number`).
pub const ARDUCOPTER_MODES: &[ModeDef] = &[
    ac("STABILIZE", arducopter::STABILIZE, H, true, false),
    ac("ACRO", arducopter::ACRO, N, true, false),
    ac("ALT_HOLD", arducopter::ALT_HOLD, H, true, false),
    ac("AUTO", arducopter::AUTO, N, false, true),
    ac("GUIDED", arducopter::GUIDED, G, true, true),
    ac("LOITER", arducopter::LOITER, H, true, true),
    ac("RTL", arducopter::RTL, R, false, true),
    ac("CIRCLE", arducopter::CIRCLE, N, false, true),
    ac("LAND", arducopter::LAND, L, false, false),
    ac("DRIFT", arducopter::DRIFT, N, true, false),
    ac("SPORT", arducopter::SPORT, N, true, false),
    ac("FLIP", arducopter::FLIP, N, false, false),
    ac("AUTOTUNE", arducopter::AUTOTUNE, N, false, false),
    ac("POSHOLD", arducopter::POSHOLD, H, true, true),
    ac("BRAKE", arducopter::BRAKE, H, false, true),
    ac("THROW", arducopter::THROW, N, true, false),
    ac("AVOID_ADSB", arducopter::AVOID_ADSB, N, false, true),
    ac("GUIDED_NOGPS", arducopter::GUIDED_NOGPS, N, true, false),
    ac("SMART_RTL", arducopter::SMART_RTL, N, false, true),
    ac("FLOWHOLD", arducopter::FLOWHOLD, N, true, false),
    ac("FOLLOW", arducopter::FOLLOW, N, false, true),
    ac("ZIGZAG", arducopter::ZIGZAG, N, true, false),
    ac("SYSTEMID", arducopter::SYSTEMID, N, false, false),
    ac("AUTOROTATE", arducopter::AUTOROTATE, N, false, false),
    ac("AUTO_RTL", arducopter::AUTO_RTL, N, false, false),
    ac("TURTLE", arducopter::TURTLE, N, true, false),
];

/// PX4's modes as simulated (main / sub numbers: `mavlink_wire::modes`, px4_custom_mode.h),
/// named as QGroundControl shows them.
pub const PX4_MODES: &[ModeDef] = &[
    px("MANUAL", px4_main::MANUAL, 0, N, true),
    px("ALTCTL", px4_main::ALTCTL, 0, H, true),
    px("POSCTL", px4_main::POSCTL, 0, H, true),
    px("AUTO.READY", px4_main::AUTO, px4_auto::READY, N, true),
    px("AUTO.TAKEOFF", px4_main::AUTO, px4_auto::TAKEOFF, T, true),
    px("AUTO.LOITER", px4_main::AUTO, px4_auto::LOITER, H, true),
    px("AUTO.MISSION", px4_main::AUTO, px4_auto::MISSION, N, true),
    px("AUTO.RTL", px4_main::AUTO, px4_auto::RTL, R, false),
    px("AUTO.LAND", px4_main::AUTO, px4_auto::LAND, L, false),
    px("AUTO.RTGS", px4_main::AUTO, px4_auto::RTGS, N, false),
    px("AUTO.FOLLOW_TARGET", px4_main::AUTO, px4_auto::FOLLOW_TARGET, N, false),
    px("AUTO.PRECLAND", px4_main::AUTO, px4_auto::PRECLAND, N, false),
    px("ACRO", px4_main::ACRO, 0, N, true),
    px("OFFBOARD", px4_main::OFFBOARD, 0, O, true),
    px("STABILIZED", px4_main::STABILIZED, 0, N, true),
    px("RATTITUDE", px4_main::RATTITUDE, 0, N, true),
];

pub fn mode_table(flavour: Flavour) -> &'static [ModeDef] {
    match flavour {
        Flavour::Ardupilot => ARDUCOPTER_MODES,
        Flavour::Px4 => PX4_MODES,
    }
}

pub fn mode_by_name(flavour: Flavour, name: &str) -> Option<ModeDef> {
    mode_table(flavour).iter().copied().find(|m| m.name.eq_ignore_ascii_case(name))
}

pub fn mode_by_custom(flavour: Flavour, custom_mode: u32) -> Option<ModeDef> {
    mode_table(flavour).iter().copied().find(|m| m.custom_mode == custom_mode)
}

pub(super) fn mode_named(flavour: Flavour, name: &str) -> ModeDef {
    // The names used internally are all in the tables (a test checks it).
    mode_by_name(flavour, name).unwrap_or(mode_table(flavour)[0])
}
