//! `talker`: publishes `chatter` (std_msgs/String) at `rate_hz`. See the crate docs.
use std::time::Duration;

use anyhow::Context;
use log::info;
use plume_demo::{compose, done, TalkerParams};
use plume_interfaces::std_msgs::String as StringMsg;
use plume_runtime::{diagnostics::RateMonitor, names, publish, qos, Executor, Publisher, RosNode, TimeBase};

const CHATTER: names::Topic = names::Topic { name: "chatter", type_name: "std_msgs/msg/String", qos: qos::RELIABLE };

struct App {
    p: TalkerParams,
    chatter: Publisher<StringMsg>,
    rate: RateMonitor,
    sent: u64,
}

fn monitor(name: &str, rate_hz: f64) -> RateMonitor {
    RateMonitor::new(format!("{name}: chatter rate"), rate_hz * 0.8, rate_hz * 1.2, 5.0)
}

/// `node` outlives the publishers and subscriptions made from it (locals drop first), so
/// the participant is removed last.
fn run(mut node: RosNode<TalkerParams>) -> anyhow::Result<()> {
    let p = node.params();
    let name = node.name().to_owned();
    let fqn = node.fully_qualified_name();
    let mut ex = Executor::<App, TalkerParams>::new(&mut node)?;
    let tick = ex.timer(TimeBase::Node, Duration::from_secs_f64(1.0 / p.rate_hz), |a: &mut App, ctx| {
        let text = compose(&a.p, a.sent);
        info!("Publishing: '{text}'");
        publish(&a.chatter, StringMsg { data: text }, "chatter");
        a.sent += 1;
        a.rate.tick(ctx.now_ns);
        if done(a.p.max_count, a.sent) {
            info!("stopping after {} messages", a.sent);
            ctx.stop();
        }
    });
    let diag = ex.diagnostics(&mut node, p.diagnostics.period_s, move |a: &mut App, ctx| vec![a.rate.status(ctx.now_ns, &fqn)])?;
    ex.on_params(move |a: &mut App, np: TalkerParams, ctx| {
        info!("now rate_hz={} message={:?}", np.rate_hz, np.message);
        a.rate = monitor(&name, np.rate_hz);
        ctx.set_period(tick, Duration::from_secs_f64(1.0 / np.rate_hz));
        ctx.set_period(diag, Duration::from_secs_f64(np.diagnostics.period_s));
        a.p = np;
    });
    let mut app = App { rate: monitor(node.name(), p.rate_hz), chatter: node.publisher::<StringMsg>(&CHATTER)?, p, sent: 0 };
    ex.run(&mut app)
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("talker", || run(RosNode::from_env("talker").context("talker")?))
}
