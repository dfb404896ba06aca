//! ROS 2 message and service types for plumetrack.
//!
//! Every type mirrors its `.msg`/`.srv` file under `interfaces/ros/` field for field, in the
//! same order, so that its CDR (XCDR1, little endian) bytes are those rclpy/rclcpp send on
//! Fast DDS or Cyclone DDS. Byte arrays are `serde_bytes`. A type knows its ROS name
//! ([`RosMessage::TYPE_NAME`]), its DDS name ([`dds_type_name`]) and its full definition text
//! ([`RosMessage::full_definition`]) for MCAP `ros2msg` schemas.
//!
//! Standard packages covered (subsets): builtin_interfaces, std_msgs, sensor_msgs,
//! geometry_msgs, vision_msgs (4.x), mavros_msgs, nav_msgs, diagnostic_msgs, rosgraph_msgs, std_srvs,
//! rcl_interfaces. Our own: [`plume_msgs`].

use serde::{de::DeserializeOwned, Serialize};

pub use ros2_client::Message;

pub mod definitions;
mod fixed_array;
mod registry;

pub mod builtin_interfaces;
pub mod diagnostic_msgs;
pub mod geometry_msgs;
pub mod image;
pub mod mavros_msgs;
pub mod nav_msgs;
pub mod plume_msgs;
pub mod rcl_interfaces;
pub mod rosgraph_msgs;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod std_srvs;
pub mod vision_msgs;

pub use registry::{cdr_from_json, cdr_reencode, json_from_cdr, registered_types, sample_json, RegistryError};

/// A ROS 2 message type.
pub trait RosMessage: ros2_client::Message + Clone + std::fmt::Debug + Send + 'static {
    /// `package/msg/Name` (or `package/srv/Name_Request` / `_Response` for service halves).
    const TYPE_NAME: &'static str;

    /// Package name (`std_msgs`).
    fn package() -> &'static str {
        Self::TYPE_NAME.split('/').next().unwrap_or_default()
    }

    /// Bare type name (`Header`, `Trigger_Request`).
    fn name() -> &'static str {
        Self::TYPE_NAME.rsplit('/').next().unwrap_or_default()
    }

    /// The definition with its dependencies, as MCAP `ros2msg` schemas carry it.
    fn full_definition() -> String {
        definitions::full_definition(Self::TYPE_NAME).unwrap_or_else(|e| unreachable!("definitions are checked by tests: {e}"))
    }
}

/// A ROS 2 service type.
pub trait RosService: Send + 'static {
    type Request: RosMessage;
    type Response: RosMessage;
    /// `package/srv/Name`.
    const TYPE_NAME: &'static str;

    fn package() -> &'static str {
        Self::TYPE_NAME.split('/').next().unwrap_or_default()
    }
    fn name() -> &'static str {
        Self::TYPE_NAME.rsplit('/').next().unwrap_or_default()
    }
}

/// The DDS type name ROS 2 uses on the wire: `std_msgs/msg/Header` → `std_msgs::msg::dds_::Header_`.
pub fn dds_type_name(type_name: &str) -> String {
    let mut parts = type_name.splitn(3, '/');
    let (pkg, kind, name) = (parts.next().unwrap_or_default(), parts.next().unwrap_or_default(), parts.next().unwrap_or_default());
    format!("{pkg}::{kind}::dds_::{name}_")
}

/// Serialises to CDR payload bytes (little endian, XCDR1), without the 4-byte encapsulation header.
pub fn to_cdr<T: Serialize>(value: &T) -> Result<Vec<u8>, cdr_encoding::Error> {
    cdr_encoding::to_vec::<T, byteorder::LittleEndian>(value)
}

/// Deserialises CDR payload bytes (little endian, XCDR1, no encapsulation header).
pub fn from_cdr<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, cdr_encoding::Error> {
    cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(bytes).map(|(v, _)| v)
}

macro_rules! ros_message {
    ($($t:ty => $name:expr),* $(,)?) => {
        $(
            impl $crate::RosMessage for $t { const TYPE_NAME: &'static str = $name; }
            impl ros2_client::Message for $t {}
        )*
    };
}
pub(crate) use ros_message;

macro_rules! ros_service {
    ($($t:ident($req:ty, $resp:ty) => $name:literal),* $(,)?) => {
        $(
            #[doc = concat!("The service `", $name, "`.")]
            #[derive(Debug, Clone, Copy)]
            pub struct $t;
            impl $crate::RosService for $t {
                type Request = $req;
                type Response = $resp;
                const TYPE_NAME: &'static str = $name;
            }
            $crate::ros_message!($req => concat!($name, "_Request"), $resp => concat!($name, "_Response"));
        )*
    };
}
pub(crate) use ros_service;
