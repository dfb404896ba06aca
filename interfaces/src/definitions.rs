//! The `.msg`/`.srv` texts shipped with this crate, and the MCAP `ros2msg` form of a
//! type's definition (the type's own text followed by each dependency, as rosbag2 writes it).

use std::collections::{BTreeSet, VecDeque};

include!(concat!(env!("OUT_DIR"), "/definitions.rs"));

/// Errors from looking up or parsing a definition.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DefinitionError {
    #[error("no definition for type {0:?} (expected `pkg/msg/Name`)")]
    Unknown(String),
    #[error("{type_name}: line {line}: {reason}")]
    Parse { type_name: String, line: usize, reason: String },
}

/// Primitive field types of the ROS 2 interface language.
pub const PRIMITIVES: &[&str] =
    &["bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"];

/// One field of a message definition (constants are not fields).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Element type: a primitive, or a message as `pkg/msg/Name`.
    pub base_type: String,
    /// `None`: a single value; `Some(Array::..)`: a sequence or a fixed array.
    pub array: Option<Array>,
    /// Upper bound of a bounded string (`string<=N`).
    pub string_bound: Option<usize>,
    pub name: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Array {
    Unbounded,
    Bounded(usize),
    Fixed(usize),
}

/// The raw text of a message (`pkg/msg/Name`) or service (`pkg/srv/Name`).
pub fn lookup(type_name: &str) -> Option<&'static str> {
    DEFINITIONS.iter().find(|(n, _)| *n == type_name).map(|(_, t)| *t)
}

/// The text of a message, or of one half of a service: `pkg/srv/Name_Request` /
/// `pkg/srv/Name_Response` give the part before / after the `---` line.
pub fn message_text(type_name: &str) -> Result<String, DefinitionError> {
    let unknown = || DefinitionError::Unknown(type_name.to_owned());
    for (suffix, response) in [("_Request", false), ("_Response", true)] {
        if let Some(srv) = type_name.strip_suffix(suffix).filter(|s| s.contains("/srv/")) {
            let text = lookup(srv).ok_or_else(unknown)?;
            let (req, resp) = match text.strip_prefix("---\n") {
                Some(r) => ("", r),
                None => text.split_once("\n---\n").unwrap_or((text, "")),
            };
            let part = if response { resp } else { req }.trim_end();
            return Ok(if part.is_empty() { String::new() } else { format!("{part}\n") });
        }
    }
    lookup(type_name).map(str::to_owned).ok_or_else(unknown)
}

/// Parses the fields of a message text belonging to package `pkg`.
pub fn parse_fields(type_name: &str, text: &str) -> Result<Vec<Field>, DefinitionError> {
    let pkg = type_name.split('/').next().unwrap_or_default();
    let mut fields = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let err = |reason: &str| DefinitionError::Parse { type_name: type_name.to_owned(), line: i + 1, reason: reason.to_owned() };
        let mut tokens = line.split_whitespace();
        let ty = tokens.next().ok_or_else(|| err("empty line"))?;
        let rest: Vec<&str> = tokens.collect();
        if rest.is_empty() {
            return Err(err("a field needs a type and a name"));
        }
        if rest.iter().any(|t| t.contains('=')) {
            continue; // a constant
        }
        let (elem, array) = match ty.find('[') {
            Some(open) => {
                let inner = ty[open + 1..].strip_suffix(']').ok_or_else(|| err("unclosed '['"))?;
                let array = if inner.is_empty() {
                    Array::Unbounded
                } else if let Some(n) = inner.strip_prefix("<=") {
                    Array::Bounded(n.parse().map_err(|_| err("bad array bound"))?)
                } else {
                    Array::Fixed(inner.parse().map_err(|_| err("bad array size"))?)
                };
                (&ty[..open], Some(array))
            }
            None => (ty, None),
        };
        let (elem, string_bound) = match elem.split_once("<=") {
            Some((s, n)) => (s, Some(n.parse().map_err(|_| err("bad string bound"))?)),
            None => (elem, None),
        };
        let base_type = if PRIMITIVES.contains(&elem) {
            elem.to_owned()
        } else if elem == "Header" {
            "std_msgs/msg/Header".to_owned()
        } else if let Some((p, n)) = elem.split_once('/') {
            format!("{p}/msg/{n}")
        } else {
            format!("{pkg}/msg/{elem}")
        };
        fields.push(Field { base_type, array, string_bound, name: rest[0].to_owned() });
    }
    Ok(fields)
}

/// The definition in the form MCAP `ros2msg` schemas (and rosbag2) use: the type's own
/// text, then for every message it depends on (transitively, each once, in order of
/// first use) a separator line of 80 `=`, a line `MSG: pkg/Name`, and its text.
pub fn full_definition(type_name: &str) -> Result<String, DefinitionError> {
    let mut out = message_text(type_name)?.trim_end().to_owned();
    out.push('\n');
    let mut seen = BTreeSet::new();
    let mut queue: VecDeque<String> = VecDeque::new();
    let mut order = Vec::new();
    queue.push_back(type_name.to_owned());
    while let Some(t) = queue.pop_front() {
        let text = message_text(&t)?;
        for f in parse_fields(&t, &text)? {
            if !PRIMITIVES.contains(&f.base_type.as_str()) && seen.insert(f.base_type.clone()) {
                order.push(f.base_type.clone());
                queue.push_back(f.base_type);
            }
        }
    }
    for dep in order {
        let text = message_text(&dep)?;
        out.push_str(&"=".repeat(80));
        out.push_str("\nMSG: ");
        out.push_str(&dep.replacen("/msg/", "/", 1));
        out.push('\n');
        out.push_str(text.trim_end());
        out.push('\n');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_definition_parses_and_resolves() {
        for (name, _) in DEFINITIONS {
            if name.contains("/srv/") {
                for half in ["_Request", "_Response"] {
                    full_definition(&format!("{name}{half}")).unwrap();
                }
            } else {
                full_definition(name).unwrap();
            }
        }
    }

    #[test]
    fn fields_of_camera_info() {
        let f = parse_fields("sensor_msgs/msg/CameraInfo", lookup("sensor_msgs/msg/CameraInfo").unwrap()).unwrap();
        assert_eq!(f[0].base_type, "std_msgs/msg/Header");
        assert_eq!(f[4].name, "d");
        assert_eq!(f[4].array, Some(Array::Unbounded));
        assert_eq!(f[5].array, Some(Array::Fixed(9)));
        assert_eq!(f.last().unwrap().base_type, "sensor_msgs/msg/RegionOfInterest");
    }

    #[test]
    fn constants_and_defaults_are_not_fields_or_are_parsed() {
        let f = parse_fields("diagnostic_msgs/msg/DiagnosticStatus", lookup("diagnostic_msgs/msg/DiagnosticStatus").unwrap()).unwrap();
        let names: Vec<_> = f.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["level", "name", "message", "hardware_id", "values"]);
        let q = parse_fields("geometry_msgs/msg/Quaternion", lookup("geometry_msgs/msg/Quaternion").unwrap()).unwrap();
        assert_eq!(q.len(), 4);
        let d = parse_fields("rcl_interfaces/msg/ParameterDescriptor", lookup("rcl_interfaces/msg/ParameterDescriptor").unwrap()).unwrap();
        assert_eq!(d[6].array, Some(Array::Bounded(1)));
    }

    #[test]
    fn full_definition_lists_each_dependency_once() {
        let d = full_definition("sensor_msgs/msg/Image").unwrap();
        assert!(d.starts_with("std_msgs/Header header\n"));
        assert_eq!(d.matches("MSG: std_msgs/Header").count(), 1);
        assert_eq!(d.matches("MSG: builtin_interfaces/Time").count(), 1);
        let sep = "=".repeat(80);
        assert_eq!(d.matches(&sep).count(), 2);
    }

    #[test]
    fn service_halves() {
        assert_eq!(message_text("std_srvs/srv/Trigger_Request").unwrap(), "");
        assert_eq!(message_text("std_srvs/srv/Trigger_Response").unwrap(), "bool success\nstring message\n");
        assert!(message_text("mavros_msgs/srv/CommandBool_Request").unwrap().starts_with("bool value"));
    }

    #[test]
    fn unknown_and_malformed() {
        assert_eq!(full_definition("nope/msg/X"), Err(DefinitionError::Unknown("nope/msg/X".into())));
        let e = parse_fields("a/msg/B", "uint8[x y\n").unwrap_err();
        assert!(matches!(e, DefinitionError::Parse { line: 1, .. }), "{e}");
    }
}
