//! Parameters: values, ROS 2 parameter files, and a typed per-node struct.
//!
//! A node describes its parameters as a `serde` struct (`#[serde(deny_unknown_fields)]`,
//! defaults from `Default`) plus a list of [`ParamSpec`]s (description, range, read-only).
//! Nested structs become dotted names (`pid.kp`), as nested YAML keys do in ROS 2.
//! Values come from, lowest precedence first: the struct's defaults, each `--params-file`
//! in order, then `-p`. Each value is checked for its type and range, then the whole struct
//! by [`NodeParams::validate`]; the first problem stops the node with a [`ParamError`]
//! naming where the value came from, the key and what was expected.

use std::{collections::BTreeMap, fmt, path::Path};

use plume_interfaces::rcl_interfaces::{self as rcl, parameter_type as pt};
use serde::{de::DeserializeOwned, Serialize};
use serde_json::Value;

/// The standard parameter every ROS 2 node has; owned by the runtime, not the node's struct.
pub const USE_SIM_TIME: &str = "use_sim_time";

/// A ROS 2 parameter value.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    ByteArray(Vec<u8>),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamValue::String(s) => write!(f, "{s:?}"),
            other => write!(f, "{}", other.to_json()),
        }
    }
}

impl ParamValue {
    /// The rcl_interfaces/ParameterType of this value.
    pub fn type_id(&self) -> u8 {
        match self {
            ParamValue::Bool(_) => pt::BOOL,
            ParamValue::Integer(_) => pt::INTEGER,
            ParamValue::Double(_) => pt::DOUBLE,
            ParamValue::String(_) => pt::STRING,
            ParamValue::ByteArray(_) => pt::BYTE_ARRAY,
            ParamValue::BoolArray(_) => pt::BOOL_ARRAY,
            ParamValue::IntegerArray(_) => pt::INTEGER_ARRAY,
            ParamValue::DoubleArray(_) => pt::DOUBLE_ARRAY,
            ParamValue::StringArray(_) => pt::STRING_ARRAY,
        }
    }

    pub fn type_name(type_id: u8) -> &'static str {
        match type_id {
            pt::BOOL => "bool",
            pt::INTEGER => "integer",
            pt::DOUBLE => "double",
            pt::STRING => "string",
            pt::BYTE_ARRAY => "byte array",
            pt::BOOL_ARRAY => "bool array",
            pt::INTEGER_ARRAY => "integer array",
            pt::DOUBLE_ARRAY => "double array",
            pt::STRING_ARRAY => "string array",
            _ => "not set",
        }
    }

    /// A value written on the command line (`-p name:=VALUE`), typed as YAML.
    pub fn parse_cli(raw: &str) -> Result<ParamValue, String> {
        let y: serde_yaml::Value = serde_yaml::from_str(raw).map_err(|e| format!("not a YAML value: {e}"))?;
        match y {
            serde_yaml::Value::Null => Ok(ParamValue::String(raw.to_owned())),
            y => ParamValue::from_yaml(&y),
        }
    }

    /// Converts a YAML scalar or homogeneous list.
    pub fn from_yaml(y: &serde_yaml::Value) -> Result<ParamValue, String> {
        use serde_yaml::Value as Y;
        Ok(match y {
            Y::Bool(b) => ParamValue::Bool(*b),
            Y::Number(n) if n.is_i64() => ParamValue::Integer(n.as_i64().unwrap_or_default()),
            Y::Number(n) => ParamValue::Double(n.as_f64().ok_or("number out of range")?),
            Y::String(s) => ParamValue::String(s.clone()),
            Y::Sequence(items) => {
                let vals: Vec<ParamValue> = items.iter().map(ParamValue::from_yaml).collect::<Result<_, _>>()?;
                ParamValue::array_from(vals)?
            }
            Y::Null => return Err("empty value".into()),
            Y::Mapping(_) => return Err("a mapping is not a parameter value".into()),
            Y::Tagged(t) => return ParamValue::from_yaml(&t.value),
        })
    }

    fn array_from(vals: Vec<ParamValue>) -> Result<ParamValue, String> {
        if vals.iter().all(|v| matches!(v, ParamValue::Bool(_))) {
            return Ok(ParamValue::BoolArray(vals.into_iter().filter_map(|v| if let ParamValue::Bool(b) = v { Some(b) } else { None }).collect()));
        }
        if vals.iter().all(|v| matches!(v, ParamValue::Integer(_))) {
            return Ok(ParamValue::IntegerArray(vals.into_iter().filter_map(|v| if let ParamValue::Integer(i) = v { Some(i) } else { None }).collect()));
        }
        if vals.iter().all(|v| matches!(v, ParamValue::Integer(_) | ParamValue::Double(_))) {
            return Ok(ParamValue::DoubleArray(vals.into_iter().filter_map(|v| v.as_f64()).collect()));
        }
        if vals.iter().all(|v| matches!(v, ParamValue::String(_))) {
            return Ok(ParamValue::StringArray(vals.into_iter().filter_map(|v| if let ParamValue::String(s) = v { Some(s) } else { None }).collect()));
        }
        Err("a list must hold values of one type (bools, integers, doubles or strings)".into())
    }

    fn is_empty_array(&self) -> bool {
        match self {
            ParamValue::ByteArray(a) => a.is_empty(),
            ParamValue::BoolArray(a) => a.is_empty(),
            ParamValue::IntegerArray(a) => a.is_empty(),
            ParamValue::DoubleArray(a) => a.is_empty(),
            ParamValue::StringArray(a) => a.is_empty(),
            _ => false,
        }
    }

    fn as_f64(&self) -> Option<f64> {
        match self {
            ParamValue::Integer(i) => Some(*i as f64),
            ParamValue::Double(d) => Some(*d),
            _ => None,
        }
    }

    pub fn to_json(&self) -> Value {
        match self {
            ParamValue::Bool(b) => Value::from(*b),
            ParamValue::Integer(i) => Value::from(*i),
            ParamValue::Double(d) => serde_json::Number::from_f64(*d).map_or(Value::Null, Value::Number),
            ParamValue::String(s) => Value::from(s.clone()),
            ParamValue::ByteArray(b) => Value::from(b.clone()),
            ParamValue::BoolArray(b) => Value::from(b.clone()),
            ParamValue::IntegerArray(i) => Value::from(i.clone()),
            ParamValue::DoubleArray(d) => Value::from(d.clone()),
            ParamValue::StringArray(s) => Value::from(s.clone()),
        }
    }

    /// The value a struct field serialised to, given the field's declared type.
    fn from_json_as(v: &Value, type_id: u8) -> Option<ParamValue> {
        Some(match type_id {
            pt::BOOL => ParamValue::Bool(v.as_bool()?),
            pt::INTEGER => ParamValue::Integer(v.as_i64()?),
            pt::DOUBLE => ParamValue::Double(v.as_f64()?),
            pt::STRING => ParamValue::String(v.as_str()?.to_owned()),
            pt::BOOL_ARRAY => ParamValue::BoolArray(v.as_array()?.iter().map(Value::as_bool).collect::<Option<_>>()?),
            pt::INTEGER_ARRAY => ParamValue::IntegerArray(v.as_array()?.iter().map(Value::as_i64).collect::<Option<_>>()?),
            pt::DOUBLE_ARRAY => ParamValue::DoubleArray(v.as_array()?.iter().map(Value::as_f64).collect::<Option<_>>()?),
            pt::STRING_ARRAY => ParamValue::StringArray(v.as_array()?.iter().map(|s| s.as_str().map(str::to_owned)).collect::<Option<_>>()?),
            _ => return None,
        })
    }

    /// The type a struct field's default value declares.
    fn declared_type(v: &Value) -> Option<u8> {
        Some(match v {
            Value::Bool(_) => pt::BOOL,
            Value::Number(n) if n.is_f64() => pt::DOUBLE,
            Value::Number(_) => pt::INTEGER,
            Value::String(_) => pt::STRING,
            Value::Array(a) => match a.first() {
                Some(Value::Bool(_)) => pt::BOOL_ARRAY,
                Some(Value::Number(n)) if n.is_f64() => pt::DOUBLE_ARRAY,
                Some(Value::Number(_)) => pt::INTEGER_ARRAY,
                _ => pt::STRING_ARRAY,
            },
            _ => return None,
        })
    }

    /// Converts to `type_id`, allowing the one coercion ROS users expect: an integer where a
    /// double is declared (`rate_hz: 10`).
    fn coerce(self, type_id: u8) -> Result<ParamValue, ParamValue> {
        match (self, type_id) {
            (v, t) if v.type_id() == t => Ok(v),
            (ParamValue::Integer(i), pt::DOUBLE) => Ok(ParamValue::Double(i as f64)),
            (ParamValue::IntegerArray(a), pt::DOUBLE_ARRAY) => Ok(ParamValue::DoubleArray(a.into_iter().map(|i| i as f64).collect())),
            // An empty YAML list has no element type of its own: it takes the declared one.
            (v, t) if v.is_empty_array() => ParamValue::from_json_as(&Value::Array(vec![]), t).ok_or(v),
            (v, _) => Err(v),
        }
    }

    pub fn to_msg(&self) -> rcl::ParameterValue {
        let mut m = rcl::ParameterValue { type_: self.type_id(), ..Default::default() };
        match self.clone() {
            ParamValue::Bool(b) => m.bool_value = b,
            ParamValue::Integer(i) => m.integer_value = i,
            ParamValue::Double(d) => m.double_value = d,
            ParamValue::String(s) => m.string_value = s,
            ParamValue::ByteArray(b) => m.byte_array_value = b,
            ParamValue::BoolArray(b) => m.bool_array_value = b,
            ParamValue::IntegerArray(i) => m.integer_array_value = i,
            ParamValue::DoubleArray(d) => m.double_array_value = d,
            ParamValue::StringArray(s) => m.string_array_value = s,
        }
        m
    }

    /// `None` for PARAMETER_NOT_SET (which, in a set request, means "delete").
    pub fn from_msg(m: &rcl::ParameterValue) -> Result<Option<ParamValue>, String> {
        Ok(Some(match m.type_ {
            pt::NOT_SET => return Ok(None),
            pt::BOOL => ParamValue::Bool(m.bool_value),
            pt::INTEGER => ParamValue::Integer(m.integer_value),
            pt::DOUBLE => ParamValue::Double(m.double_value),
            pt::STRING => ParamValue::String(m.string_value.clone()),
            pt::BYTE_ARRAY => ParamValue::ByteArray(m.byte_array_value.clone()),
            pt::BOOL_ARRAY => ParamValue::BoolArray(m.bool_array_value.clone()),
            pt::INTEGER_ARRAY => ParamValue::IntegerArray(m.integer_array_value.clone()),
            pt::DOUBLE_ARRAY => ParamValue::DoubleArray(m.double_array_value.clone()),
            pt::STRING_ARRAY => ParamValue::StringArray(m.string_array_value.clone()),
            t => return Err(format!("unknown parameter type {t}")),
        }))
    }
}

/// Allowed values of a numeric parameter (inclusive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    Integer { from: i64, to: i64 },
    Double { from: f64, to: f64 },
}

/// What a node says about one of its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpec {
    pub name: &'static str,
    pub description: &'static str,
    pub range: Option<Range>,
    /// Read-only parameters are set at start-up only (files and `-p`), never by a set request.
    pub read_only: bool,
    /// A limit that can be lowered at run time and raised back, never above the value it had at
    /// start-up: the start-up value (the vehicle's parameter file) is the hard limit. The range
    /// served and checked after start-up ends there.
    pub capped_at_startup: bool,
    /// The array type of a parameter whose default is an empty list (which has no element type
    /// of its own); see [`ParamSpec::double_array`].
    pub empty_array_type: Option<u8>,
}

impl ParamSpec {
    pub const fn new(name: &'static str, description: &'static str) -> ParamSpec {
        ParamSpec { name, description, range: None, read_only: false, capped_at_startup: false, empty_array_type: None }
    }
    pub const fn double_range(mut self, from: f64, to: f64) -> ParamSpec {
        self.range = Some(Range::Double { from, to });
        self
    }
    pub const fn integer_range(mut self, from: i64, to: i64) -> ParamSpec {
        self.range = Some(Range::Integer { from, to });
        self
    }
    pub const fn read_only(mut self) -> ParamSpec {
        self.read_only = true;
        self
    }
    /// See [`ParamSpec::capped_at_startup`]; for a double with a range.
    pub const fn capped_at_startup(mut self) -> ParamSpec {
        self.capped_at_startup = true;
        self
    }
    /// Declares a list of doubles whose default is empty (`sine_x: []`), so that it is served
    /// as `double_array` and accepts doubles.
    pub const fn double_array(mut self) -> ParamSpec {
        self.empty_array_type = Some(pt::DOUBLE_ARRAY);
        self
    }

    fn check(&self, v: &ParamValue) -> Result<(), String> {
        match (self.range, v) {
            (Some(Range::Double { from, to }), ParamValue::Double(d)) if !(from..=to).contains(d) => {
                Err(format!("expected a double in [{from}, {to}], got {d}"))
            }
            (Some(Range::Integer { from, to }), ParamValue::Integer(i)) if !(from..=to).contains(i) => {
                Err(format!("expected an integer in [{from}, {to}], got {i}"))
            }
            _ => Ok(()),
        }
    }
}

/// A node's typed parameters.
pub trait NodeParams: Serialize + DeserializeOwned + Default + Clone + Send + Sync + 'static {
    /// Descriptions, ranges and read-only flags, by dotted name. Parameters without a spec
    /// are still served, without description or range.
    fn specs() -> Vec<ParamSpec> {
        Vec::new()
    }
    /// Checks across fields (ranges are checked already). `Err((key, what was expected))`.
    fn validate(&self) -> Result<(), (String, String)> {
        Ok(())
    }
}

/// A parameter problem: where the value came from, which key, and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{origin}: parameter '{key}': {reason}")]
pub struct ParamError {
    /// A file path, `-p` (command line) or `set_parameters`.
    pub origin: String,
    pub key: String,
    pub reason: String,
}

/// A parameter file that cannot be read or is not ROS 2 parameter YAML.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {reason}")]
pub struct FileError {
    pub path: String,
    pub reason: String,
}

/// Parameter entries of a file that apply to the node with fully qualified name `node_fqn`,
/// flattened to dotted names, in file order. Node keys follow rcl: a key not starting with
/// `/` gets one (`talker` means `/talker`); `*` matches one name token and `**` any number;
/// nested keys before `ros__parameters` are namespace levels (`drone1: {talker: ...}`).
pub fn load_params_file(path: &Path, node_fqn: &str) -> Result<Vec<(String, ParamValue)>, FileError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| FileError { path: shown.clone(), reason: format!("cannot read: {e}") })?;
    parse_params_yaml(&shown, &text, node_fqn)
}

/// [`load_params_file`] on text already read; `origin` names it in errors.
pub fn parse_params_yaml(origin: &str, text: &str, node_fqn: &str) -> Result<Vec<(String, ParamValue)>, FileError> {
    let err = |reason: String| FileError { path: origin.to_owned(), reason };
    let doc: serde_yaml::Value = serde_yaml::from_str(text).map_err(|e| err(format!("not valid YAML: {e}")))?;
    let top = match doc {
        serde_yaml::Value::Mapping(m) => m,
        serde_yaml::Value::Null => return Ok(vec![]),
        _ => return Err(err("expected a mapping of node names to 'ros__parameters'".into())),
    };
    let mut out = Vec::new();
    collect_nodes(origin, &top, String::new(), node_fqn, &mut out)?;
    Ok(out)
}

fn collect_nodes(origin: &str, m: &serde_yaml::Mapping, prefix: String, fqn: &str, out: &mut Vec<(String, ParamValue)>) -> Result<(), FileError> {
    for (k, v) in m {
        let key = k.as_str().ok_or_else(|| FileError { path: origin.into(), reason: format!("node key {k:?} is not a string") })?;
        let map = v.as_mapping().ok_or_else(|| FileError {
            path: origin.into(),
            reason: format!("key '{prefix}{key}': expected 'ros__parameters:' or a nested node name under it"),
        })?;
        if key == "ros__parameters" {
            let pattern = if prefix.starts_with('/') { prefix.trim_end_matches('/').to_owned() } else { format!("/{}", prefix.trim_end_matches('/')) };
            if node_matches(&pattern, fqn) {
                flatten(origin, &format!("{pattern}.ros__parameters"), map, "", out)?;
            }
            continue;
        }
        collect_nodes(origin, map, format!("{prefix}{}/", key.trim_end_matches('/')), fqn, out)?;
    }
    Ok(())
}

fn flatten(origin: &str, node_key: &str, m: &serde_yaml::Mapping, prefix: &str, out: &mut Vec<(String, ParamValue)>) -> Result<(), FileError> {
    for (k, v) in m {
        let key = match k {
            serde_yaml::Value::String(s) => s.clone(),
            serde_yaml::Value::Number(n) => n.to_string(),
            serde_yaml::Value::Bool(b) => b.to_string(),
            other => return Err(FileError { path: origin.into(), reason: format!("{node_key}: key {other:?} is not a name") }),
        };
        let name = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
        match v {
            serde_yaml::Value::Mapping(sub) => flatten(origin, node_key, sub, &name, out)?,
            v => {
                let pv = ParamValue::from_yaml(v)
                    .map_err(|reason| FileError { path: origin.into(), reason: format!("parameter '{name}' (under {node_key}): {reason}") })?;
                out.push((name, pv));
            }
        }
    }
    Ok(())
}

/// rcl-style node name matching with `*` (one token) and `**` (any tokens, including none).
pub fn node_matches(pattern: &str, fqn: &str) -> bool {
    fn go(p: &[&str], n: &[&str]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => go(&p[1..], n) || (!n.is_empty() && go(p, &n[1..])),
            (Some(&"*"), Some(_)) => go(&p[1..], &n[1..]),
            (Some(a), Some(b)) if a == b => go(&p[1..], &n[1..]),
            _ => false,
        }
    }
    let p: Vec<&str> = pattern.split('/').filter(|s| !s.is_empty()).collect();
    let n: Vec<&str> = fqn.split('/').filter(|s| !s.is_empty()).collect();
    go(&p, &n)
}

/// The parameters of a node: flat values by dotted name (with their declared types), the
/// typed struct built from them, and the specs.
#[derive(Debug, Clone)]
pub struct ParamSet<P: NodeParams> {
    values: BTreeMap<String, ParamValue>,
    typed: P,
    specs: Vec<ParamSpec>,
}

fn flatten_json(prefix: &str, v: &Value, out: &mut BTreeMap<String, Value>) {
    match v {
        Value::Object(m) => {
            for (k, v) in m {
                let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten_json(&name, v, out);
            }
        }
        v => {
            out.insert(prefix.to_owned(), v.clone());
        }
    }
}

fn unflatten(values: &BTreeMap<String, ParamValue>) -> Value {
    let mut root = serde_json::Map::new();
    for (name, v) in values {
        let mut node = &mut root;
        let mut parts = name.split('.').peekable();
        while let Some(part) = parts.next() {
            if parts.peek().is_none() {
                node.insert(part.to_owned(), v.to_json());
            } else {
                node = node.entry(part.to_owned()).or_insert_with(|| Value::Object(Default::default())).as_object_mut().expect("parameter names form a tree");
            }
        }
    }
    Value::Object(root)
}

impl<P: NodeParams> ParamSet<P> {
    /// The defaults of `P`.
    pub fn defaults() -> ParamSet<P> {
        let typed = P::default();
        let json = serde_json::to_value(&typed).expect("parameter structs serialise to JSON");
        let mut flat = BTreeMap::new();
        flatten_json("", &json, &mut flat);
        let mut specs = P::specs();
        let mut values: BTreeMap<String, ParamValue> = flat
            .into_iter()
            .filter_map(|(k, v)| {
                let declared = specs.iter().find(|s| s.name == k).and_then(|s| s.empty_array_type);
                let t = match (&v, declared) {
                    (Value::Array(a), Some(t)) if a.is_empty() => t,
                    _ => ParamValue::declared_type(&v)?,
                };
                Some((k, ParamValue::from_json_as(&v, t)?))
            })
            .collect();
        values.insert(USE_SIM_TIME.to_owned(), ParamValue::Bool(false));
        specs.push(ParamSpec::new(USE_SIM_TIME, "take time from /clock (rosgraph_msgs/Clock) instead of the system clock").read_only());
        ParamSet { values, typed, specs }
    }

    /// Defaults, then `layers` in order: (origin, values). Each value is checked for type and
    /// range as it is applied; the struct and [`NodeParams::validate`] see the final values
    /// only, and a problem there is blamed on the layer that last set the offending key.
    pub fn resolve<'a, I>(layers: I) -> Result<ParamSet<P>, ParamError>
    where
        I: IntoIterator<Item = (&'a str, Vec<(String, ParamValue)>)>,
    {
        let mut set = ParamSet::defaults();
        let mut set_by: Vec<(String, &str)> = Vec::new();
        for (origin, values) in layers {
            for (name, v) in values {
                set.apply_one(origin, &name, v, true)?;
                set_by.push((name, origin));
            }
        }
        set.rebuild("defaults", "").map_err(|mut e| {
            // the layer that last set the key, or a key under it (a check of a whole section)
            let section = format!("{}.", e.key);
            if let Some((_, origin)) = set_by.iter().rev().find(|(name, _)| *name == e.key || name.starts_with(&section)) {
                e.origin = (*origin).to_owned();
            }
            e
        })?;
        set.cap_at_startup_values();
        Ok(set)
    }

    /// Ends the range of each [`ParamSpec::capped_at_startup`] parameter at its start-up value.
    fn cap_at_startup_values(&mut self) {
        for spec in self.specs.iter_mut().filter(|s| s.capped_at_startup) {
            match (spec.range, self.values.get(spec.name)) {
                (Some(Range::Double { from, .. }), Some(ParamValue::Double(v))) => spec.range = Some(Range::Double { from, to: *v }),
                _ => panic!("{}: capped_at_startup needs a double with a range", spec.name),
            }
        }
    }

    fn apply_one(&mut self, origin: &str, name: &str, v: ParamValue, at_startup: bool) -> Result<(), ParamError> {
        let err = |reason: String| ParamError { origin: origin.to_owned(), key: name.to_owned(), reason };
        let current = self.values.get(name).ok_or_else(|| err("no such parameter on this node".into()))?;
        let t = current.type_id();
        let v = v.coerce(t).map_err(|v| err(format!("expected {}, got {} {v}", ParamValue::type_name(t), ParamValue::type_name(v.type_id()))))?;
        if let Some(spec) = self.specs.iter().find(|s| s.name == name) {
            if spec.read_only && !at_startup {
                return Err(err("read-only; set it in a parameter file or with -p at start-up".into()));
            }
            spec.check(&v).map_err(err)?;
        }
        self.values.insert(name.to_owned(), v);
        Ok(())
    }

    fn rebuild(&mut self, origin: &str, name: &str) -> Result<(), ParamError> {
        let mut node_values = self.values.clone();
        node_values.remove(USE_SIM_TIME);
        let json = unflatten(&node_values);
        let typed: P = serde_path_to_error::deserialize(json).map_err(|e| ParamError {
            origin: origin.to_owned(),
            key: if e.path().to_string() == "." { name.to_owned() } else { e.path().to_string() },
            reason: e.inner().to_string(),
        })?;
        typed.validate().map_err(|(key, reason)| ParamError { origin: origin.to_owned(), key, reason })?;
        self.typed = typed;
        Ok(())
    }

    /// The standard `use_sim_time` parameter, which the runtime owns for every node.
    pub fn use_sim_time(&self) -> bool {
        matches!(self.values.get(USE_SIM_TIME), Some(ParamValue::Bool(true)))
    }

    pub fn typed(&self) -> &P {
        &self.typed
    }
    pub fn values(&self) -> &BTreeMap<String, ParamValue> {
        &self.values
    }
    pub fn get(&self, name: &str) -> Option<&ParamValue> {
        self.values.get(name)
    }
    pub fn spec(&self, name: &str) -> Option<&ParamSpec> {
        self.specs.iter().find(|s| s.name == name)
    }

    /// Sets several values together: all are applied or none (the atomic form); on failure
    /// the set is unchanged.
    pub fn set_all(&mut self, origin: &str, values: &[(String, ParamValue)]) -> Result<(), ParamError> {
        let mut next = self.clone();
        for (name, v) in values {
            next.apply_one(origin, name, v.clone(), false)?;
        }
        if let Some((name, _)) = values.first() {
            next.rebuild(origin, name)?;
        }
        *self = next;
        Ok(())
    }

    /// A one-line summary, `name=value` sorted by name.
    pub fn summary(&self) -> String {
        self.values.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ")
    }

    pub fn descriptor(&self, name: &str) -> Option<rcl::ParameterDescriptor> {
        let v = self.values.get(name)?;
        let mut d = rcl::ParameterDescriptor { name: name.to_owned(), type_: v.type_id(), ..Default::default() };
        if let Some(spec) = self.spec(name) {
            d.description = spec.description.to_owned();
            d.read_only = spec.read_only;
            if spec.capped_at_startup {
                d.additional_constraints = "live up to its start-up value, never above (the start-up value is the hard limit)".into();
            }
            match spec.range {
                Some(Range::Double { from, to }) => d.floating_point_range.push(rcl::FloatingPointRange { from_value: from, to_value: to, step: 0.0 }),
                Some(Range::Integer { from, to }) => d.integer_range.push(rcl::IntegerRange { from_value: from, to_value: to, step: 0 }),
                None => {}
            }
        }
        Some(d)
    }
}

#[cfg(test)]
mod tests {
    use serde::Deserialize;

    use super::*;

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Pid {
        kp: f64,
        ki: f64,
    }
    impl Default for Pid {
        fn default() -> Self {
            Pid { kp: 3.0, ki: 0.0 }
        }
    }

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct P {
        rate_hz: f64,
        count: i64,
        name: String,
        enabled: bool,
        gains: Vec<f64>,
        pid: Pid,
    }
    impl Default for P {
        fn default() -> Self {
            P { rate_hz: 10.0, count: 1, name: "a".into(), enabled: false, gains: vec![1.0], pid: Pid::default() }
        }
    }
    impl NodeParams for P {
        fn specs() -> Vec<ParamSpec> {
            vec![
                ParamSpec::new("rate_hz", "publish rate").double_range(0.1, 100.0),
                ParamSpec::new("count", "how many").integer_range(0, 5),
                ParamSpec::new("name", "label").read_only(),
            ]
        }
        fn validate(&self) -> Result<(), (String, String)> {
            if self.pid.ki > self.pid.kp {
                return Err(("pid.ki".into(), format!("must not exceed pid.kp ({})", self.pid.kp)));
            }
            Ok(())
        }
    }

    const FILE: &str = r#"
/**:
  ros__parameters:
    count: 2
talker:
  ros__parameters:
    rate_hz: 5
/drone1/talker:
  ros__parameters:
    name: "exact"
    pid:
      kp: 4.5
drone1:
  talker:
    ros__parameters:
      enabled: true
/drone1/*:
  ros__parameters:
    gains: [1, 2.5]
/other/talker:
  ros__parameters:
    count: 4
"#;

    #[test]
    fn file_matching_exact_namespace_wildcards_and_nesting() {
        let got = parse_params_yaml("x.yaml", FILE, "/drone1/talker").unwrap();
        let names: Vec<_> = got.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["count", "name", "pid.kp", "enabled", "gains"]);
        let root = parse_params_yaml("x.yaml", FILE, "/talker").unwrap();
        assert_eq!(root, [("count".to_owned(), ParamValue::Integer(2)), ("rate_hz".to_owned(), ParamValue::Integer(5))]);
        assert!(node_matches("/**", "/a/b/c"));
        assert!(node_matches("/**/talker", "/talker"));
        assert!(node_matches("/**/talker", "/a/b/talker"));
        assert!(!node_matches("/*/talker", "/talker"));
        assert!(!node_matches("/talker", "/drone1/talker"));
    }

    #[test]
    fn precedence_defaults_files_then_cli() {
        let f1 = parse_params_yaml("a.yaml", FILE, "/drone1/talker").unwrap();
        let f2 = vec![("count".to_owned(), ParamValue::Integer(3))];
        let cli = vec![("count".to_owned(), ParamValue::Integer(4)), ("rate_hz".to_owned(), ParamValue::Integer(20))];
        let s = ParamSet::<P>::resolve([("a.yaml", f1), ("b.yaml", f2), ("-p", cli)]).unwrap();
        let t = s.typed();
        assert_eq!((t.count, t.rate_hz, t.name.as_str(), t.enabled, t.pid.kp), (4, 20.0, "exact", true, 4.5));
        assert_eq!(t.gains, [1.0, 2.5]);
        assert_eq!(t.pid.ki, 0.0);
    }

    #[test]
    fn errors_name_origin_key_and_expectation() {
        let e = ParamSet::<P>::resolve([("x.yaml", vec![("rate_hz".into(), ParamValue::Double(500.0))])]).unwrap_err();
        assert_eq!(e.to_string(), "x.yaml: parameter 'rate_hz': expected a double in [0.1, 100], got 500");
        let e = ParamSet::<P>::resolve([("x.yaml", vec![("rate_hz".into(), ParamValue::String("fast".into()))])]).unwrap_err();
        assert_eq!(e.to_string(), "x.yaml: parameter 'rate_hz': expected double, got string \"fast\"");
        let e = ParamSet::<P>::resolve([("-p", vec![("bogus".into(), ParamValue::Integer(1))])]).unwrap_err();
        assert_eq!(e.to_string(), "-p: parameter 'bogus': no such parameter on this node");
        let e = ParamSet::<P>::resolve([("y.yaml", vec![("pid.ki".into(), ParamValue::Double(9.0))])]).unwrap_err();
        assert_eq!(e.to_string(), "y.yaml: parameter 'pid.ki': must not exceed pid.kp (3)");
        let order = vec![("pid.ki".into(), ParamValue::Double(5.0)), ("pid.kp".into(), ParamValue::Double(10.0))];
        let s = ParamSet::<P>::resolve([("z.yaml", order)]).expect("checked on the final values, not in between");
        assert_eq!((s.typed().pid.ki, s.typed().pid.kp), (5.0, 10.0));
        let e = ParamSet::<P>::resolve([("y.yaml", vec![("count".into(), ParamValue::Integer(9))])]).unwrap_err();
        assert_eq!(e.to_string(), "y.yaml: parameter 'count': expected an integer in [0, 5], got 9");
    }

    #[test]
    fn an_empty_list_takes_the_declared_array_type() {
        let values = parse_params_yaml("e.yaml", "/**:\n  ros__parameters:\n    gains: []\n", "/t").unwrap();
        let s = ParamSet::<P>::resolve([("e.yaml", values)]).unwrap();
        assert!(s.typed().gains.is_empty());
        assert_eq!(s.get("gains"), Some(&ParamValue::DoubleArray(vec![])));
        let e = ParamSet::<P>::resolve([("e.yaml", vec![("rate_hz".into(), ParamValue::BoolArray(vec![]))])]).unwrap_err();
        assert_eq!(e.reason, "expected double, got bool array []");
    }

    #[test]
    fn malformed_files_name_the_file() {
        let e = parse_params_yaml("bad.yaml", "talker:\n  ros__parameters:\n    x: [1\n", "/talker").unwrap_err();
        assert!(e.to_string().starts_with("bad.yaml: not valid YAML: "), "{e}");
        let e = parse_params_yaml("bad.yaml", "talker: 3\n", "/talker").unwrap_err();
        assert_eq!(e.to_string(), "bad.yaml: key 'talker': expected 'ros__parameters:' or a nested node name under it");
        let e = parse_params_yaml("bad.yaml", "talker:\n  ros__parameters:\n    x: [1, a]\n", "/talker").unwrap_err();
        assert_eq!(
            e.to_string(),
            "bad.yaml: parameter 'x' (under /talker.ros__parameters): a list must hold values of one type (bools, integers, doubles or strings)"
        );
        let e = parse_params_yaml("bad.yaml", "- 1\n", "/talker").unwrap_err();
        assert_eq!(e.to_string(), "bad.yaml: expected a mapping of node names to 'ros__parameters'");
        assert!(load_params_file(Path::new("/nonexistent/p.yaml"), "/t").unwrap_err().to_string().starts_with("/nonexistent/p.yaml: cannot read"));
    }

    #[test]
    fn set_all_is_atomic_and_checks_read_only() {
        let mut s = ParamSet::<P>::defaults();
        let e = s.set_all("set_parameters", &[("count".into(), ParamValue::Integer(2)), ("rate_hz".into(), ParamValue::Double(0.0))]).unwrap_err();
        assert_eq!(e.key, "rate_hz");
        assert_eq!(s.typed().count, 1, "nothing applied");
        let e = s.set_all("set_parameters", &[("name".into(), ParamValue::String("b".into()))]).unwrap_err();
        assert!(e.reason.starts_with("read-only"), "{e}");
        s.set_all("set_parameters", &[("count".into(), ParamValue::Integer(2))]).unwrap();
        assert_eq!(s.typed().count, 2);
    }

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Limits {
        max_mps: f64,
    }
    impl Default for Limits {
        fn default() -> Self {
            Limits { max_mps: 2.5 }
        }
    }
    impl NodeParams for Limits {
        fn specs() -> Vec<ParamSpec> {
            vec![ParamSpec::new("max_mps", "speed limit").double_range(0.0, 20.0).capped_at_startup()]
        }
    }

    #[test]
    fn a_capped_limit_goes_down_and_back_up_to_its_start_up_value_only() {
        let mut s = ParamSet::<Limits>::resolve([("f.yaml", vec![("max_mps".to_owned(), ParamValue::Double(4.0))])]).unwrap();
        assert_eq!(s.typed().max_mps, 4.0, "at start-up the declared range applies");
        let d = s.descriptor("max_mps").unwrap();
        assert_eq!(d.floating_point_range[0].to_value, 4.0, "served: up to the start-up value");
        assert!(d.additional_constraints.starts_with("live up to its start-up value"), "{d:?}");
        s.set_all("set_parameters", &[("max_mps".into(), ParamValue::Double(1.0))]).unwrap();
        s.set_all("set_parameters", &[("max_mps".into(), ParamValue::Double(4.0))]).unwrap();
        let e = s.set_all("set_parameters", &[("max_mps".into(), ParamValue::Double(4.5))]).unwrap_err();
        assert_eq!(e.to_string(), "set_parameters: parameter 'max_mps': expected a double in [0, 4], got 4.5");
        assert_eq!(s.typed().max_mps, 4.0);
        let e = ParamSet::<Limits>::resolve([("-p", vec![("max_mps".to_owned(), ParamValue::Double(25.0))])]).unwrap_err();
        assert!(e.reason.contains("[0, 20]"), "{e}");
    }

    #[test]
    fn msg_round_trip_and_descriptors() {
        for v in [
            ParamValue::Bool(true),
            ParamValue::Integer(-3),
            ParamValue::Double(2.5),
            ParamValue::String("x".into()),
            ParamValue::ByteArray(vec![1, 2]),
            ParamValue::BoolArray(vec![true]),
            ParamValue::IntegerArray(vec![4]),
            ParamValue::DoubleArray(vec![0.5]),
            ParamValue::StringArray(vec!["q".into()]),
        ] {
            assert_eq!(ParamValue::from_msg(&v.to_msg()).unwrap(), Some(v));
        }
        assert_eq!(ParamValue::from_msg(&rcl::ParameterValue::default()).unwrap(), None);
        let s = ParamSet::<P>::defaults();
        let d = s.descriptor("rate_hz").unwrap();
        assert_eq!(d.type_, pt::DOUBLE);
        assert_eq!(d.floating_point_range[0].to_value, 100.0);
        assert!(s.descriptor("name").unwrap().read_only);
        assert_eq!(s.descriptor("pid.kp").unwrap().type_, pt::DOUBLE);
        assert_eq!(s.summary(), "count=1 enabled=false gains=[1.0] name=\"a\" pid.ki=0.0 pid.kp=3.0 rate_hz=10.0 use_sim_time=false");
        let sim = ParamSet::<P>::resolve([("-p", vec![(USE_SIM_TIME.to_owned(), ParamValue::Bool(true))])]).unwrap();
        assert!(sim.use_sim_time());
    }

    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Lists {
        terms: Vec<f64>,
        names: Vec<String>,
    }
    impl NodeParams for Lists {
        fn specs() -> Vec<ParamSpec> {
            vec![ParamSpec::new("terms", "doubles, empty by default").double_array()]
        }
    }

    #[test]
    fn empty_default_list_takes_its_declared_type() {
        let s = ParamSet::<Lists>::defaults();
        assert_eq!(s.descriptor("terms").unwrap().type_, pt::DOUBLE_ARRAY);
        assert_eq!(s.descriptor("names").unwrap().type_, pt::STRING_ARRAY);
        let s = ParamSet::<Lists>::resolve([("f.yaml", vec![("terms".to_owned(), ParamValue::DoubleArray(vec![1.35, 0.01, 0.0]))])]).unwrap();
        assert_eq!(s.typed().terms, [1.35, 0.01, 0.0]);
        let e = ParamSet::<Lists>::resolve([("f.yaml", vec![("terms".to_owned(), ParamValue::StringArray(vec!["x".into()]))])]).unwrap_err();
        assert_eq!(e.to_string(), "f.yaml: parameter 'terms': expected double array, got string array [\"x\"]");
    }
}
