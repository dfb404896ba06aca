//! [`RosNode`]: a ROS 2 node on `ros2-client`, set up from the command line and environment
//! the way rclcpp sets one up: name and namespace remaps, parameters from files and `-p`,
//! parameter services either a Fast-DDS or a Cyclone-style client can call, `/parameter_events`,
//! `/rosout`, sim time from `/clock`, `ROS_DOMAIN_ID`, localhost-only discovery, and a clean
//! shutdown on SIGINT/SIGTERM.
use std::{
    net::{IpAddr, Ipv4Addr},
    sync::{
        atomic::{AtomicBool, AtomicU64, Ordering},
        Arc, Mutex, MutexGuard,
    },
    thread::JoinHandle,
};

use anyhow::{anyhow, bail, Context as _};
use futures::{FutureExt, StreamExt};
use log::{info, warn};
use plume_interfaces::{
    diagnostic_msgs::DiagnosticArray,
    rcl_interfaces::{self as rcl, ParameterEvent},
    rosgraph_msgs::Clock as ClockMsg,
    RosMessage, RosService,
};
use ros2_client::{Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, Server, ServiceMapping, ServiceTypeName, Subscription};

use rustdds::mio1::Waker;

use crate::{
    args::RosArgs,
    clock::{Clock, ClockHandle},
    logging, names, param_services as ps,
    params::{load_params_file, NodeParams, ParamSet, ParamValue},
    qos,
};

/// Which request/reply mapping the services of this process speak.
///
/// `PLUME_SERVICE_MAPPING` (`enhanced`, `cyclone`, `basic`) decides; otherwise
/// `RMW_IMPLEMENTATION`: `rmw_cyclonedds_cpp` means Cyclone, anything else (Fast DDS, the ROS 2
/// default) Enhanced.
pub fn service_mapping_from_env() -> anyhow::Result<ServiceMapping> {
    if let Ok(v) = std::env::var("PLUME_SERVICE_MAPPING") {
        return match v.to_ascii_lowercase().as_str() {
            "enhanced" | "fastdds" | "fastrtps" => Ok(ServiceMapping::Enhanced),
            "cyclone" | "cyclonedds" => Ok(ServiceMapping::Cyclone),
            "basic" => Ok(ServiceMapping::Basic),
            other => bail!("PLUME_SERVICE_MAPPING={other:?}: expected enhanced, cyclone or basic"),
        };
    }
    Ok(match std::env::var("RMW_IMPLEMENTATION") {
        Ok(r) if r.contains("cyclonedds") => ServiceMapping::Cyclone,
        _ => ServiceMapping::Enhanced,
    })
}

/// `ROS_DOMAIN_ID` (0..=232, default 0).
pub fn domain_id_from_env() -> anyhow::Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => match s.trim().parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => bail!("ROS_DOMAIN_ID={s:?}: expected an integer from 0 to 232"),
        },
    }
}

/// `ROS_LOCALHOST_ONLY=1` or `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`.
pub fn localhost_only_from_env() -> bool {
    std::env::var("ROS_LOCALHOST_ONLY").is_ok_and(|v| v.trim() == "1")
        || std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").is_ok_and(|v| v.trim().eq_ignore_ascii_case("LOCALHOST"))
}

fn name_err(what: &str, e: impl std::fmt::Debug) -> anyhow::Error {
    anyhow!("invalid {what}: {e:?}")
}

/// A running node with typed parameters `P`.
pub struct RosNode<P: NodeParams> {
    name: String,
    namespace: String,
    remaps: Vec<(String, String)>,
    node: Option<Node>,
    context: Option<Context>,
    params: Arc<Mutex<ParamSet<P>>>,
    params_version: Arc<AtomicU64>,
    clock: Clock,
    shutdown: Arc<AtomicBool>,
    mapping: ServiceMapping,
    stop_tx: Option<smol::channel::Sender<()>>,
    threads: Vec<JoinHandle<()>>,
    wake: Wake,
}

/// Wakes the node's event loop, once it has one ([`RosNode::set_waker`]).
#[derive(Clone, Default)]
struct Wake(Arc<Mutex<Option<Arc<Waker>>>>);

impl Wake {
    fn wake(&self) {
        if let Some(w) = self.0.lock().unwrap_or_else(|p| p.into_inner()).as_ref() {
            if let Err(e) = w.wake() {
                warn!("cannot wake the event loop: {e}");
            }
        }
    }
}

/// Sees parameter changes made through the parameter services (see [`RosNode::param_watch`]).
pub struct ParamWatch<P: NodeParams> {
    params: Arc<Mutex<ParamSet<P>>>,
    version: Arc<AtomicU64>,
    seen: u64,
}

impl<P: NodeParams> ParamWatch<P> {
    /// The parameters, if a set request changed them since the last call.
    pub fn changed(&mut self) -> Option<P> {
        let v = self.version.load(Ordering::Acquire);
        (v != self.seen).then(|| {
            self.seen = v;
            lock(&self.params).typed().clone()
        })
    }
}

impl<P: NodeParams> RosNode<P> {
    /// Builds the node from this process's command line and environment.
    pub fn from_env(default_name: &str) -> anyhow::Result<RosNode<P>> {
        let args = RosArgs::parse(std::env::args().skip(1)).context("bad command line")?;
        RosNode::new(default_name, args)
    }

    pub fn new(default_name: &str, args: RosArgs) -> anyhow::Result<RosNode<P>> {
        let name = args.node_name(default_name);
        let namespace = args.namespace(default_name);
        let node_name = NodeName::new(&namespace, &name).map_err(|e| name_err("node name or namespace", e))?;
        let fqn = node_name.fully_qualified_name();

        let mut layers = Vec::new();
        for f in &args.params_files {
            let values = load_params_file(f, &fqn)?;
            layers.push((f.display().to_string(), values));
        }
        layers.push(("-p".to_owned(), args.param_overrides(default_name)));
        let set = ParamSet::<P>::resolve(layers.iter().map(|(o, v)| (o.as_str(), v.clone())))?;

        let (clock, sim_handle) = if set.use_sim_time() {
            let (c, h) = Clock::sim();
            (c, Some(h))
        } else {
            (Clock::wall(), None)
        };
        let level = args.log_level().map_or(log::LevelFilter::Info, |l| l.to_log_filter());
        logging::init(&fqn.trim_start_matches('/').replace('/', "."), level, args.stdout_logs, clock.clone());

        let domain = domain_id_from_env()?;
        let mapping = service_mapping_from_env()?;
        let mut builder = rustdds::DomainParticipantBuilder::new(domain);
        if localhost_only_from_env() {
            builder = builder.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        let participant = builder.build().map_err(|e| anyhow!("cannot create the DDS participant on domain {domain}: {e:?}"))?;
        let context = Context::from_domain_participant(participant).map_err(|e| anyhow!("cannot create the ROS context: {e:?}"))?;
        let options = NodeOptions::new().enable_rosout(false).start_parameter_services(false).publish_parameter_events(false).subscribe_clock(false);
        let mut node = context.new_node(node_name, options).map_err(|e| anyhow!("cannot create node {fqn}: {e:?}"))?;

        let spinner = node.spinner().map_err(|e| anyhow!("cannot start the spinner: {e:?}"))?;
        let mut threads = vec![std::thread::Builder::new()
            .name("ros-spinner".into())
            .spawn(move || {
                if let Err(e) = smol::block_on(spinner.spin()) {
                    warn!("spinner stopped: {e:?}");
                }
            })
            .context("cannot start the spinner thread")?];

        let shutdown = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, shutdown.clone()).context("cannot install signal handlers")?;
        }

        let mut me = RosNode {
            name,
            namespace,
            remaps: args.name_remaps(default_name),
            node: Some(node),
            context: Some(context),
            params: Arc::new(Mutex::new(set)),
            params_version: Arc::new(AtomicU64::new(0)),
            clock,
            shutdown,
            mapping,
            stop_tx: None,
            threads: Vec::new(),
            wake: Wake::default(),
        };
        if args.rosout_logs {
            logging::attach_rosout(me.publisher::<rcl::Log>(&names::ROSOUT)?);
        }
        let (stop_tx, stop_rx) = smol::channel::bounded::<()>(1);
        let services = me.start_services(sim_handle, stop_rx)?;
        me.stop_tx = Some(stop_tx);
        threads.push(services);
        me.threads = threads;
        info!(
            "node {} started (domain {domain}, {:?} service mapping{}): {}",
            me.fully_qualified_name(),
            mapping,
            if me.clock.is_simulated() { ", sim time" } else { "" },
            me.lock_params().summary()
        );
        Ok(me)
    }

    fn ros_node(&mut self) -> &mut Node {
        self.node.as_mut().expect("node is present until drop")
    }

    pub fn name(&self) -> &str {
        &self.name
    }
    pub fn namespace(&self) -> &str {
        &self.namespace
    }
    pub fn fully_qualified_name(&self) -> String {
        names::expand("~", &self.namespace, &self.name)
    }
    pub fn clock(&self) -> &Clock {
        &self.clock
    }
    pub fn service_mapping(&self) -> ServiceMapping {
        self.mapping
    }

    /// The full name a topic or service name resolves to on this node (namespace, `~`, remaps).
    pub fn resolve(&self, name: &str) -> String {
        names::resolve(name, &self.namespace, &self.name, &self.remaps)
    }

    fn ros_name(&self, name: &str) -> anyhow::Result<Name> {
        let full = self.resolve(name);
        Name::parse(&full).map_err(|e| name_err(&format!("name {full:?}"), e))
    }

    fn lock_params(&self) -> MutexGuard<'_, ParamSet<P>> {
        self.params.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The current parameters.
    pub fn params(&self) -> P {
        self.lock_params().typed().clone()
    }

    /// A watch on parameter changes, starting from the current values.
    pub fn param_watch(&self) -> ParamWatch<P> {
        ParamWatch { params: self.params.clone(), version: self.params_version.clone(), seen: self.params_version.load(Ordering::Acquire) }
    }

    /// Wakes `waker` on every parameter change, `/clock` message (sim time) and
    /// [`RosNode::request_shutdown`]: the node's event loop ([`crate::Executor`]) sets it.
    pub fn set_waker(&self, waker: Arc<Waker>) {
        *self.wake.0.lock().unwrap_or_else(|p| p.into_inner()) = Some(waker);
    }

    /// The flag SIGINT, SIGTERM and [`RosNode::request_shutdown`] set.
    pub fn shutdown_flag(&self) -> Arc<AtomicBool> {
        self.shutdown.clone()
    }

    /// A parameter's current value by its dotted name.
    pub fn param(&self, name: &str) -> Option<ParamValue> {
        self.lock_params().get(name).cloned()
    }

    /// Ends the node's event loop, as SIGINT or SIGTERM do.
    pub fn request_shutdown(&self) {
        self.shutdown.store(true, Ordering::Release);
        self.wake.wake();
    }

    fn topic<M: RosMessage>(&mut self, topic: &names::Topic) -> anyhow::Result<(Name, rustdds::Topic)> {
        if M::TYPE_NAME != topic.type_name {
            return Err(anyhow!("topic {}: carries {}, not {}", topic.name, topic.type_name, M::TYPE_NAME));
        }
        let name = self.ros_name(topic.name)?;
        let t = self
            .ros_node()
            .create_topic(&name, MessageTypeName::new(M::package(), M::name()), &topic.qos)
            .map_err(|e| anyhow!("cannot create topic {name:?}: {e:?}"))?;
        Ok((name, t))
    }

    pub fn publisher<M: RosMessage>(&mut self, topic: &names::Topic) -> anyhow::Result<Publisher<M>> {
        let (name, t) = self.topic::<M>(topic)?;
        self.ros_node().create_publisher(&t, Some(topic.qos.clone())).map_err(|e| anyhow!("cannot publish on {name:?}: {e:?}"))
    }

    pub fn subscription<M: RosMessage>(&mut self, topic: &names::Topic) -> anyhow::Result<Subscription<M>> {
        let (name, t) = self.topic::<M>(topic)?;
        self.ros_node().create_subscription(&t, Some(topic.qos.clone())).map_err(|e| anyhow!("cannot subscribe to {name:?}: {e:?}"))
    }

    pub fn server<S: RosService>(&mut self, service: &str) -> anyhow::Result<Server<S::Request, S::Response>> {
        let name = self.ros_name(service)?;
        let mapping = self.mapping;
        self.ros_node()
            .create_server(mapping, &name, &ServiceTypeName::new(S::package(), S::name()), qos::SERVICES, qos::SERVICES)
            .map_err(|e| anyhow!("cannot serve {name:?}: {e:?}"))
    }

    pub fn client<S: RosService>(&mut self, service: &str) -> anyhow::Result<ros2_client::Client<S::Request, S::Response>> {
        let name = self.ros_name(service)?;
        let mapping = self.mapping;
        self.ros_node()
            .create_client(mapping, &name, &ServiceTypeName::new(S::package(), S::name()), qos::SERVICES, qos::SERVICES)
            .map_err(|e| anyhow!("cannot create a client of {name:?}: {e:?}"))
    }

    /// The `/diagnostics` publisher.
    pub fn diagnostics_publisher(&mut self) -> anyhow::Result<Publisher<DiagnosticArray>> {
        self.publisher(&names::DIAGNOSTICS)
    }

    /// Parameter services, `/parameter_events` and (with sim time) the `/clock` reader, on
    /// one thread of their own until `stop_rx` fires.
    fn start_services(&mut self, sim: Option<ClockHandle>, stop_rx: smol::channel::Receiver<()>) -> anyhow::Result<JoinHandle<()>> {
        let list = self.server::<rcl::ListParameters>("~/list_parameters")?;
        let get = self.server::<rcl::GetParameters>("~/get_parameters")?;
        let types = self.server::<rcl::GetParameterTypes>("~/get_parameter_types")?;
        let describe = self.server::<rcl::DescribeParameters>("~/describe_parameters")?;
        let set = self.server::<rcl::SetParameters>("~/set_parameters")?;
        let atomic = self.server::<rcl::SetParametersAtomically>("~/set_parameters_atomically")?;
        let events = self.publisher::<ParameterEvent>(&names::PARAMETER_EVENTS)?;
        let clock_sub = match sim {
            Some(h) => Some((self.subscription::<ClockMsg>(&names::CLOCK)?, h)),
            None => None,
        };
        let params = self.params.clone();
        let version = self.params_version.clone();
        let clock = self.clock.clone();
        let fqn = self.fully_qualified_name();
        let wake = self.wake.clone();

        let initial = ParameterEvent {
            stamp: clock.now(),
            node: fqn.clone(),
            new_parameters: lock(&params).values().iter().map(|(n, v)| rcl::Parameter { name: n.clone(), value: v.to_msg() }).collect(),
            ..Default::default()
        };
        if let Err(e) = events.publish(initial) {
            warn!("cannot publish the initial parameter event: {e:?}");
        }

        std::thread::Builder::new()
            .name("ros-params".into())
            .spawn(move || {
                let publish_changes = |changed: Vec<rcl::Parameter>| {
                    if changed.is_empty() {
                        return;
                    }
                    version.fetch_add(1, Ordering::AcqRel);
                    wake.wake();
                    info!("parameters changed: {}", changed.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", "));
                    let ev = ParameterEvent { stamp: clock.now(), node: fqn.clone(), changed_parameters: changed, ..Default::default() };
                    if let Err(e) = events.publish(ev) {
                        warn!("cannot publish a parameter event: {e:?}");
                    }
                };
                let work = async {
                    futures::join!(
                        serve(&list, |r| ps::list(&lock(&params), &r)),
                        serve(&get, |r| ps::get(&lock(&params), &r)),
                        serve(&types, |r| ps::get_types(&lock(&params), &r)),
                        serve(&describe, |r| ps::describe(&lock(&params), &r)),
                        serve(&set, |r| {
                            let (resp, changed) = ps::set(&mut lock(&params), &r);
                            publish_changes(changed);
                            resp
                        }),
                        serve(&atomic, |r| {
                            let (resp, changed) = ps::set_atomically(&mut lock(&params), &r);
                            publish_changes(changed);
                            resp
                        }),
                        follow_clock(clock_sub.as_ref(), &wake),
                    );
                };
                smol::block_on(async {
                    futures::select! {
                        _ = work.fuse() => {},
                        _ = stop_rx.recv().fuse() => {},
                    }
                });
            })
            .context("cannot start the parameter service thread")
    }

    /// Stops the service threads and the spinner and removes the participant; dropping the
    /// node does the same. Drop the node's publishers and subscriptions first.
    pub fn shutdown(mut self) {
        self.close();
    }

    fn close(&mut self) {
        self.request_shutdown();
        logging::detach_rosout();
        if let Some(tx) = self.stop_tx.take() {
            let _ = tx.try_send(());
        }
        // The service thread holds servers: stop it first, then drop the node (which stops
        // its spinner), then the context, which removes the participant.
        let mut threads = std::mem::take(&mut self.threads);
        if let Some(services) = threads.pop() {
            let _ = services.join();
        }
        self.node = None;
        for t in threads {
            let _ = t.join();
        }
        self.context = None;
    }
}

impl<P: NodeParams> Drop for RosNode<P> {
    fn drop(&mut self) {
        self.close();
    }
}

fn lock<P: NodeParams>(m: &Mutex<ParamSet<P>>) -> MutexGuard<'_, ParamSet<P>> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

async fn serve<Req, Resp, F>(server: &Server<Req, Resp>, handle: F)
where
    Req: ros2_client::Message + Clone + 'static,
    Resp: ros2_client::Message + 'static,
    F: Fn(Req) -> Resp,
{
    loop {
        match server.async_receive_request().await {
            Ok((id, req)) => {
                if let Err(e) = server.async_send_response(id, handle(req)).await {
                    warn!("cannot send a service response: {e:?}");
                }
            }
            Err(e) => warn!("dropped a malformed service request: {e:?}"),
        }
    }
}

async fn follow_clock(sub: Option<&(Subscription<ClockMsg>, ClockHandle)>, wake: &Wake) {
    let Some((sub, handle)) = sub else { return futures::future::pending().await };
    let mut stream = std::pin::pin!(sub.async_stream());
    while let Some(m) = stream.next().await {
        match m {
            Ok((c, _)) => {
                handle.set(c.clock);
                wake.wake();
            }
            Err(e) => warn!("dropped a malformed /clock message: {e:?}"),
        }
    }
}

/// Publishes `m`; a failure is logged with `what` (the topic), never fatal.
pub fn publish<M: RosMessage>(p: &Publisher<M>, m: M, what: &str) {
    if let Err(e) = p.publish(m) {
        warn!("publish on {what}: {e:?}");
    }
}

/// Runs a node's `main` body: an error ends the process with one line on stderr naming the
/// node and the cause chain, exit code 2, and no backtrace.
pub fn run_main(node_name: &str, body: impl FnOnce() -> anyhow::Result<()>) -> std::process::ExitCode {
    match body() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{node_name}: error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
