//! Every topic and service of the plumetrack graph, with its QoS (DESIGN §2). Names are
//! relative to the node's namespace unless absolute; MAVROS names sit under `/mavros`.
use crate::qos::{self, QosProfile};

/// A topic name with the QoS both ends use.
#[derive(Debug, Clone)]
pub struct Topic {
    pub name: &'static str,
    pub qos: QosProfile,
}

const fn t(name: &'static str, qos: QosProfile) -> Topic {
    Topic { name, qos }
}

pub const CAMERA_IMAGE: Topic = t("camera/image_raw", qos::SENSOR);
pub const CAMERA_INFO: Topic = t("camera/camera_info", qos::SENSOR);
pub const SMOKE_DETECTIONS: Topic = t("smoke/detections", qos::SENSOR);
pub const SMOKE_MASK: Topic = t("smoke/mask", qos::SENSOR);
pub const SMOKE_SEGMENT: Topic = t("smoke/segment", qos::SENSOR);
pub const SMOKE_FLOW: Topic = t("smoke/flow", qos::RELIABLE);
pub const CONTROLLER_CMD_VEL: Topic = t("controller/cmd_vel", qos::RELIABLE_LAST);
pub const CONTROLLER_ACTION: Topic = t("controller/action", qos::RELIABLE);
pub const SUPERVISOR_STATE: Topic = t("supervisor/state", qos::LATCHED);
pub const SIM_GROUND_TRUTH: Topic = t("sim/ground_truth", qos::RELIABLE);
pub const SIM_METRICS: Topic = t("sim/metrics", qos::RELIABLE);

pub const MAVROS_SETPOINT_VELOCITY: Topic = t("/mavros/setpoint_velocity/cmd_vel", qos::SENSOR);
pub const MAVROS_SETPOINT_VELOCITY_UNSTAMPED: Topic = t("/mavros/setpoint_velocity/cmd_vel_unstamped", qos::SENSOR);
pub const MAVROS_STATE: Topic = t("/mavros/state", qos::LATCHED);
pub const MAVROS_EXTENDED_STATE: Topic = t("/mavros/extended_state", qos::LATCHED);
pub const MAVROS_LOCAL_POSE: Topic = t("/mavros/local_position/pose", qos::SENSOR);
pub const MAVROS_LOCAL_VELOCITY: Topic = t("/mavros/local_position/velocity_local", qos::SENSOR);
pub const MAVROS_GLOBAL: Topic = t("/mavros/global_position/global", qos::SENSOR);
pub const MAVROS_REL_ALT: Topic = t("/mavros/global_position/rel_alt", qos::SENSOR);
pub const MAVROS_COMPASS_HDG: Topic = t("/mavros/global_position/compass_hdg", qos::SENSOR);
pub const MAVROS_IMU: Topic = t("/mavros/imu/data", qos::SENSOR);
pub const MAVROS_MOUNT_CONTROL: Topic = t("/mavros/mount_control/command", qos::RELIABLE);
pub const MAVROS_MOUNT_ORIENTATION: Topic = t("/mavros/mount_control/orientation", qos::SENSOR);
pub const MAVROS_BATTERY: Topic = t("/mavros/battery", qos::SENSOR);
pub const MAVROS_STATUSTEXT_RECV: Topic = t("/mavros/statustext/recv", qos::RELIABLE);

pub const DIAGNOSTICS: Topic = t("/diagnostics", qos::RELIABLE);
pub const CLOCK: Topic = t("/clock", qos::CLOCK);
pub const PARAMETER_EVENTS: Topic = t("/parameter_events", qos::PARAMETER_EVENTS);
pub const ROSOUT: Topic = t("/rosout", qos::ROSOUT);

pub const SRV_MAVROS_SET_MODE: &str = "/mavros/set_mode";
pub const SRV_MAVROS_ARMING: &str = "/mavros/cmd/arming";
pub const SRV_MAVROS_TAKEOFF: &str = "/mavros/cmd/takeoff";
pub const SRV_MAVROS_LAND: &str = "/mavros/cmd/land";
pub const SRV_MAVROS_COMMAND: &str = "/mavros/cmd/command";
pub const SRV_SUPERVISOR_START: &str = "supervisor/start";
pub const SRV_SUPERVISOR_ABORT: &str = "supervisor/abort";
pub const SRV_CONTROLLER_SELECT: &str = "controller/select";

/// The parameter services every node serves, under `~/` (the node's own name).
pub const PARAMETER_SERVICES: [&str; 6] =
    ["describe_parameters", "get_parameter_types", "get_parameters", "list_parameters", "set_parameters", "set_parameters_atomically"];

/// Expands `name` for the node `node_name` in `namespace` (rcl rules): `/abs` stays, `~` and
/// `~/x` are the node's private names, anything else is relative to the namespace.
pub fn expand(name: &str, namespace: &str, node_name: &str) -> String {
    let ns = namespace.trim_end_matches('/');
    if name.starts_with('/') {
        name.to_owned()
    } else if name == "~" {
        format!("{ns}/{node_name}")
    } else if let Some(rest) = name.strip_prefix("~/") {
        format!("{ns}/{node_name}/{rest}")
    } else {
        format!("{ns}/{name}")
    }
}

/// Resolves a topic or service name: expand it, then apply the first remap rule whose
/// (expanded) left side equals it; the rule's right side is expanded too.
pub fn resolve(name: &str, namespace: &str, node_name: &str, remaps: &[(String, String)]) -> String {
    let full = expand(name, namespace, node_name);
    remaps.iter().find(|(from, _)| expand(from, namespace, node_name) == full).map_or(full, |(_, to)| expand(to, namespace, node_name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expansion() {
        assert_eq!(expand("chatter", "/", "talker"), "/chatter");
        assert_eq!(expand("chatter", "/drone1", "talker"), "/drone1/chatter");
        assert_eq!(expand("/diagnostics", "/drone1", "talker"), "/diagnostics");
        assert_eq!(expand("~/get_parameters", "/drone1", "talker"), "/drone1/talker/get_parameters");
        assert_eq!(expand("~", "/", "talker"), "/talker");
    }

    #[test]
    fn remapping() {
        let r = vec![("chatter".to_owned(), "talk".to_owned()), ("/mavros/state".to_owned(), "/fcu/state".to_owned())];
        assert_eq!(resolve("chatter", "/d", "n", &r), "/d/talk");
        assert_eq!(resolve("/d/chatter", "/d", "n", &r), "/d/talk");
        assert_eq!(resolve("/mavros/state", "/d", "n", &r), "/fcu/state");
        assert_eq!(resolve("other", "/d", "n", &r), "/d/other");
    }
}
