//! `listener`: prints every `chatter` message it hears on stdout. See the crate docs.
use std::{io::Write, time::Duration};

use anyhow::Context;
use log::warn;
use plume_demo::{done, ListenerParams};
use plume_interfaces::std_msgs::String as StringMsg;
use plume_runtime::{names, qos, RosNode};

const CHATTER: names::Topic = names::Topic { name: "chatter", qos: qos::RELIABLE };

/// `node` outlives the publishers and subscriptions made from it (locals drop first), so
/// the participant is removed last.
fn run(mut node: RosNode<ListenerParams>) -> anyhow::Result<()> {
    let chatter = node.subscription::<StringMsg>(&CHATTER)?;
    let max_count = node.params().max_count;
    let mut heard: u64 = 0;
    let mut out = std::io::stdout();
    while !node.is_shutdown() && !done(max_count, heard) {
        match chatter.take() {
            Ok(Some((m, _))) => {
                heard += 1;
                writeln!(out, "I heard: [{}]", m.data).and_then(|_| out.flush()).context("stdout")?;
            }
            Ok(None) => {
                node.sleep(Duration::from_millis(5));
            }
            Err(e) => warn!("dropped a malformed chatter message: {e:?}"),
        }
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("listener", || run(RosNode::from_env("listener").context("listener")?))
}
