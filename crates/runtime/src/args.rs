//! The ROS 2 command line: `--ros-args ... [--]`, as rcl parses it.
//!
//! Supported inside `--ros-args`: `-r/--remap [node:]from:=to` (including `__node:=`/`__name:=`
//! and `__ns:=`), `-p/--param [node:]name:=value` (value typed as YAML), `--params-file FILE`
//! (repeatable), `--log-level [logger:=]LEVEL`, `-e/--enclave NAME`,
//! `--enable-/--disable-rosout-logs`, `--enable-/--disable-stdout-logs`. Anything else inside
//! `--ros-args` is an error; arguments outside it are left to the application.

use std::path::PathBuf;

use crate::params::ParamValue;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ArgsError {
    #[error("unknown ROS argument {0:?} (see --ros-args usage: -r, -p, --params-file, --log-level, -e)")]
    Unknown(String),
    #[error("ROS argument {0} needs a value")]
    MissingValue(String),
    #[error("bad {flag} value {value:?}: {reason}")]
    Bad { flag: String, value: String, reason: String },
}

/// Log severities, as `--log-level` names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    Debug,
    Info,
    Warn,
    Error,
    Fatal,
}

impl LogLevel {
    pub fn parse(s: &str) -> Option<LogLevel> {
        Some(match s.to_ascii_lowercase().as_str() {
            "debug" => LogLevel::Debug,
            "info" => LogLevel::Info,
            "warn" | "warning" => LogLevel::Warn,
            "error" => LogLevel::Error,
            "fatal" => LogLevel::Fatal,
            _ => return None,
        })
    }
    pub fn to_log_filter(self) -> log::LevelFilter {
        match self {
            LogLevel::Debug => log::LevelFilter::Debug,
            LogLevel::Info => log::LevelFilter::Info,
            LogLevel::Warn => log::LevelFilter::Warn,
            LogLevel::Error | LogLevel::Fatal => log::LevelFilter::Error,
        }
    }
}

/// `[node:]from:=to`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

/// `[node:]name:=value` from `-p`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamOverride {
    pub node: Option<String>,
    pub name: String,
    pub value: ParamValue,
}

/// Everything the command line said, ROS part parsed, the rest kept for the application.
#[derive(Debug, Clone, PartialEq)]
pub struct RosArgs {
    pub remaps: Vec<Remap>,
    pub params: Vec<ParamOverride>,
    pub params_files: Vec<PathBuf>,
    /// `(logger, level)`; `None` logger sets the default level.
    pub log_levels: Vec<(Option<String>, LogLevel)>,
    pub enclave: Option<String>,
    pub rosout_logs: bool,
    pub stdout_logs: bool,
    /// Arguments outside `--ros-args` sections, program name excluded.
    pub app_args: Vec<String>,
}

impl Default for RosArgs {
    fn default() -> Self {
        RosArgs {
            remaps: vec![],
            params: vec![],
            params_files: vec![],
            log_levels: vec![],
            enclave: None,
            rosout_logs: true,
            stdout_logs: true,
            app_args: vec![],
        }
    }
}

/// Splits `[node:]lhs:=rhs`. The node prefix is only recognised before the `:=`.
fn split_assignment(flag: &str, s: &str) -> Result<(Option<String>, String, String), ArgsError> {
    let bad = |reason: &str| ArgsError::Bad { flag: flag.into(), value: s.into(), reason: reason.into() };
    let (lhs, rhs) = s.split_once(":=").ok_or_else(|| bad("expected NAME:=VALUE"))?;
    let (node, name) = match lhs.split_once(':') {
        Some((n, rest)) => (Some(n.to_owned()), rest),
        None => (None, lhs),
    };
    if name.is_empty() {
        return Err(bad("empty name before ':='"));
    }
    if node.as_deref() == Some("") {
        return Err(bad("empty node name before ':'"));
    }
    Ok((node, name.to_owned(), rhs.to_owned()))
}

impl RosArgs {
    /// Parses arguments (without the program name).
    pub fn parse<I, S>(args: I) -> Result<RosArgs, ArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut out = RosArgs::default();
        let mut it = args.into_iter().map(Into::into);
        let mut in_ros = false;
        while let Some(arg) = it.next() {
            if !in_ros {
                if arg == "--ros-args" {
                    in_ros = true;
                } else {
                    out.app_args.push(arg);
                }
                continue;
            }
            let mut value = |flag: &str| it.next().ok_or_else(|| ArgsError::MissingValue(flag.to_owned()));
            match arg.as_str() {
                "--" => in_ros = false,
                "--ros-args" => {}
                "-r" | "--remap" => {
                    let v = value(&arg)?;
                    let (node, from, to) = split_assignment(&arg, &v)?;
                    if to.is_empty() {
                        return Err(ArgsError::Bad { flag: arg, value: v, reason: "empty remap target".into() });
                    }
                    out.remaps.push(Remap { node, from, to });
                }
                "-p" | "--param" => {
                    let v = value(&arg)?;
                    let (node, name, raw) = split_assignment(&arg, &v)?;
                    let value = ParamValue::parse_cli(&raw).map_err(|reason| ArgsError::Bad { flag: arg.clone(), value: v.clone(), reason })?;
                    out.params.push(ParamOverride { node, name, value });
                }
                "--params-file" => out.params_files.push(PathBuf::from(value(&arg)?)),
                "--log-level" => {
                    let v = value(&arg)?;
                    let (logger, level) = match v.split_once(":=") {
                        Some((l, lv)) => (Some(l.to_owned()), lv),
                        None => (None, v.as_str()),
                    };
                    let level = LogLevel::parse(level).ok_or_else(|| ArgsError::Bad {
                        flag: arg.clone(),
                        value: v.clone(),
                        reason: "expected debug, info, warn, error or fatal".into(),
                    })?;
                    out.log_levels.push((logger, level));
                }
                "-e" | "--enclave" => out.enclave = Some(value(&arg)?),
                "--enable-rosout-logs" => out.rosout_logs = true,
                "--disable-rosout-logs" => out.rosout_logs = false,
                "--enable-stdout-logs" => out.stdout_logs = true,
                "--disable-stdout-logs" => out.stdout_logs = false,
                _ => return Err(ArgsError::Unknown(arg)),
            }
        }
        Ok(out)
    }

    fn applies(node: &Option<String>, node_name: &str) -> bool {
        node.as_deref().is_none_or(|n| n == node_name)
    }

    /// The node name after `__node:=`/`__name:=` remaps (node-specific ones match `default`).
    pub fn node_name(&self, default: &str) -> String {
        self.remaps
            .iter()
            .rev()
            .find(|r| (r.from == "__node" || r.from == "__name") && Self::applies(&r.node, default))
            .map_or_else(|| default.to_owned(), |r| r.to.clone())
    }

    /// The namespace after `__ns:=` (always absolute; `/` when none).
    pub fn namespace(&self, node_name: &str) -> String {
        let ns = self.remaps.iter().rev().find(|r| r.from == "__ns" && Self::applies(&r.node, node_name)).map_or("/", |r| r.to.as_str());
        let ns = if ns.starts_with('/') { ns.to_owned() } else { format!("/{ns}") };
        if ns.len() > 1 {
            ns.trim_end_matches('/').to_owned()
        } else {
            ns
        }
    }

    /// Topic/service remaps that apply to `node_name` (`__node`/`__ns` excluded), in order.
    pub fn name_remaps(&self, node_name: &str) -> Vec<(String, String)> {
        self.remaps.iter().filter(|r| !r.from.starts_with("__") && Self::applies(&r.node, node_name)).map(|r| (r.from.clone(), r.to.clone())).collect()
    }

    /// `-p` overrides that apply to `node_name`, in order.
    pub fn param_overrides(&self, node_name: &str) -> Vec<(String, ParamValue)> {
        self.params.iter().filter(|p| Self::applies(&p.node, node_name)).map(|p| (p.name.clone(), p.value.clone())).collect()
    }

    /// The default log level (the last `--log-level LEVEL` without a logger name), if any.
    pub fn log_level(&self) -> Option<LogLevel> {
        self.log_levels.iter().rev().find(|(l, _)| l.is_none()).map(|(_, lv)| *lv)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(args: &[&str]) -> Result<RosArgs, ArgsError> {
        RosArgs::parse(args.iter().copied())
    }

    #[test]
    fn app_args_outside_ros_args_are_kept() {
        let a = p(&["in.bag", "--ros-args", "-p", "x:=1", "--", "--verbose"]).unwrap();
        assert_eq!(a.app_args, ["in.bag", "--verbose"]);
        assert_eq!(a.params.len(), 1);
    }

    #[test]
    fn remaps_node_and_namespace() {
        let a = p(&["--ros-args", "-r", "__ns:=/drone1", "-r", "__node:=cam", "--remap", "image:=/cam/image_raw"]).unwrap();
        assert_eq!(a.node_name("talker"), "cam");
        assert_eq!(a.namespace("talker"), "/drone1");
        assert_eq!(a.name_remaps("talker"), [("image".to_owned(), "/cam/image_raw".to_owned())]);
        let b = p(&["--ros-args", "-r", "__name:=other", "-r", "__ns:=drone2/"]).unwrap();
        assert_eq!(b.node_name("x"), "other");
        assert_eq!(b.namespace("x"), "/drone2");
        assert_eq!(p(&[]).unwrap().namespace("x"), "/");
    }

    #[test]
    fn node_specific_remaps_and_params() {
        let a =
            p(&["--ros-args", "-r", "talker:__node:=t2", "-r", "listener:chatter:=c2", "-p", "talker:rate_hz:=2.0", "-p", "listener:rate_hz:=9.0"]).unwrap();
        assert_eq!(a.node_name("talker"), "t2");
        assert_eq!(a.node_name("listener"), "listener");
        assert!(a.name_remaps("talker").is_empty());
        assert_eq!(a.name_remaps("listener").len(), 1);
        assert_eq!(a.param_overrides("talker"), [("rate_hz".to_owned(), ParamValue::Double(2.0))]);
    }

    #[test]
    fn params_are_yaml_typed() {
        let a = p(&[
            "--ros-args",
            "-p",
            "i:=3",
            "-p",
            "d:=3.5",
            "-p",
            "b:=true",
            "-p",
            "s:=hello",
            "-p",
            "q:='7'",
            "-p",
            "ia:=[1, 2]",
            "-p",
            "da:=[1.0, 2]",
            "-p",
            "sa:=[a, b]",
            "-p",
            "ba:=[true, false]",
            "-p",
            "neg:=-4",
        ])
        .unwrap();
        let v: Vec<_> = a.params.iter().map(|p| p.value.clone()).collect();
        assert_eq!(
            v,
            [
                ParamValue::Integer(3),
                ParamValue::Double(3.5),
                ParamValue::Bool(true),
                ParamValue::String("hello".into()),
                ParamValue::String("7".into()),
                ParamValue::IntegerArray(vec![1, 2]),
                ParamValue::DoubleArray(vec![1.0, 2.0]),
                ParamValue::StringArray(vec!["a".into(), "b".into()]),
                ParamValue::BoolArray(vec![true, false]),
                ParamValue::Integer(-4),
            ]
        );
    }

    #[test]
    fn params_files_and_log_levels() {
        let a = p(&[
            "--ros-args",
            "--params-file",
            "a.yaml",
            "--params-file",
            "b.yaml",
            "--log-level",
            "DEBUG",
            "--log-level",
            "rcl:=warn",
            "-e",
            "/enc",
            "--disable-rosout-logs",
            "--disable-stdout-logs",
        ])
        .unwrap();
        assert_eq!(a.params_files, [PathBuf::from("a.yaml"), PathBuf::from("b.yaml")]);
        assert_eq!(a.log_level(), Some(LogLevel::Debug));
        assert_eq!(a.log_levels[1], (Some("rcl".into()), LogLevel::Warn));
        assert_eq!(a.enclave.as_deref(), Some("/enc"));
        assert!(!a.rosout_logs && !a.stdout_logs);
    }

    #[test]
    fn several_ros_args_sections() {
        let a = p(&["--ros-args", "-p", "a:=1", "--", "x", "--ros-args", "-p", "b:=2"]).unwrap();
        assert_eq!(a.params.len(), 2);
        assert_eq!(a.app_args, ["x"]);
    }

    #[test]
    fn errors_name_what_was_wrong() {
        assert_eq!(
            p(&["--ros-args", "--bogus"]).unwrap_err().to_string(),
            "unknown ROS argument \"--bogus\" (see --ros-args usage: -r, -p, --params-file, --log-level, -e)"
        );
        assert_eq!(p(&["--ros-args", "-p"]).unwrap_err(), ArgsError::MissingValue("-p".into()));
        assert_eq!(p(&["--ros-args", "--params-file"]).unwrap_err().to_string(), "ROS argument --params-file needs a value");
        assert_eq!(p(&["--ros-args", "-p", "x=1"]).unwrap_err().to_string(), "bad -p value \"x=1\": expected NAME:=VALUE");
        assert_eq!(p(&["--ros-args", "-r", "a:="]).unwrap_err().to_string(), "bad -r value \"a:=\": empty remap target");
        assert_eq!(p(&["--ros-args", "-r", ":=b"]).unwrap_err().to_string(), "bad -r value \":=b\": empty name before ':='");
        assert_eq!(
            p(&["--ros-args", "--log-level", "loud"]).unwrap_err().to_string(),
            "bad --log-level value \"loud\": expected debug, info, warn, error or fatal"
        );
        let e = p(&["--ros-args", "-p", "x:=[1, a]"]).unwrap_err().to_string();
        assert!(e.starts_with("bad -p value \"x:=[1, a]\": "), "{e}");
    }
}
