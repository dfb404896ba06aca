//! `listener`: prints every `chatter` message it hears on stdout. See the crate docs.
use std::io::Write;

use anyhow::Context;
use plume_demo::{done, ListenerParams};
use plume_interfaces::std_msgs::String as StringMsg;
use plume_runtime::{names, qos, Ctx, Delivery, Executor, RosNode};

const CHATTER: names::Topic = names::Topic { name: "chatter", type_name: "std_msgs/msg/String", qos: qos::RELIABLE };

struct App {
    max_count: i64,
    heard: u64,
}

/// `node` outlives the publishers and subscriptions made from it (locals drop first), so
/// the participant is removed last.
fn run(mut node: RosNode<ListenerParams>) -> anyhow::Result<()> {
    let mut app = App { max_count: node.params().max_count, heard: 0 };
    let mut ex = Executor::<App, ListenerParams>::new(&mut node)?;
    ex.subscribe(&mut node, &CHATTER, Delivery::Each, |a: &mut App, m: StringMsg, ctx: &mut Ctx| {
        if done(a.max_count, a.heard) {
            return Ok(());
        }
        a.heard += 1;
        let mut out = std::io::stdout();
        writeln!(out, "I heard: [{}]", m.data).and_then(|_| out.flush()).context("stdout")?;
        if done(a.max_count, a.heard) {
            ctx.stop();
        }
        Ok::<_, anyhow::Error>(())
    })?;
    ex.run(&mut app)
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("listener", || run(RosNode::from_env("listener").context("listener")?))
}
