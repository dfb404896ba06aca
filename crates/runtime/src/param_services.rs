//! The logic of the ROS 2 parameter services (`~/list_parameters`, `~/get_parameters`,
//! `~/set_parameters`, `~/set_parameters_atomically`, `~/describe_parameters`,
//! `~/get_parameter_types`) over a [`ParamSet`], without DDS. Set requests go through the
//! same type, range and validation rules as start-up values.
use plume_interfaces::rcl_interfaces::{self as rcl, parameter_type as pt};

use crate::params::{NodeParams, ParamSet, ParamValue};

const ORIGIN: &str = "set_parameters";

pub fn list<P: NodeParams>(set: &ParamSet<P>, req: &rcl::ListParametersRequest) -> rcl::ListParametersResponse {
    let mut result = rcl::ListParametersResult::default();
    for name in set.values().keys() {
        let matched =
            if req.prefixes.is_empty() { Some("") } else { req.prefixes.iter().map(String::as_str).find(|p| name == p || name.starts_with(&format!("{p}."))) };
        let Some(prefix) = matched else { continue };
        let rest = name.strip_prefix(prefix).unwrap_or(name).trim_start_matches('.');
        let depth = rest.matches('.').count() as u64 + 1;
        if req.depth != rcl::ListParametersRequest::DEPTH_RECURSIVE && depth > req.depth {
            continue;
        }
        result.names.push(name.clone());
        if let Some((p, _)) = name.rsplit_once('.') {
            if !result.prefixes.iter().any(|x| x == p) {
                result.prefixes.push(p.to_owned());
            }
        }
    }
    rcl::ListParametersResponse { result }
}

pub fn get<P: NodeParams>(set: &ParamSet<P>, req: &rcl::GetParametersRequest) -> rcl::GetParametersResponse {
    rcl::GetParametersResponse { values: req.names.iter().map(|n| set.get(n).map(ParamValue::to_msg).unwrap_or_default()).collect() }
}

pub fn get_types<P: NodeParams>(set: &ParamSet<P>, req: &rcl::GetParameterTypesRequest) -> rcl::GetParameterTypesResponse {
    rcl::GetParameterTypesResponse { types: req.names.iter().map(|n| set.get(n).map_or(pt::NOT_SET, ParamValue::type_id)).collect() }
}

pub fn describe<P: NodeParams>(set: &ParamSet<P>, req: &rcl::DescribeParametersRequest) -> rcl::DescribeParametersResponse {
    rcl::DescribeParametersResponse {
        descriptors: req
            .names
            .iter()
            .map(|n| set.descriptor(n).unwrap_or_else(|| rcl::ParameterDescriptor { name: n.clone(), ..Default::default() }))
            .collect(),
    }
}

fn decode(p: &rcl::Parameter) -> Result<(String, ParamValue), String> {
    match ParamValue::from_msg(&p.value) {
        Ok(Some(v)) => Ok((p.name.clone(), v)),
        Ok(None) => Err(format!("parameter '{}': parameters of this node cannot be undeclared", p.name)),
        Err(e) => Err(format!("parameter '{}': {e}", p.name)),
    }
}

fn failure(reason: String) -> rcl::SetParametersResult {
    rcl::SetParametersResult { successful: false, reason }
}

/// Sets each parameter on its own; returns the results and the parameters that changed.
pub fn set<P: NodeParams>(set: &mut ParamSet<P>, req: &rcl::SetParametersRequest) -> (rcl::SetParametersResponse, Vec<rcl::Parameter>) {
    let mut changed = Vec::new();
    let results = req
        .parameters
        .iter()
        .map(|p| match decode(p).and_then(|nv| set.set_all(ORIGIN, &[nv]).map_err(|e| e.to_string())) {
            Ok(()) => {
                changed.push(p.clone());
                rcl::SetParametersResult { successful: true, reason: String::new() }
            }
            Err(reason) => failure(reason),
        })
        .collect();
    (rcl::SetParametersResponse { results }, changed)
}

/// Sets all parameters or none.
pub fn set_atomically<P: NodeParams>(
    set: &mut ParamSet<P>,
    req: &rcl::SetParametersAtomicallyRequest,
) -> (rcl::SetParametersAtomicallyResponse, Vec<rcl::Parameter>) {
    let decoded: Result<Vec<_>, String> = req.parameters.iter().map(decode).collect();
    let outcome = decoded.and_then(|values| set.set_all(ORIGIN, &values).map_err(|e| e.to_string()));
    match outcome {
        Ok(()) => {
            (rcl::SetParametersAtomicallyResponse { result: rcl::SetParametersResult { successful: true, reason: String::new() } }, req.parameters.clone())
        }
        Err(reason) => (rcl::SetParametersAtomicallyResponse { result: failure(reason) }, vec![]),
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    use super::*;
    use crate::params::ParamSpec;

    #[derive(Debug, Clone, Default, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Gains {
        kh: f64,
        kv: f64,
    }
    #[derive(Debug, Clone, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct P {
        rate_hz: f64,
        gains: Gains,
    }
    impl Default for P {
        fn default() -> Self {
            P { rate_hz: 10.0, gains: Gains { kh: 3.0, kv: 5.0 } }
        }
    }
    impl NodeParams for P {
        fn specs() -> Vec<ParamSpec> {
            vec![ParamSpec::new("rate_hz", "rate").double_range(0.1, 100.0)]
        }
    }

    fn param(name: &str, v: ParamValue) -> rcl::Parameter {
        rcl::Parameter { name: name.into(), value: v.to_msg() }
    }

    #[test]
    fn list_with_prefixes_and_depth() {
        let s = ParamSet::<P>::defaults();
        let all = list(&s, &rcl::ListParametersRequest::default()).result;
        assert_eq!(all.names, ["gains.kh", "gains.kv", "rate_hz", "use_sim_time"]);
        assert_eq!(all.prefixes, ["gains"]);
        let top = list(&s, &rcl::ListParametersRequest { prefixes: vec![], depth: 1 }).result;
        assert_eq!(top.names, ["rate_hz", "use_sim_time"]);
        let g = list(&s, &rcl::ListParametersRequest { prefixes: vec!["gains".into()], depth: 1 }).result;
        assert_eq!(g.names, ["gains.kh", "gains.kv"]);
    }

    #[test]
    fn get_types_and_describe() {
        let s = ParamSet::<P>::defaults();
        let r = get(&s, &rcl::GetParametersRequest { names: vec!["rate_hz".into(), "nope".into()] });
        assert_eq!(r.values[0].double_value, 10.0);
        assert_eq!(r.values[1].type_, pt::NOT_SET);
        let t = get_types(&s, &rcl::GetParameterTypesRequest { names: vec!["gains.kh".into(), "nope".into()] });
        assert_eq!(t.types, [pt::DOUBLE, pt::NOT_SET]);
        let d = describe(&s, &rcl::DescribeParametersRequest { names: vec!["rate_hz".into()] });
        assert_eq!(d.descriptors[0].description, "rate");
    }

    #[test]
    fn set_accepts_and_rejects_each() {
        let mut s = ParamSet::<P>::defaults();
        let req = rcl::SetParametersRequest {
            parameters: vec![
                param("rate_hz", ParamValue::Double(20.0)),
                param("rate_hz", ParamValue::Double(1000.0)),
                param("gains.kh", ParamValue::String("x".into())),
                param("use_sim_time", ParamValue::Bool(true)),
                rcl::Parameter { name: "gains.kv".into(), value: Default::default() },
            ],
        };
        let (r, changed) = set(&mut s, &req);
        let ok: Vec<bool> = r.results.iter().map(|x| x.successful).collect();
        assert_eq!(ok, [true, false, false, false, false]);
        assert_eq!(r.results[1].reason, "set_parameters: parameter 'rate_hz': expected a double in [0.1, 100], got 1000");
        assert_eq!(changed.len(), 1);
        assert_eq!(s.typed().rate_hz, 20.0);
    }

    #[test]
    fn atomic_set_is_all_or_nothing() {
        let mut s = ParamSet::<P>::defaults();
        let bad =
            rcl::SetParametersAtomicallyRequest { parameters: vec![param("gains.kh", ParamValue::Double(1.0)), param("rate_hz", ParamValue::Double(0.0))] };
        let (r, changed) = set_atomically(&mut s, &bad);
        assert!(!r.result.successful && changed.is_empty());
        assert_eq!(s.typed().gains.kh, 3.0);
        let good =
            rcl::SetParametersAtomicallyRequest { parameters: vec![param("gains.kh", ParamValue::Integer(1)), param("rate_hz", ParamValue::Double(2.0))] };
        assert!(set_atomically(&mut s, &good).0.result.successful);
        assert_eq!((s.typed().gains.kh, s.typed().rate_hz), (1.0, 2.0));
    }
}
