//! `talker`: publishes `chatter` (std_msgs/String) at `rate_hz`. See the crate docs.
use std::time::Duration;

use anyhow::Context;
use log::info;
use plume_demo::{compose, done, TalkerParams};
use plume_interfaces::std_msgs::String as StringMsg;
use plume_runtime::{diagnostics, names, qos, RosNode};

const CHATTER: names::Topic = names::Topic { name: "chatter", qos: qos::RELIABLE };

/// `node` outlives the publishers and subscriptions made from it (locals drop first), so
/// the participant is removed last.
fn run(mut node: RosNode<TalkerParams>) -> anyhow::Result<()> {
    let chatter = node.publisher::<StringMsg>(&CHATTER)?;
    let diag = node.diagnostics_publisher()?;
    let mut p = node.params();
    let fqn = node.fully_qualified_name();
    let mut rate = diagnostics::RateMonitor::new(format!("{}: chatter rate", node.name()), p.rate_hz * 0.8, p.rate_hz * 1.2, 5.0);
    let mut sent: u64 = 0;
    let mut next_diag_ns = 0i64;
    while !node.is_shutdown() && !done(p.max_count, sent) {
        if let Some(np) = node.params_changed() {
            info!("now rate_hz={} message={:?}", np.rate_hz, np.message);
            rate = diagnostics::RateMonitor::new(format!("{}: chatter rate", node.name()), np.rate_hz * 0.8, np.rate_hz * 1.2, 5.0);
            p = np;
        }
        let text = compose(&p, sent);
        info!("Publishing: '{text}'");
        chatter.publish(StringMsg { data: text }).map_err(|e| anyhow::anyhow!("publish on chatter: {e:?}"))?;
        sent += 1;
        let now = node.clock().now_nanos();
        rate.tick(now);
        if now >= next_diag_ns {
            let status = rate.status(now, &fqn);
            diag.publish(diagnostics::array(node.clock().now(), vec![status]))
                .map_err(|e| anyhow::anyhow!("publish diagnostics: {e:?}"))?;
            next_diag_ns = now + (p.diagnostics.period_s * 1e9) as i64;
        }
        node.sleep(Duration::from_secs_f64(1.0 / p.rate_hz));
    }
    info!("stopping after {sent} messages");
    Ok(())
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("talker", || run(RosNode::from_env("talker").context("talker")?))
}
