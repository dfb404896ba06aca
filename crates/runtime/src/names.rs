//! Every topic and service of the plumetrack graph, with its QoS (DESIGN §2). Names are
//! relative to the node's namespace unless absolute. MAVROS names are relative too (`mavros/...`), as
//! MAVROS's are: `/mavros/state` in the root namespace, `/drone1/mavros/state` under `__ns:=/drone1`.
use crate::qos::{self, QosProfile};

/// A topic name with its message type and the QoS both ends use. A node's publisher or
/// subscription of another type is refused (`RosNode::publisher`, `RosNode::subscription`).
#[derive(Debug, Clone)]
pub struct Topic {
    pub name: &'static str,
    /// `pkg/msg/Name`.
    pub type_name: &'static str,
    pub qos: QosProfile,
}

const fn t(name: &'static str, type_name: &'static str, qos: QosProfile) -> Topic {
    Topic { name, type_name, qos }
}

/// A service name with its type (`pkg/srv/Name`); a server or client of another type is refused.
#[derive(Debug, Clone, Copy)]
pub struct Service {
    pub name: &'static str,
    pub type_name: &'static str,
}

const fn srv(name: &'static str, type_name: &'static str) -> Service {
    Service { name, type_name }
}

pub const CAMERA_IMAGE: Topic = t("camera/image_raw", "sensor_msgs/msg/Image", qos::SENSOR);
pub const CAMERA_INFO: Topic = t("camera/camera_info", "sensor_msgs/msg/CameraInfo", qos::SENSOR);
pub const SMOKE_DETECTIONS: Topic = t("smoke/detections", "vision_msgs/msg/Detection2DArray", qos::SENSOR);
pub const SMOKE_MASK: Topic = t("smoke/mask", "sensor_msgs/msg/Image", qos::SENSOR);
pub const SMOKE_SEGMENT: Topic = t("smoke/segment", "plume_msgs/msg/SmokeSegment", qos::SENSOR);
pub const SMOKE_FLOW: Topic = t("smoke/flow", "plume_msgs/msg/SmokeFlow", qos::RELIABLE);
pub const CONTROLLER_CMD_VEL: Topic = t("controller/cmd_vel", "geometry_msgs/msg/TwistStamped", qos::RELIABLE_LAST);
pub const CONTROLLER_ACTION: Topic = t("controller/action", "plume_msgs/msg/ControllerAction", qos::RELIABLE);
pub const SUPERVISOR_STATE: Topic = t("supervisor/state", "plume_msgs/msg/MissionState", qos::LATCHED);
pub const SIM_GROUND_TRUTH: Topic = t("sim/ground_truth", "plume_msgs/msg/SimGroundTruth", qos::RELIABLE);
pub const SIM_METRICS: Topic = t("sim/metrics", "plume_msgs/msg/TrackingMetrics", qos::RELIABLE);
/// The observer's top-down column density as a map (1 Hz, 64 kB): only the newest matters, and
/// volatile so that no writer history builds up while nobody listens.
pub const SIM_PLUME_MAP: Topic = t("sim/plume_map", "nav_msgs/msg/OccupancyGrid", qos::RELIABLE_LAST);

pub const MAVROS_SETPOINT_VELOCITY: Topic = t("mavros/setpoint_velocity/cmd_vel", "geometry_msgs/msg/TwistStamped", qos::SENSOR);
pub const MAVROS_SETPOINT_VELOCITY_UNSTAMPED: Topic = t("mavros/setpoint_velocity/cmd_vel_unstamped", "geometry_msgs/msg/Twist", qos::SENSOR);
pub const MAVROS_STATE: Topic = t("mavros/state", "mavros_msgs/msg/State", qos::LATCHED);
pub const MAVROS_EXTENDED_STATE: Topic = t("mavros/extended_state", "mavros_msgs/msg/ExtendedState", qos::LATCHED);
pub const MAVROS_LOCAL_POSE: Topic = t("mavros/local_position/pose", "geometry_msgs/msg/PoseStamped", qos::SENSOR);
pub const MAVROS_LOCAL_VELOCITY: Topic = t("mavros/local_position/velocity_local", "geometry_msgs/msg/TwistStamped", qos::SENSOR);
pub const MAVROS_GLOBAL: Topic = t("mavros/global_position/global", "sensor_msgs/msg/NavSatFix", qos::SENSOR);
pub const MAVROS_REL_ALT: Topic = t("mavros/global_position/rel_alt", "std_msgs/msg/Float64", qos::SENSOR);
pub const MAVROS_COMPASS_HDG: Topic = t("mavros/global_position/compass_hdg", "std_msgs/msg/Float64", qos::SENSOR);
pub const MAVROS_IMU: Topic = t("mavros/imu/data", "sensor_msgs/msg/Imu", qos::SENSOR);
pub const MAVROS_MOUNT_CONTROL: Topic = t("mavros/mount_control/command", "mavros_msgs/msg/MountControl", qos::RELIABLE);
pub const MAVROS_MOUNT_ORIENTATION: Topic = t("mavros/mount_control/orientation", "geometry_msgs/msg/QuaternionStamped", qos::SENSOR);
pub const MAVROS_BATTERY: Topic = t("mavros/battery", "sensor_msgs/msg/BatteryState", qos::SENSOR);
pub const MAVROS_STATUSTEXT_RECV: Topic = t("mavros/statustext/recv", "mavros_msgs/msg/StatusText", qos::RELIABLE);

pub const DIAGNOSTICS: Topic = t("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", qos::RELIABLE);
pub const CLOCK: Topic = t("/clock", "rosgraph_msgs/msg/Clock", qos::CLOCK);
pub const PARAMETER_EVENTS: Topic = t("/parameter_events", "rcl_interfaces/msg/ParameterEvent", qos::PARAMETER_EVENTS);
pub const ROSOUT: Topic = t("/rosout", "rcl_interfaces/msg/Log", qos::ROSOUT);

pub const SRV_MAVROS_SET_MODE: Service = srv("mavros/set_mode", "mavros_msgs/srv/SetMode");
pub const SRV_MAVROS_ARMING: Service = srv("mavros/cmd/arming", "mavros_msgs/srv/CommandBool");
pub const SRV_MAVROS_TAKEOFF: Service = srv("mavros/cmd/takeoff", "mavros_msgs/srv/CommandTOL");
pub const SRV_MAVROS_LAND: Service = srv("mavros/cmd/land", "mavros_msgs/srv/CommandTOL");
pub const SRV_MAVROS_COMMAND: Service = srv("mavros/cmd/command", "mavros_msgs/srv/CommandLong");
pub const SRV_SUPERVISOR_START: Service = srv("supervisor/start", "std_srvs/srv/Trigger");
pub const SRV_SUPERVISOR_ABORT: Service = srv("supervisor/abort", "std_srvs/srv/Trigger");
pub const SRV_CONTROLLER_SELECT: Service = srv("controller/select", "plume_msgs/srv/SelectController");

/// Every topic of the graph, by its constant's name: what `plume_graph` exports to the Python
/// ground station (its one source of names, types and QoS).
pub const TOPICS: [(&str, &Topic); 30] = [
    ("CAMERA_IMAGE", &CAMERA_IMAGE),
    ("CAMERA_INFO", &CAMERA_INFO),
    ("SMOKE_DETECTIONS", &SMOKE_DETECTIONS),
    ("SMOKE_MASK", &SMOKE_MASK),
    ("SMOKE_SEGMENT", &SMOKE_SEGMENT),
    ("SMOKE_FLOW", &SMOKE_FLOW),
    ("CONTROLLER_CMD_VEL", &CONTROLLER_CMD_VEL),
    ("CONTROLLER_ACTION", &CONTROLLER_ACTION),
    ("SUPERVISOR_STATE", &SUPERVISOR_STATE),
    ("SIM_GROUND_TRUTH", &SIM_GROUND_TRUTH),
    ("SIM_METRICS", &SIM_METRICS),
    ("SIM_PLUME_MAP", &SIM_PLUME_MAP),
    ("MAVROS_SETPOINT_VELOCITY", &MAVROS_SETPOINT_VELOCITY),
    ("MAVROS_SETPOINT_VELOCITY_UNSTAMPED", &MAVROS_SETPOINT_VELOCITY_UNSTAMPED),
    ("MAVROS_STATE", &MAVROS_STATE),
    ("MAVROS_EXTENDED_STATE", &MAVROS_EXTENDED_STATE),
    ("MAVROS_LOCAL_POSE", &MAVROS_LOCAL_POSE),
    ("MAVROS_LOCAL_VELOCITY", &MAVROS_LOCAL_VELOCITY),
    ("MAVROS_GLOBAL", &MAVROS_GLOBAL),
    ("MAVROS_REL_ALT", &MAVROS_REL_ALT),
    ("MAVROS_COMPASS_HDG", &MAVROS_COMPASS_HDG),
    ("MAVROS_IMU", &MAVROS_IMU),
    ("MAVROS_MOUNT_CONTROL", &MAVROS_MOUNT_CONTROL),
    ("MAVROS_MOUNT_ORIENTATION", &MAVROS_MOUNT_ORIENTATION),
    ("MAVROS_BATTERY", &MAVROS_BATTERY),
    ("MAVROS_STATUSTEXT_RECV", &MAVROS_STATUSTEXT_RECV),
    ("DIAGNOSTICS", &DIAGNOSTICS),
    ("CLOCK", &CLOCK),
    ("PARAMETER_EVENTS", &PARAMETER_EVENTS),
    ("ROSOUT", &ROSOUT),
];

/// Every service of the graph, by its constant's name.
pub const SERVICES: [(&str, &Service); 8] = [
    ("SRV_MAVROS_SET_MODE", &SRV_MAVROS_SET_MODE),
    ("SRV_MAVROS_ARMING", &SRV_MAVROS_ARMING),
    ("SRV_MAVROS_TAKEOFF", &SRV_MAVROS_TAKEOFF),
    ("SRV_MAVROS_LAND", &SRV_MAVROS_LAND),
    ("SRV_MAVROS_COMMAND", &SRV_MAVROS_COMMAND),
    ("SRV_SUPERVISOR_START", &SRV_SUPERVISOR_START),
    ("SRV_SUPERVISOR_ABORT", &SRV_SUPERVISOR_ABORT),
    ("SRV_CONTROLLER_SELECT", &SRV_CONTROLLER_SELECT),
];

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
    fn every_topic_and_service_has_a_type_of_the_interfaces_crate() {
        let types = plume_interfaces::registered_types();
        for (id, t) in TOPICS {
            assert!(types.contains(&t.type_name), "{id}: {} is not a type of plume_interfaces", t.type_name);
        }
        for (id, s) in SERVICES {
            for half in ["_Request", "_Response"] {
                assert!(types.contains(&format!("{}{half}", s.type_name).as_str()), "{id}: {}{half}", s.type_name);
            }
        }
        let mut ids: Vec<&str> = TOPICS.iter().map(|(id, _)| *id).chain(SERVICES.iter().map(|(id, _)| *id)).collect();
        let n = ids.len();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), n, "ids are unique");
    }

    #[test]
    fn expansion() {
        assert_eq!(expand("chatter", "/", "talker"), "/chatter");
        assert_eq!(expand("chatter", "/drone1", "talker"), "/drone1/chatter");
        assert_eq!(expand("/diagnostics", "/drone1", "talker"), "/diagnostics");
        assert_eq!(expand("~/get_parameters", "/drone1", "talker"), "/drone1/talker/get_parameters");
        assert_eq!(expand("~", "/", "talker"), "/talker");
        // MAVROS's names: under /mavros by default, under the drone's namespace with __ns
        assert_eq!(expand(MAVROS_STATE.name, "/", "mavlink_bridge"), "/mavros/state");
        assert_eq!(expand(SRV_MAVROS_SET_MODE.name, "/drone1", "mavlink_bridge"), "/drone1/mavros/set_mode");
        assert_eq!(expand(DIAGNOSTICS.name, "/drone1", "mavlink_bridge"), "/diagnostics");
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
