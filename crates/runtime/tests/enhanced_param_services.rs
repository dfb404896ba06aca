//! The parameter services called by a Fast-DDS-style ("Enhanced" mapping) client: a
//! ros2-client node on a second participant, as an rclcpp node on Fast DDS would call them.
//! Starts DDS participants, so it runs only inside a private network namespace
//! (scripts/test.sh makes one).
use std::time::Duration;

use plume_interfaces::rcl_interfaces::{self as rcl, parameter_type as pt};
use plume_runtime::{args::RosArgs, params::ParamValue, NodeParams, ParamSpec, RosNode};
use ros2_client::{Context, Name, NodeName, NodeOptions, ServiceMapping, ServiceTypeName};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct Probe {
    rate_hz: f64,
}
impl Default for Probe {
    fn default() -> Self {
        Probe { rate_hz: 1.0 }
    }
}
impl NodeParams for Probe {
    fn specs() -> Vec<ParamSpec> {
        vec![ParamSpec::new("rate_hz", "rate").double_range(0.1, 100.0)]
    }
}

fn assert_isolated() {
    let dev = std::fs::read_to_string("/proc/net/dev").expect("/proc/net/dev");
    let ifaces: Vec<&str> = dev.lines().skip(2).filter_map(|l| l.split(':').next()).map(str::trim).collect();
    assert_eq!(ifaces, ["lo"], "DDS tests must run in a private network namespace; use scripts/test.sh");
}

fn call<Req, Resp>(node: &mut ros2_client::Node, service: &str, srv_type: &str, req: Req) -> Resp
where
    Req: ros2_client::Message + Clone + 'static,
    Resp: ros2_client::Message + 'static,
{
    let client = node
        .create_client::<Req, Resp>(
            ServiceMapping::Enhanced,
            &Name::parse(service).unwrap(),
            &ServiceTypeName::new("rcl_interfaces", srv_type),
            plume_runtime::qos::SERVICES,
            plume_runtime::qos::SERVICES,
        )
        .unwrap();
    // wait_for_service sees only this side of discovery: the server may not yet have matched this
    // client's request writer or response reader, and then the request or its answer is lost
    // (volatile durability). Like any ROS 2 client, ask again after a while.
    smol::block_on(async {
        client.wait_for_service(node).await;
        for _ in 0..4 {
            let attempt = futures::future::select(Box::pin(client.async_call_service(req.clone())), Box::pin(smol::Timer::after(Duration::from_secs(5)))).await;
            if let futures::future::Either::Left((resp, _)) = attempt {
                return resp.expect("service call");
            }
        }
        panic!("no answer from {service} in 4 tries of 5 s");
    })
}

#[test]
fn enhanced_client_gets_and_sets() {
    assert_isolated();
    std::env::set_var("ROS_LOCALHOST_ONLY", "1");
    std::env::remove_var("PLUME_SERVICE_MAPPING");
    std::env::remove_var("RMW_IMPLEMENTATION");
    let args = RosArgs::parse(["--ros-args", "-r", "__ns:=/t", "-r", "__node:=probe", "-p", "rate_hz:=4.0"]).unwrap();
    let server = RosNode::<Probe>::new("param_probe", args).unwrap();
    assert_eq!(server.service_mapping(), ServiceMapping::Enhanced);
    assert_eq!(server.fully_qualified_name(), "/t/probe");

    let ctx = Context::new().unwrap();
    let mut client_node = ctx.new_node(NodeName::new("/", "caller").unwrap(), NodeOptions::new().enable_rosout(false)).unwrap();
    let spinner = client_node.spinner().unwrap();
    std::thread::spawn(move || smol::block_on(spinner.spin()));

    let got: rcl::GetParametersResponse =
        call(&mut client_node, "/t/probe/get_parameters", "GetParameters", rcl::GetParametersRequest { names: vec!["rate_hz".into(), "x".into()] });
    assert_eq!(got.values[0].type_, pt::DOUBLE);
    assert_eq!(got.values[0].double_value, 4.0);
    assert_eq!(got.values[1].type_, pt::NOT_SET);

    let set = |v: f64| rcl::SetParametersRequest { parameters: vec![rcl::Parameter { name: "rate_hz".into(), value: ParamValue::Double(v).to_msg() }] };
    let ok: rcl::SetParametersResponse = call(&mut client_node, "/t/probe/set_parameters", "SetParameters", set(9.0));
    assert!(ok.results[0].successful, "{:?}", ok.results);
    let rejected: rcl::SetParametersResponse = call(&mut client_node, "/t/probe/set_parameters", "SetParameters", set(-1.0));
    assert!(!rejected.results[0].successful);
    assert!(rejected.results[0].reason.contains("expected a double in [0.1, 100]"), "{}", rejected.results[0].reason);
    assert_eq!(server.params().rate_hz, 9.0);
}
