//! The mission state machine as a table of (from, event, to) rows (STYLE.md, after aerostack2):
//! the whole behaviour on one screen. Guards are the events themselves — the supervisor computes
//! which events hold at each step ([`crate::supervisor`]) and the first of them, in [`Event`]'s
//! priority order, that has a row for the current state fires. Alerts (link lost, geofence,
//! minimum height) are events like any other.
use plume_interfaces::plume_msgs::MissionState;

/// The supervisor's states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum State {
    /// Not started: never commands.
    Idle,
    /// Started; waits for the vehicle to be put in GUIDED (OFFBOARD) by the pilot.
    WaitForGuided,
    /// Descending phase (`mission: full`): gimbal down, perception detecting, an outward spiral
    /// at constant height until a plume box is seen.
    Search,
    /// Hover; collect `smoke/flow` until the smoke's mean direction is stable.
    FlowSurvey,
    /// Yaw to face against the flow (upwind, toward the source), rate-limited.
    AlignUpwind,
    /// Descend steering over the box (waiting above it while the point below is off its middle).
    Descend,
    /// The box was lost in the descent: climb toward where it was last seen until it is seen again.
    Reacquire,
    /// In the plume: forwards the controller's command, rotated to ENU.
    Tracking,
    /// The segment is not valid: forwards the controller's smoke-lost command.
    SmokeLost,
    /// Perception or the link went quiet: zero velocity until they are back.
    Hold,
    /// The run ended; no commands. `start` begins a new one.
    Done,
    /// A safety limit was hit, or a hold lasted too long: zero velocity (climbing back above the
    /// minimum height if below it) while the vehicle stays in GUIDED. `abort` resets to idle.
    Failsafe,
}

impl State {
    pub const ALL: [State; 12] = [
        State::Idle,
        State::WaitForGuided,
        State::Search,
        State::FlowSurvey,
        State::AlignUpwind,
        State::Descend,
        State::Reacquire,
        State::Tracking,
        State::SmokeLost,
        State::Hold,
        State::Done,
        State::Failsafe,
    ];

    /// `MissionState.phase_name`.
    pub fn name(self) -> &'static str {
        match self {
            State::Idle => "IDLE",
            State::WaitForGuided => "WAIT_FOR_GUIDED",
            State::Search => "SEARCH",
            State::FlowSurvey => "FLOW_SURVEY",
            State::AlignUpwind => "ALIGN_UPWIND",
            State::Descend => "DESCEND",
            State::Reacquire => "REACQUIRE",
            State::Tracking => "TRACKING",
            State::SmokeLost => "SMOKE_LOST",
            State::Hold => "HOLD",
            State::Done => "DONE",
            State::Failsafe => "FAILSAFE",
        }
    }

    /// `MissionState.phase`.
    pub fn phase(self) -> u8 {
        match self {
            State::Idle => MissionState::PHASE_IDLE,
            State::WaitForGuided => MissionState::PHASE_WAIT_FOR_GUIDED,
            State::Search => MissionState::PHASE_SEARCH,
            State::FlowSurvey => MissionState::PHASE_FLOW_SURVEY,
            State::AlignUpwind => MissionState::PHASE_ALIGN_UPWIND,
            State::Descend => MissionState::PHASE_DESCEND,
            State::Reacquire => MissionState::PHASE_REACQUIRE,
            State::Tracking => MissionState::PHASE_TRACKING,
            State::SmokeLost => MissionState::PHASE_SMOKE_LOST,
            State::Hold => MissionState::PHASE_HOLD,
            State::Done => MissionState::PHASE_DONE,
            State::Failsafe => MissionState::PHASE_FAILSAFE,
        }
    }

    /// States in which the supervisor sends the vehicle velocity commands (only while it is in
    /// GUIDED and the link is up). WAIT_FOR_GUIDED streams zero-velocity holds instead, for the
    /// handover (`hold_stream_while_waiting`).
    pub fn commands(self) -> bool {
        FLYING.contains(&self) || self == State::Failsafe
    }

    /// The descending phase's states (`mission: full`): perception detects, the gimbal looks down.
    pub fn descending(self) -> bool {
        DESCENT.contains(&self)
    }
}

/// What can happen, in priority order: when several hold at once, the first with a row for the
/// current state fires.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Event {
    /// `supervisor/abort` was called.
    Abort,
    /// `supervisor/start` was called (or `autostart`).
    Start,
    /// The link is up and the vehicle is not in a guided mode: the pilot has it.
    NotGuided,
    /// No heartbeat-backed `/mavros/state` (connected false) or no local pose for `link_timeout_s`.
    LinkLost,
    /// Below `min_height_m` above home.
    BelowMinHeight,
    /// Farther than `geofence_radius_m` from home, horizontally.
    OutsideGeofence,
    /// The run has lasted `duration_s`.
    DurationOver,
    /// In HOLD for longer than `hold_timeout_s`.
    HoldTooLong,
    /// No segment (by stamp) or no controller command newer than the timeouts.
    PerceptionStale,
    /// Smoke lost for longer than `smoke_lost_timeout_s` (the authors' end condition).
    LostTooLong,
    /// SEARCH has seen no box for `search.max_time_s`.
    SearchTooLong,
    /// REACQUIRE climbed `reacquire.max_climb_m` without seeing the box, or the box was lost
    /// again after `reacquire.max_retries` returns to the descent.
    ReacquireFailed,
    /// Link up, guided, `mission: full`, and above the tracking height: the descent is needed.
    GuidedAbove,
    /// Link up, vehicle in a guided mode.
    Guided,
    /// Link up, guided, perception and controller fresh.
    AllClear,
    /// At or below `descend.tracking_height_m`.
    AtTrackingHeight,
    /// No box for `descend.box_lost_s` while the box steers the descent (low: one lost off to the side).
    BoxLost,
    /// FLOW_SURVEY for `survey.max_time_s` without a stable mean.
    SurveyTooLong,
    /// The survey's samples are enough and agree (`survey.*`).
    FlowStable,
    /// Facing the upwind heading within `align.tolerance_rad`.
    Aligned,
    /// A box of at least `search.min_box_score` no older than `search.box_timeout_s`.
    BoxSeen,
    /// The newest segment is not valid.
    SmokeLost,
    /// The newest segment is valid.
    SmokeSeen,
}

impl Event {
    pub const ALL: [Event; 23] = [
        Event::Abort,
        Event::Start,
        Event::NotGuided,
        Event::LinkLost,
        Event::BelowMinHeight,
        Event::OutsideGeofence,
        Event::DurationOver,
        Event::HoldTooLong,
        Event::SearchTooLong,
        Event::ReacquireFailed,
        Event::PerceptionStale,
        Event::LostTooLong,
        Event::GuidedAbove,
        Event::Guided,
        Event::AllClear,
        Event::AtTrackingHeight,
        Event::BoxLost,
        Event::SurveyTooLong,
        Event::FlowStable,
        Event::Aligned,
        Event::BoxSeen,
        Event::SmokeLost,
        Event::SmokeSeen,
    ];

    /// The event's name in the state diagram.
    pub fn name(self) -> String {
        format!("{self:?}")
    }
}

use Event as E;
use State as S;

/// The descending phase, in the mission's order.
pub const DESCENT: &[State] = &[S::Search, S::FlowSurvey, S::AlignUpwind, S::Descend, S::Reacquire];
/// In flight: the states with the vehicle under the supervisor's commands.
const FLYING: &[State] = &[S::Search, S::FlowSurvey, S::AlignUpwind, S::Descend, S::Reacquire, S::Tracking, S::SmokeLost, S::Hold];
const TRACKING: &[State] = &[S::Tracking, S::SmokeLost];

/// The transition table: (from, event, to).
pub const TABLE: &[(&[State], Event, State)] = &[
    (&[S::Idle, S::Done], E::Start, S::WaitForGuided),
    (&[S::WaitForGuided, S::Done, S::Failsafe], E::Abort, S::Idle),
    (FLYING, E::Abort, S::Done),
    (FLYING, E::NotGuided, S::WaitForGuided),
    (&[S::WaitForGuided], E::GuidedAbove, S::Search),
    (&[S::WaitForGuided], E::Guided, S::Tracking),
    // the link back, the descent starts over from SEARCH (GuidedAbove)
    (DESCENT, E::LinkLost, S::WaitForGuided),
    (TRACKING, E::LinkLost, S::Hold),
    (FLYING, E::BelowMinHeight, S::Failsafe),
    (FLYING, E::OutsideGeofence, S::Failsafe),
    (FLYING, E::DurationOver, S::Done),
    (&[S::Hold], E::HoldTooLong, S::Failsafe),
    (&[S::Search], E::SearchTooLong, S::Done),
    (&[S::Search], E::BoxSeen, S::FlowSurvey),
    (&[S::FlowSurvey], E::FlowStable, S::AlignUpwind),
    (&[S::FlowSurvey], E::SurveyTooLong, S::Descend),
    (&[S::AlignUpwind], E::Aligned, S::Descend),
    (&[S::Descend], E::AtTrackingHeight, S::Tracking),
    (&[S::Descend], E::BoxLost, S::Reacquire),
    (&[S::Reacquire], E::BoxSeen, S::Descend),
    (&[S::Reacquire], E::ReacquireFailed, S::Hold),
    (TRACKING, E::PerceptionStale, S::Hold),
    (&[S::SmokeLost], E::LostTooLong, S::Done),
    (&[S::Hold], E::AllClear, S::Tracking),
    (&[S::Tracking], E::SmokeLost, S::SmokeLost),
    (&[S::SmokeLost], E::SmokeSeen, S::Tracking),
];

/// The state `event` leads to from `from`, if the table has a row for it.
pub fn next(from: State, event: Event) -> Option<State> {
    TABLE.iter().find(|(f, e, _)| *e == event && f.contains(&from)).map(|(_, _, to)| *to)
}

/// The first of `events` (taken in [`Event`] priority order) with a row for `from`, and where it leads.
pub fn fire(from: State, events: &[Event]) -> Option<(Event, State)> {
    let mut sorted = events.to_vec();
    sorted.sort();
    sorted.into_iter().find_map(|e| next(from, e).map(|to| (e, to)))
}

/// The mission's states and transitions as a Markdown page: a Mermaid state diagram and the
/// table, both written from [`TABLE`] (`docs/mission_states.md` is this page; a test keeps it so).
pub fn document() -> String {
    let mut rows: Vec<(State, Event, State)> = Vec::new();
    for (from, e, to) in TABLE {
        for f in *from {
            rows.push((*f, *e, *to));
        }
    }
    let mut out = String::from(
        "# Mission states\n\n\
         Written by `cargo run --release -p mission_supervisor --example state_diagram > docs/mission_states.md`\n\
         from the transition table in `nodes/supervisor/src/machine.rs`; a unit test fails when this page and the table differ.\n\
         When several events hold at one step, the first in the event order below with a row for the state fires.\n\n\
         ```mermaid\nstateDiagram-v2\n    [*] --> IDLE\n",
    );
    for (f, e, t) in &rows {
        out.push_str(&format!("    {} --> {}: {}\n", f.name(), t.name(), e.name()));
    }
    out.push_str("```\n\nEvents, in priority order: ");
    out.push_str(&Event::ALL.iter().map(|e| format!("`{}`", e.name())).collect::<Vec<_>>().join(", "));
    out.push_str(".\n\n| from | event | to |\n|---|---|---|\n");
    for (from, e, to) in TABLE {
        out.push_str(&format!("| {} | {} | {} |\n", from.iter().map(|s| s.name()).collect::<Vec<_>>().join(", "), e.name(), to.name()));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_state_diagram_is_the_table() {
        let page = include_str!("../../../docs/mission_states.md");
        assert!(page == document(), "docs/mission_states.md differs from the table: regenerate it (cargo run --release -p mission_supervisor --example state_diagram > docs/mission_states.md)");
    }

    #[test]
    fn every_state_event_pair_has_at_most_one_row() {
        for s in State::ALL {
            for e in Event::ALL {
                let rows = TABLE.iter().filter(|(f, ev, _)| *ev == e && f.contains(&s)).count();
                assert!(rows <= 1, "{s:?} on {e:?}: {rows} rows");
            }
        }
    }

    #[test]
    fn every_state_is_reachable_from_idle_and_idle_from_every_state() {
        let reach = |from: State| {
            let mut seen = vec![from];
            let mut i = 0;
            while i < seen.len() {
                for e in Event::ALL {
                    if let Some(t) = next(seen[i], e) {
                        if !seen.contains(&t) {
                            seen.push(t);
                        }
                    }
                }
                i += 1;
            }
            seen
        };
        let from_idle = reach(S::Idle);
        for s in State::ALL {
            assert!(from_idle.contains(&s), "{s:?} unreachable");
            assert!(reach(s).contains(&S::Idle), "no way back to IDLE from {s:?}");
        }
    }

    #[test]
    fn only_flying_states_and_failsafe_command() {
        for s in State::ALL {
            assert_eq!(s.commands(), FLYING.contains(&s) || s == S::Failsafe, "{s:?}");
        }
    }

    #[test]
    fn alerts_take_priority_over_tracking_events() {
        assert_eq!(fire(S::Tracking, &[E::SmokeLost, E::LinkLost]), Some((E::LinkLost, S::Hold)));
        assert_eq!(fire(S::Tracking, &[E::SmokeSeen, E::PerceptionStale, E::OutsideGeofence]), Some((E::OutsideGeofence, S::Failsafe)));
        assert_eq!(fire(S::SmokeLost, &[E::LostTooLong, E::NotGuided]), Some((E::NotGuided, S::WaitForGuided)));
        assert_eq!(fire(S::Hold, &[E::AllClear, E::Abort]), Some((E::Abort, S::Done)));
        assert_eq!(fire(S::Tracking, &[E::SmokeSeen, E::Guided, E::AllClear]), None, "nothing new");
        assert_eq!(fire(S::Idle, &[E::Guided, E::SmokeSeen]), None, "idle waits for start");
    }

    #[test]
    fn phases_are_distinct() {
        let mut p: Vec<u8> = State::ALL.iter().map(|s| s.phase()).collect();
        p.sort();
        p.dedup();
        assert_eq!(p.len(), State::ALL.len());
    }
}
