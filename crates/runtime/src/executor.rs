//! [`Executor`]: the one event loop every node runs on.
//!
//! A node's logic is a plain struct (`A`, the "app") with one handler per input; the executor
//! owns the loop. It sleeps in one `mio` poll until something is ready and never polls:
//!
//! | wakes on | then calls |
//! |---|---|
//! | a DDS reader with data ([`Executor::subscribe`]) | the handler once per message (or once with the newest, [`Delivery::Newest`]) |
//! | a service request ([`Executor::serve`], [`Executor::serve_deferred`]) | the handler once per request |
//! | a reply to a request the app sent ([`Executor::client`]) | the handler once per reply |
//! | a readable file descriptor: a MAVLink socket, a serial port ([`Executor::io`]) | the handler, which reads until it would block |
//! | a timer deadline on the node clock or on wall time ([`Executor::timer`]) | the timer's handler |
//! | any of the above | [`Executor::after_inputs`], once per wake-up, after the inputs |
//! | a `/clock` message (sim time), a parameter change, SIGINT/SIGTERM | node-clock timers, [`Executor::on_params`], the end of [`Executor::run`] |
//!
//! The executor also owns what every node used to write itself: draining each reader with
//! decode errors counted, rate-limited warnings about refused input, the `/diagnostics` timer
//! with a status per subscription ([`Executor::diagnostics`]), and shutdown.
//!
//! The design takes dora-rs's single `match` over typed inputs (here: one typed handler per
//! input, registered once), copper-rs's clock passed into every call ([`Ctx::now_ns`]; the
//! logic never reads the time itself) and rclcpp's single-threaded executor (one thread runs
//! every handler to completion, so the app needs no locks). DDS readers and servers of
//! `ros2-client` are mio 1 event sources (a socket pair the DDS thread writes one byte to per
//! sample); events are edge-triggered, so every source is read until it is empty.
use std::{
    collections::VecDeque,
    fmt::Display,
    io::{ErrorKind, Read},
    os::fd::{IntoRawFd, RawFd},
    rc::Rc,
    sync::{
        atomic::{AtomicBool, Ordering},
        Arc,
    },
    time::{Duration, Instant},
};

use anyhow::{anyhow, Context as _};
use log::{debug, warn};
use plume_interfaces::{
    builtin_interfaces::Time,
    diagnostic_msgs::{DiagnosticArray, DiagnosticStatus},
    RosMessage, RosService,
};
use ros2_client::{Client, Publisher, RmwRequestId, Server, Subscription};
use rustdds::mio1::{self, unix::SourceFd, Events, Interest, Poll, Token, Waker};

use crate::{clock::Clock, diagnostics, logging::Throttle, names, node::ParamWatch, params::NodeParams, RosNode};

/// Token of the waker (parameter changes, `/clock` messages, shutdown requests).
const WAKER: Token = Token(usize::MAX);
/// Token of the signal pipe (SIGINT, SIGTERM).
const SIGNALS: Token = Token(usize::MAX - 1);
/// Readiness events taken from the kernel per poll.
const EVENTS_CAPACITY: usize = 256;
/// Minimum time between two warnings about the same input.
pub const WARN_EVERY: Duration = Duration::from_secs(5);

/// What a subscription's handler is given when several messages wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Every message, oldest first.
    Each,
    /// Only the newest; the others are counted as superseded. For inputs where only the latest
    /// matters (a camera frame, the vehicle's state).
    Newest,
}

/// Which time a timer runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeBase {
    /// The node clock: wall time, or `/clock` with `use_sim_time` (a paused simulation pauses
    /// these timers, as in rclcpp).
    Node,
    /// Monotonic wall time, whatever the node clock does (diagnostics: an operator still sees a
    /// node whose simulation has stopped).
    Wall,
}

/// A timer's handle, to change its period ([`Ctx::set_period`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TimerId(usize);

/// What a handler may use and ask for: the time of the event and requests to the loop.
pub struct Ctx {
    /// The node clock when the event was taken, ns.
    pub now_ns: i64,
    clock: Clock,
    stop: bool,
    periods: Vec<(TimerId, Duration)>,
    deadlines: Vec<(TimerId, i64)>,
}

impl Ctx {
    fn new(clock: Clock) -> Ctx {
        Ctx { now_ns: clock.now_nanos(), clock, stop: false, periods: Vec::new(), deadlines: Vec::new() }
    }

    fn refresh(&mut self) {
        self.now_ns = self.clock.now_nanos();
    }

    /// [`Ctx::now_ns`] as a ROS time stamp.
    pub fn now(&self) -> Time {
        Time::from_nanos(self.now_ns)
    }

    /// The node clock (for a stamp taken after long work, such as inference).
    pub fn clock(&self) -> &Clock {
        &self.clock
    }

    /// Ends [`Executor::run`] after this handler.
    pub fn stop(&mut self) {
        self.stop = true;
    }

    /// Fires `timer` at `at_ns` (on its time base) if that is sooner than its next firing; its
    /// period then goes on from there. For work whose next deadline the logic knows.
    pub fn fire_at(&mut self, timer: TimerId, at_ns: i64) {
        self.deadlines.push((timer, at_ns));
    }

    /// Changes a timer's period from its next firing on.
    pub fn set_period(&mut self, timer: TimerId, period: Duration) {
        self.periods.push((timer, period));
    }
}

/// Counts of one input, shown in `/diagnostics`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct InputStats {
    /// Messages (or requests) decoded and handed over.
    pub received: u64,
    /// Messages that did not decode.
    pub undecodable: u64,
    /// Messages the handler refused (it returned an error).
    pub refused: u64,
    /// Messages dropped unseen because a newer one was waiting ([`Delivery::Newest`]).
    pub superseded: u64,
    pub last_error: String,
}

struct InputCore {
    name: String,
    stats: InputStats,
    throttle: Throttle,
}

impl InputCore {
    fn new(name: String) -> InputCore {
        InputCore { name, stats: InputStats::default(), throttle: Throttle::new(WARN_EVERY) }
    }

    fn undecodable(&mut self, e: impl std::fmt::Debug) {
        self.stats.undecodable += 1;
        self.stats.last_error = format!("undecodable {} message: {e:?}", self.name);
        self.throttle.warn(&self.stats.last_error);
    }

    fn refused(&mut self, e: String) {
        self.stats.refused += 1;
        self.throttle.warn(&format!("input ignored: {e}"));
        self.stats.last_error = e;
    }
}

trait Input<A> {
    fn core(&self) -> &InputCore;
    /// Reads everything waiting, calling the handler.
    fn ready(&mut self, app: &mut A, ctx: &mut Ctx);
}

type MsgHandler<A, M> = Box<dyn FnMut(&mut A, M, &mut Ctx) -> Result<(), String>>;

struct SubInput<A, M: RosMessage> {
    core: InputCore,
    sub: Subscription<M>,
    delivery: Delivery,
    handler: MsgHandler<A, M>,
}

impl<A, M: RosMessage> Input<A> for SubInput<A, M> {
    fn core(&self) -> &InputCore {
        &self.core
    }

    fn ready(&mut self, app: &mut A, ctx: &mut Ctx) {
        let mut newest = None;
        loop {
            match self.sub.take() {
                Ok(Some((m, _))) => {
                    self.core.stats.received += 1;
                    match self.delivery {
                        Delivery::Each => {
                            ctx.refresh();
                            if let Err(e) = (self.handler)(app, m, ctx) {
                                self.core.refused(e);
                            }
                        }
                        Delivery::Newest => {
                            if newest.replace(m).is_some() {
                                self.core.stats.superseded += 1;
                            }
                        }
                    }
                }
                Ok(None) => break,
                Err(e) => self.core.undecodable(e),
            }
        }
        if let Some(m) = newest {
            ctx.refresh();
            if let Err(e) = (self.handler)(app, m, ctx) {
                self.core.refused(e);
            }
        }
    }
}

/// Takes a request with its id and the server to answer through.
type RequestHandler<A, S> =
    Box<dyn FnMut(&mut A, RmwRequestId, <S as RosService>::Request, &Server<<S as RosService>::Request, <S as RosService>::Response>, &mut Ctx)>;

struct ServerInput<A, S: RosService> {
    core: InputCore,
    server: Rc<Server<S::Request, S::Response>>,
    handler: RequestHandler<A, S>,
}

impl<A, S: RosService> Input<A> for ServerInput<A, S> {
    fn core(&self) -> &InputCore {
        &self.core
    }

    fn ready(&mut self, app: &mut A, ctx: &mut Ctx) {
        loop {
            match self.server.receive_request() {
                Ok(Some((id, req))) => {
                    self.core.stats.received += 1;
                    ctx.refresh();
                    (self.handler)(app, id, req, &self.server, ctx);
                }
                Ok(None) => break,
                Err(e) => self.core.undecodable(e),
            }
        }
    }
}

/// Takes a reply with the id of the request it answers.
type ReplyHandler<A, S> = Box<dyn FnMut(&mut A, RmwRequestId, <S as RosService>::Response, &mut Ctx)>;

struct ClientInput<A, S: RosService> {
    core: InputCore,
    client: Rc<Client<S::Request, S::Response>>,
    handler: ReplyHandler<A, S>,
}

impl<A, S: RosService> Input<A> for ClientInput<A, S> {
    fn core(&self) -> &InputCore {
        &self.core
    }

    fn ready(&mut self, app: &mut A, ctx: &mut Ctx) {
        loop {
            match self.client.receive_response() {
                Ok(Some((id, resp))) => {
                    self.core.stats.received += 1;
                    ctx.refresh();
                    (self.handler)(app, id, resp, ctx);
                }
                Ok(None) => break,
                Err(e) => self.core.undecodable(e),
            }
        }
    }
}

type FdsFn<A> = Box<dyn Fn(&A) -> Vec<RawFd>>;
type IoHandler<A> = Box<dyn FnMut(&mut A, &mut Ctx) -> bool>;

struct IoSource<A> {
    name: String,
    fds: FdsFn<A>,
    handler: IoHandler<A>,
    registered: Vec<(RawFd, Token)>,
    more: bool,
}

/// How long an answered request id is remembered as such, s ([`Executor::serve`]).
pub const RESENT_KEEP_S: f64 = 60.0;
/// At most this many answers are remembered per service.
const RESENT_KEEP_MAX: usize = 256;

type TimerHandler<A> = Box<dyn FnMut(&mut A, &mut Ctx)>;
type ParamsHandler<A, P> = Box<dyn FnMut(&mut A, P, &mut Ctx)>;

struct Timer<A> {
    base: TimeBase,
    period_ns: i64,
    next_ns: i64,
    handler: TimerHandler<A>,
}

/// What a token stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    Input(usize),
    Io(usize),
    Free,
}

type DiagBuilder<A> = Box<dyn FnMut(&mut A, &mut Ctx) -> Vec<DiagnosticStatus>>;

struct Diagnostics<A> {
    publisher: Publisher<DiagnosticArray>,
    build: DiagBuilder<A>,
    timer: usize,
}

/// The event loop of one node with app state `A` and parameters `P`; see the module docs.
pub struct Executor<A, P: NodeParams> {
    poll: Poll,
    /// Kept alive with the poll it is registered in (the node holds a clone to wake it).
    _waker: Arc<Waker>,
    signals: mio1::net::UnixStream,
    targets: Vec<Target>,
    inputs: Vec<Box<dyn Input<A>>>,
    io: Vec<IoSource<A>>,
    timers: Vec<Timer<A>>,
    on_params: Option<ParamsHandler<A, P>>,
    after_inputs: Option<TimerHandler<A>>,
    diagnostics: Option<Diagnostics<A>>,
    params: ParamWatch<P>,
    clock: Clock,
    shutdown: Arc<AtomicBool>,
    epoch: Instant,
    name: String,
    fqn: String,
}

impl<A: 'static, P: NodeParams> Executor<A, P> {
    /// An executor for `node`: the node's parameter changes, `/clock` and shutdown requests
    /// wake it from now on.
    pub fn new(node: &mut RosNode<P>) -> anyhow::Result<Executor<A, P>> {
        let poll = Poll::new().context("cannot create the event poll")?;
        let waker = Arc::new(Waker::new(poll.registry(), WAKER).context("cannot create the event loop's waker")?);
        let (rx, tx) = std::os::unix::net::UnixStream::pair().context("cannot create the signal pipe")?;
        rx.set_nonblocking(true).context("signal pipe")?;
        tx.set_nonblocking(true).context("signal pipe")?;
        let tx = tx.into_raw_fd();
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::low_level::pipe::register_raw(sig, tx).context("cannot install the signal handlers")?;
        }
        let mut signals = mio1::net::UnixStream::from_std(rx);
        poll.registry().register(&mut signals, SIGNALS, Interest::READABLE).context("signal pipe")?;
        node.set_waker(waker.clone());
        Ok(Executor {
            poll,
            _waker: waker,
            signals,
            targets: Vec::new(),
            inputs: Vec::new(),
            io: Vec::new(),
            timers: Vec::new(),
            on_params: None,
            after_inputs: None,
            diagnostics: None,
            params: node.param_watch(),
            clock: node.clock().clone(),
            shutdown: node.shutdown_flag(),
            epoch: Instant::now(),
            name: node.name().to_owned(),
            fqn: node.fully_qualified_name(),
        })
    }

    fn token(&mut self, t: Target) -> Token {
        match self.targets.iter().position(|x| *x == Target::Free) {
            Some(i) => {
                self.targets[i] = t;
                Token(i)
            }
            None => {
                self.targets.push(t);
                Token(self.targets.len() - 1)
            }
        }
    }

    /// Calls `handler` for each message on `topic` (see [`Delivery`]). A handler's error is
    /// counted, kept as the input's last error and logged (rate-limited) as `input ignored: ...`.
    pub fn subscribe<M, E, F>(&mut self, node: &mut RosNode<P>, topic: &names::Topic, delivery: Delivery, mut handler: F) -> anyhow::Result<()>
    where
        M: RosMessage,
        E: Display,
        F: FnMut(&mut A, M, &mut Ctx) -> Result<(), E> + 'static,
    {
        let mut sub = node.subscription::<M>(topic)?;
        let token = self.token(Target::Input(self.inputs.len()));
        self.poll.registry().register(&mut sub, token, Interest::READABLE).with_context(|| format!("cannot wait on {}", topic.name))?;
        self.inputs.push(Box::new(SubInput {
            core: InputCore::new(topic.name.to_owned()),
            sub,
            delivery,
            handler: Box::new(move |a, m, c| handler(a, m, c).map_err(|e| e.to_string())),
        }));
        Ok(())
    }

    fn add_server<S: RosService>(
        &mut self,
        node: &mut RosNode<P>,
        service: &names::Service,
        handler: RequestHandler<A, S>,
    ) -> anyhow::Result<Rc<Server<S::Request, S::Response>>> {
        if S::TYPE_NAME != service.type_name {
            return Err(anyhow!("service {}: is {}, not {}", service.name, service.type_name, S::TYPE_NAME));
        }
        let service = service.name;
        let mut server = node.server::<S>(service)?;
        let token = self.token(Target::Input(self.inputs.len()));
        self.poll.registry().register(&mut server, token, Interest::READABLE).with_context(|| format!("cannot wait on {service}"))?;
        let server = Rc::new(server);
        self.inputs.push(Box::new(ServerInput::<A, S> { core: InputCore::new(service.to_owned()), server: server.clone(), handler }));
        Ok(server)
    }

    /// Serves `service`: `handler` answers each request at once. A request id answered within
    /// [`RESENT_KEEP_S`] is a resend (a Cyclone DDS client sends a request again until it hears
    /// the reply, which DDS may have dropped before the reply writer matched): it gets the same
    /// answer again without running `handler` twice, so that `supervisor/abort` aborts once.
    pub fn serve<S, F>(&mut self, node: &mut RosNode<P>, service: &names::Service, mut handler: F) -> anyhow::Result<()>
    where
        S: RosService,
        F: FnMut(&mut A, S::Request, &mut Ctx) -> S::Response + 'static,
    {
        let name = service.name;
        let mut answered: VecDeque<(RmwRequestId, i64, S::Response)> = VecDeque::new();
        self.add_server::<S>(
            node,
            service,
            Box::new(move |a, id, req, server, c| {
                let keep_ns = (RESENT_KEEP_S * 1e9) as i64;
                while answered.front().is_some_and(|(_, t, _)| c.now_ns - *t > keep_ns) || answered.len() > RESENT_KEEP_MAX {
                    answered.pop_front();
                }
                let resp = match answered.iter().find(|(i, _, _)| *i == id) {
                    Some((_, _, r)) => {
                        debug!("{name}: request {id:?} again: the same answer, not run twice");
                        r.clone()
                    }
                    None => {
                        let r = handler(a, req, c);
                        answered.push_back((id, c.now_ns, r.clone()));
                        r
                    }
                };
                if let Err(e) = server.send_response(id, resp) {
                    warn!("{name}: cannot send the response: {e:?}");
                }
            }),
        )?;
        Ok(())
    }

    /// Serves `service` with answers that come later (after a reply from the vehicle):
    /// `handler` takes each request with its id; answer through the returned server.
    pub fn serve_deferred<S, F>(&mut self, node: &mut RosNode<P>, service: &names::Service, handler: F) -> anyhow::Result<Rc<Server<S::Request, S::Response>>>
    where
        S: RosService,
        F: FnMut(&mut A, RmwRequestId, S::Request, &mut Ctx) + 'static,
    {
        let mut handler = handler;
        self.add_server::<S>(node, service, Box::new(move |a, id, req, _, c| handler(a, id, req, c)))
    }

    /// A client of the service `name` (of type `S`; another node's, such as its
    /// `set_parameters`): the app sends requests through the returned client (`send_request`
    /// gives each its id) and `handler` takes each reply with the id of the request it answers.
    /// A reply may never come (the server is not there, or the request went out before the two
    /// matched): the app decides when to send again.
    pub fn client<S, F>(&mut self, node: &mut RosNode<P>, name: &str, handler: F) -> anyhow::Result<Rc<Client<S::Request, S::Response>>>
    where
        S: RosService,
        F: FnMut(&mut A, RmwRequestId, S::Response, &mut Ctx) + 'static,
    {
        let mut client = node.client::<S>(name)?;
        let token = self.token(Target::Input(self.inputs.len()));
        self.poll.registry().register(&mut client, token, Interest::READABLE).with_context(|| format!("cannot wait on replies of {name}"))?;
        let client = Rc::new(client);
        self.inputs.push(Box::new(ClientInput::<A, S> {
            core: InputCore::new(format!("{name} (replies)")),
            client: client.clone(),
            handler: Box::new(handler),
        }));
        Ok(client)
    }

    /// Calls `handler` whenever one of the file descriptors `fds(app)` is readable (a socket, a
    /// serial port). `fds` is asked again after every turn of the loop, so descriptors may come
    /// and go (TCP clients). The handler reads until the descriptors would block, or returns
    /// true to be called again at once (it stopped early, with data left).
    pub fn io(&mut self, name: &str, fds: impl Fn(&A) -> Vec<RawFd> + 'static, handler: impl FnMut(&mut A, &mut Ctx) -> bool + 'static) {
        self.io.push(IoSource { name: name.to_owned(), fds: Box::new(fds), handler: Box::new(handler), registered: Vec::new(), more: true });
    }

    /// A timer firing every `period` on `base`, first one period from the start of
    /// [`Executor::run`]. A zero period fires on every turn of the loop (which then never
    /// sleeps). A late timer fires once and keeps its phase when it can; it never bursts.
    pub fn timer(&mut self, base: TimeBase, period: Duration, handler: impl FnMut(&mut A, &mut Ctx) + 'static) -> TimerId {
        self.timers.push(Timer { base, period_ns: period.as_nanos().min(i64::MAX as u128) as i64, next_ns: i64::MIN, handler: Box::new(handler) });
        TimerId(self.timers.len() - 1)
    }

    /// Calls `handler` with the new parameters after a `set_parameters` request changed them.
    pub fn on_params(&mut self, handler: impl FnMut(&mut A, P, &mut Ctx) + 'static) {
        self.on_params = Some(Box::new(handler));
    }

    /// Calls `handler` once after the inputs that woke the loop were all taken (before the
    /// timers): where a node does the work on the newest of a batch of inputs (perception
    /// holds the newest frame while it takes the waiting ones, then runs the model once).
    pub fn after_inputs(&mut self, handler: impl FnMut(&mut A, &mut Ctx) + 'static) {
        self.after_inputs = Some(Box::new(handler));
    }

    /// Publishes `/diagnostics` every `period_s` of wall time: the statuses `build` gives, then
    /// one `<node>: subscriptions` status with every input's counts, and once the DDS crates
    /// have logged, a `<node>: DDS log` status with their lines (logged, held back).
    /// Its period can change like any timer's through the returned id.
    pub fn diagnostics(
        &mut self,
        node: &mut RosNode<P>,
        period_s: f64,
        build: impl FnMut(&mut A, &mut Ctx) -> Vec<DiagnosticStatus> + 'static,
    ) -> anyhow::Result<TimerId> {
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(anyhow!("diagnostics period {period_s} s: expected a positive number"));
        }
        let publisher = node.diagnostics_publisher()?;
        let timer = self.timer(TimeBase::Wall, Duration::from_secs_f64(period_s), |_, _| {}).0;
        self.diagnostics = Some(Diagnostics { publisher, build: Box::new(build), timer });
        Ok(TimerId(timer))
    }

    /// The status of every subscription and service: counts and the last error.
    pub fn inputs_status(&self) -> DiagnosticStatus {
        let mut values = Vec::new();
        let mut level = DiagnosticStatus::OK;
        let mut last = String::new();
        for i in &self.inputs {
            let c = i.core();
            let s = &c.stats;
            values.push(diagnostics::kv(&format!("{}: received", c.name), s.received.to_string()));
            if s.undecodable > 0 || s.refused > 0 {
                level = DiagnosticStatus::WARN;
                values.push(diagnostics::kv(&format!("{}: undecodable", c.name), s.undecodable.to_string()));
                values.push(diagnostics::kv(&format!("{}: refused", c.name), s.refused.to_string()));
            }
            if s.superseded > 0 {
                values.push(diagnostics::kv(&format!("{}: superseded", c.name), s.superseded.to_string()));
            }
            if !s.last_error.is_empty() {
                last.clone_from(&s.last_error);
            }
        }
        values.push(diagnostics::kv("last error", last));
        DiagnosticStatus {
            level,
            name: format!("{}: subscriptions", self.name),
            message: format!("{} inputs", self.inputs.len()),
            hardware_id: self.fqn.clone(),
            values,
        }
    }

    /// The DDS crates' log lines per module, rate-limited by the logger
    /// (`logging::DDS_LINE_EVERY`): WARN once some were held back.
    fn dds_log_status(&self) -> Option<DiagnosticStatus> {
        let lines = crate::logging::dds_lines();
        if lines.is_empty() {
            return None;
        }
        let held: u64 = lines.iter().map(|(_, n)| n.held_back).sum();
        let mut values = Vec::new();
        for (module, n) in &lines {
            values.push(diagnostics::kv(&format!("{module}: lines"), n.logged.to_string()));
            values.push(diagnostics::kv(&format!("{module}: held back"), n.held_back.to_string()));
        }
        Some(DiagnosticStatus {
            level: if held > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
            name: format!("{}: DDS log", self.name),
            message: format!("{held} lines held back (at most one per {} s per module)", crate::logging::DDS_LINE_EVERY.as_secs()),
            hardware_id: self.fqn.clone(),
            values,
        })
    }

    fn wall_ns(&self) -> i64 {
        self.epoch.elapsed().as_nanos().min(i64::MAX as u128) as i64
    }

    fn timer_now(&self, base: TimeBase) -> i64 {
        match base {
            TimeBase::Node => self.clock.now_nanos(),
            TimeBase::Wall => self.wall_ns(),
        }
    }

    /// How long the poll may sleep: until the next timer deadline it can see coming. Node-clock
    /// timers under sim time are checked whenever `/clock` moves, so they set no deadline.
    fn timeout(&self) -> Option<Duration> {
        if self.io.iter().any(|s| s.more) {
            return Some(Duration::ZERO);
        }
        let mut best: Option<i64> = None;
        for t in &self.timers {
            if t.base == TimeBase::Node && self.clock.is_simulated() {
                if t.next_ns <= self.clock.now_nanos() {
                    return Some(Duration::ZERO);
                }
                continue;
            }
            // at most a period: a deadline further away means the clock went back (fire_timers)
            let left = (t.next_ns - self.timer_now(t.base)).clamp(0, t.period_ns);
            best = Some(best.map_or(left, |b| b.min(left)));
        }
        best.map(|ns| Duration::from_nanos(ns as u64))
    }

    fn sync_io(&mut self, app: &A) -> anyhow::Result<()> {
        for i in 0..self.io.len() {
            let want = (self.io[i].fds)(app);
            let had = std::mem::take(&mut self.io[i].registered);
            let mut keep = Vec::with_capacity(want.len());
            for (fd, token) in had {
                if want.contains(&fd) {
                    keep.push((fd, token));
                } else {
                    // A descriptor that was closed has already left the poll; one still open is taken out.
                    let _ = self.poll.registry().deregister(&mut SourceFd(&fd));
                    self.targets[token.0] = Target::Free;
                }
            }
            for fd in want {
                if !keep.iter().any(|(f, _)| *f == fd) {
                    let token = self.token(Target::Io(i));
                    self.poll
                        .registry()
                        .register(&mut SourceFd(&fd), token, Interest::READABLE)
                        .with_context(|| format!("cannot wait on {} (descriptor {fd})", self.io[i].name))?;
                    keep.push((fd, token));
                    // Data may have arrived before the registration: read once.
                    self.io[i].more = true;
                }
            }
            self.io[i].registered = keep;
        }
        Ok(())
    }

    fn drain_signals(&mut self) {
        let mut buf = [0u8; 64];
        while matches!(self.signals.read(&mut buf), Ok(n) if n > 0) {}
    }

    fn fire_timers(&mut self, app: &mut A, ctx: &mut Ctx) {
        for i in 0..self.timers.len() {
            let now = self.timer_now(self.timers[i].base);
            let t = &mut self.timers[i];
            if now < t.next_ns {
                // a deadline more than a period ahead: the clock went back (a restarted simulation
                // under sim time, a stepped system clock), and the timer restarts from now rather
                // than stand still until the clock passes the old run's time again
                if t.next_ns - now > t.period_ns {
                    t.next_ns = now.saturating_add(t.period_ns);
                }
                continue;
            }
            t.next_ns = if t.next_ns.saturating_add(t.period_ns) <= now { now.saturating_add(t.period_ns) } else { t.next_ns + t.period_ns };
            ctx.refresh();
            if self.diagnostics.as_ref().is_some_and(|d| d.timer == i) {
                self.publish_diagnostics(app, ctx);
            } else {
                (self.timers[i].handler)(app, ctx);
            }
        }
    }

    fn publish_diagnostics(&mut self, app: &mut A, ctx: &mut Ctx) {
        let inputs = (!self.inputs.is_empty()).then(|| self.inputs_status());
        let dds_log = self.dds_log_status();
        let Some(d) = self.diagnostics.as_mut() else { return };
        let mut statuses = (d.build)(app, ctx);
        statuses.extend(inputs);
        statuses.extend(dds_log);
        if let Err(e) = d.publisher.publish(diagnostics::array(ctx.now(), statuses)) {
            warn!("publish on /diagnostics: {e:?}");
        }
    }

    fn apply(&mut self, ctx: &mut Ctx) {
        for (TimerId(i), p) in ctx.periods.drain(..) {
            if let Some(t) = self.timers.get_mut(i) {
                let p = p.as_nanos().min(i64::MAX as u128) as i64;
                t.next_ns = t.next_ns - t.period_ns + p;
                t.period_ns = p;
            }
        }
        for (TimerId(i), at) in ctx.deadlines.drain(..) {
            if let Some(t) = self.timers.get_mut(i) {
                t.next_ns = t.next_ns.min(at);
            }
        }
        if ctx.stop {
            self.shutdown.store(true, Ordering::Release);
        }
    }

    /// Runs the loop until SIGINT/SIGTERM or a handler's [`Ctx::stop`]. Everything waiting
    /// before the start is handled first.
    pub fn run(mut self, app: &mut A) -> anyhow::Result<()> {
        let mut ctx = Ctx::new(self.clock.clone());
        for t in &mut self.timers {
            t.next_ns = match t.base {
                TimeBase::Node => self.clock.now_nanos(),
                TimeBase::Wall => self.epoch.elapsed().as_nanos() as i64,
            }
            .saturating_add(t.period_ns);
        }
        for i in &mut self.inputs {
            i.ready(app, &mut ctx);
        }
        if let Some(h) = self.after_inputs.as_mut() {
            h(app, &mut ctx);
        }
        let mut events = Events::with_capacity(EVENTS_CAPACITY);
        let mut ready: Vec<Target> = Vec::with_capacity(EVENTS_CAPACITY);
        while !self.shutdown.load(Ordering::Acquire) {
            self.sync_io(app)?;
            let timeout = self.timeout();
            match self.poll.poll(&mut events, timeout) {
                Ok(()) => {}
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => return Err(anyhow!("the event poll failed: {e}")),
            }
            ready.clear();
            for ev in events.iter() {
                match ev.token() {
                    SIGNALS => self.drain_signals(),
                    WAKER => {}
                    Token(t) => {
                        if let Some(&target) = self.targets.get(t) {
                            if !ready.contains(&target) {
                                ready.push(target);
                            }
                        }
                    }
                }
            }
            if self.shutdown.load(Ordering::Acquire) {
                break;
            }
            if let Some(p) = self.params.changed() {
                if let Some(h) = self.on_params.as_mut() {
                    ctx.refresh();
                    h(app, p, &mut ctx);
                }
            }
            for (i, s) in self.io.iter_mut().enumerate() {
                if s.more && !ready.contains(&Target::Io(i)) {
                    ready.push(Target::Io(i));
                }
            }
            for target in ready.drain(..) {
                match target {
                    Target::Input(i) => self.inputs[i].ready(app, &mut ctx),
                    Target::Io(i) => {
                        ctx.refresh();
                        let s = &mut self.io[i];
                        s.more = (s.handler)(app, &mut ctx);
                    }
                    Target::Free => {}
                }
            }
            if let Some(h) = self.after_inputs.as_mut() {
                ctx.refresh();
                h(app, &mut ctx);
            }
            self.fire_timers(app, &mut ctx);
            self.apply(&mut ctx);
        }
        Ok(())
    }
}
