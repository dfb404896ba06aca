//! Every type of this crate by name: JSON ↔ CDR conversion and definition-driven sample
//! values. The CDR tests (Rust round trips, byte-exact comparison with Cyclone DDS) and the
//! `plume_cdr` tool are built on it.

use serde_json::{json, Value};

use crate::{
    builtin_interfaces as bi, definitions, diagnostic_msgs as dm, from_cdr, geometry_msgs as gm, mavros_msgs as mm, nav_msgs as nm, plume_msgs as pm,
    rcl_interfaces as rcl, rosgraph_msgs as rg, sensor_msgs as sm, std_msgs as st, std_srvs as ss, to_cdr, vision_msgs as vm, RosMessage,
};

#[derive(Debug, thiserror::Error)]
pub enum RegistryError {
    #[error("unknown type {0:?}")]
    Unknown(String),
    #[error("value does not fit {type_name}: {source}")]
    Json { type_name: String, source: serde_json::Error },
    #[error("CDR: {0}")]
    Cdr(#[from] cdr_encoding::Error),
    #[error(transparent)]
    Definition(#[from] definitions::DefinitionError),
}

macro_rules! registry {
    ($($t:ty),* $(,)?) => {
        /// Names (`pkg/msg/Name`, `pkg/srv/Name_Request`, ...) of every type in this crate.
        pub fn registered_types() -> Vec<&'static str> {
            vec![$(<$t as RosMessage>::TYPE_NAME),*]
        }

        /// Converts a JSON value (field names as in the `.msg` file) to CDR payload bytes.
        pub fn cdr_from_json(type_name: &str, value: &Value) -> Result<Vec<u8>, RegistryError> {
            $(
                if type_name == <$t as RosMessage>::TYPE_NAME {
                    let v: $t = serde_json::from_value(value.clone())
                        .map_err(|source| RegistryError::Json { type_name: type_name.to_owned(), source })?;
                    return Ok(to_cdr(&v)?);
                }
            )*
            Err(RegistryError::Unknown(type_name.to_owned()))
        }

        /// Decodes CDR payload bytes to JSON.
        pub fn json_from_cdr(type_name: &str, bytes: &[u8]) -> Result<Value, RegistryError> {
            $(
                if type_name == <$t as RosMessage>::TYPE_NAME {
                    let v: $t = from_cdr(bytes)?;
                    return serde_json::to_value(v)
                        .map_err(|source| RegistryError::Json { type_name: type_name.to_owned(), source });
                }
            )*
            Err(RegistryError::Unknown(type_name.to_owned()))
        }

        /// Decodes CDR payload bytes as `type_name` and encodes the value again: what a node
        /// that received them would send on.
        pub fn cdr_reencode(type_name: &str, bytes: &[u8]) -> Result<Vec<u8>, RegistryError> {
            $(
                if type_name == <$t as RosMessage>::TYPE_NAME {
                    let v: $t = from_cdr(bytes)?;
                    return Ok(to_cdr(&v)?);
                }
            )*
            Err(RegistryError::Unknown(type_name.to_owned()))
        }
    };
}

registry!(
    bi::Time,
    bi::Duration,
    st::Header,
    st::String,
    st::Float64,
    gm::Vector3,
    gm::Point,
    gm::Quaternion,
    gm::Pose,
    gm::PoseStamped,
    gm::PoseWithCovariance,
    gm::Twist,
    gm::TwistStamped,
    gm::QuaternionStamped,
    sm::Image,
    sm::RegionOfInterest,
    sm::CameraInfo,
    sm::NavSatStatus,
    sm::NavSatFix,
    sm::Imu,
    sm::BatteryState,
    vm::Point2D,
    vm::Pose2D,
    vm::BoundingBox2D,
    vm::ObjectHypothesis,
    vm::ObjectHypothesisWithPose,
    vm::Detection2D,
    vm::Detection2DArray,
    mm::State,
    mm::ExtendedState,
    mm::StatusText,
    mm::MountControl,
    mm::SetModeRequest,
    mm::SetModeResponse,
    mm::CommandBoolRequest,
    mm::CommandBoolResponse,
    mm::CommandTOLRequest,
    mm::CommandTOLResponse,
    mm::CommandLongRequest,
    mm::CommandLongResponse,
    dm::KeyValue,
    dm::DiagnosticStatus,
    dm::DiagnosticArray,
    nm::MapMetaData,
    nm::OccupancyGrid,
    rg::Clock,
    ss::TriggerRequest,
    ss::TriggerResponse,
    rcl::Log,
    rcl::ParameterValue,
    rcl::Parameter,
    rcl::FloatingPointRange,
    rcl::IntegerRange,
    rcl::ParameterDescriptor,
    rcl::SetParametersResult,
    rcl::ListParametersResult,
    rcl::ParameterEvent,
    rcl::GetParametersRequest,
    rcl::GetParametersResponse,
    rcl::SetParametersRequest,
    rcl::SetParametersResponse,
    rcl::SetParametersAtomicallyRequest,
    rcl::SetParametersAtomicallyResponse,
    rcl::ListParametersRequest,
    rcl::ListParametersResponse,
    rcl::DescribeParametersRequest,
    rcl::DescribeParametersResponse,
    rcl::GetParameterTypesRequest,
    rcl::GetParameterTypesResponse,
    pm::SmokeSegment,
    pm::SmokeFlow,
    pm::ControllerAction,
    pm::MissionState,
    pm::TrackingMetrics,
    pm::SimGroundTruth,
    pm::SelectControllerRequest,
    pm::SelectControllerResponse,
);

/// A deterministic value of `type_name` built from its definition, with every field set to
/// something other than its default: integers of each width (negative where signed), floats
/// exact in f32, strings of varying length (so alignment padding is exercised), two elements
/// in each unbounded sequence and one in each bounded one. `seed` varies the values.
pub fn sample_json(type_name: &str, seed: u64) -> Result<Value, RegistryError> {
    let mut counter = seed;
    sample_message(type_name, &mut counter)
}

fn sample_message(type_name: &str, k: &mut u64) -> Result<Value, RegistryError> {
    let text = definitions::message_text(type_name)?;
    let fields = definitions::parse_fields(type_name, &text)?;
    let mut obj = serde_json::Map::new();
    if fields.is_empty() {
        obj.insert("structure_needs_at_least_one_member".into(), json!(0));
    }
    for f in fields {
        let v = match f.array {
            None => sample_scalar(&f.base_type, k)?,
            Some(a) => {
                let n = match a {
                    definitions::Array::Unbounded => 2,
                    definitions::Array::Bounded(b) => b.min(1),
                    definitions::Array::Fixed(n) => n,
                };
                Value::Array((0..n).map(|_| sample_scalar(&f.base_type, k)).collect::<Result<_, _>>()?)
            }
        };
        obj.insert(f.name, v);
    }
    Ok(Value::Object(obj))
}

fn sample_scalar(base: &str, k: &mut u64) -> Result<Value, RegistryError> {
    *k += 1;
    let n = *k;
    Ok(match base {
        "bool" => json!(n % 2 == 1),
        "byte" | "char" | "uint8" => json!(n % 200 + 1),
        "int8" => json!(-((n % 100) as i64) - 1),
        "uint16" => json!(n * 257 % 60_000 + 1),
        "int16" => json!(-((n * 131 % 30_000) as i64) - 1),
        "uint32" => json!(n * 65_537 % 4_000_000_000 + 1),
        "int32" => json!(-((n * 7_919 % 2_000_000_000) as i64) - 1),
        "uint64" => json!(n * 4_294_967_311 + 1),
        "int64" => json!(-((n * 4_294_967_311) as i64) - 1),
        "float32" | "float64" => json!(n as f64 * 0.25 + 0.125),
        "string" | "wstring" => json!("s".repeat((n % 7) as usize) + &n.to_string()),
        msg => sample_message(msg, k)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_type_round_trips_through_cdr() {
        for t in registered_types() {
            for seed in [0, 1000] {
                let v = sample_json(t, seed).unwrap();
                let bytes = cdr_from_json(t, &v).unwrap_or_else(|e| panic!("{t}: {e}"));
                let back = json_from_cdr(t, &bytes).unwrap_or_else(|e| panic!("{t}: {e}"));
                assert_eq!(back, v, "{t}");
            }
        }
    }

    #[test]
    fn every_definition_has_a_rust_type() {
        let types = registered_types();
        for (name, _) in definitions::DEFINITIONS {
            if name.contains("/srv/") {
                assert!(types.contains(&format!("{name}_Request").as_str()), "{name}");
                assert!(types.contains(&format!("{name}_Response").as_str()), "{name}");
            } else if *name != "rcl_interfaces/msg/ParameterType" {
                assert!(types.contains(name), "{name} has no Rust type");
            }
        }
    }

    #[test]
    fn wrong_json_names_the_type() {
        let e = cdr_from_json("std_msgs/msg/Header", &json!({"stamp": 3})).unwrap_err();
        assert!(e.to_string().contains("std_msgs/msg/Header"), "{e}");
        assert!(matches!(cdr_from_json("x/msg/Y", &json!({})), Err(RegistryError::Unknown(_))));
    }

    #[test]
    fn header_bytes_by_hand() {
        let v = json!({"stamp": {"sec": 1, "nanosec": 2}, "frame_id": "map"});
        let b = cdr_from_json("std_msgs/msg/Header", &v).unwrap();
        assert_eq!(b, [1, 0, 0, 0, 2, 0, 0, 0, 4, 0, 0, 0, b'm', b'a', b'p', 0]);
    }

    #[test]
    fn float64_is_aligned_to_eight_as_in_xcdr1() {
        let v = json!({"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "a"},
                       "twist": {"linear": {"x": 1.0, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}});
        let b = cdr_from_json("geometry_msgs/msg/TwistStamped", &v).unwrap();
        // 8 bytes stamp, 4 length + 2 ("a\0"), pad to 16, then 6 doubles
        assert_eq!(b.len(), 16 + 48);
        assert_eq!(&b[16..24], &1.0f64.to_le_bytes());
    }
}
