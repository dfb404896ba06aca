//! The executor against real DDS: a second node in the same process publishes, calls services
//! and publishes `/clock`; the node under test reacts through its handlers. Starts DDS
//! participants, so it runs only inside a private network namespace (scripts/test.sh makes
//! one). Each test has its own namespace, so tests running side by side do not hear each other.
use std::net::UdpSocket;
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::rosgraph_msgs::Clock as ClockMsg;
use plume_interfaces::std_msgs::Float64;
use plume_interfaces::std_srvs::{Trigger, TriggerRequest, TriggerResponse};
use plume_runtime::{args::RosArgs, names, qos, Ctx, Delivery, Executor, NodeParams, ParamSpec, RosNode, TimeBase};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct NoParams {}

impl NodeParams for NoParams {
    fn specs() -> Vec<ParamSpec> {
        Vec::new()
    }
}

const NUMBERS: names::Topic = names::Topic { name: "numbers", type_name: "std_msgs/msg/Float64", qos: qos::RELIABLE };
const POKE: names::Service = names::Service { name: "~/poke", type_name: "std_srvs/srv/Trigger" };
/// Longest any test may run before its own timer stops it.
const GIVE_UP: Duration = Duration::from_secs(20);

fn assert_isolated() {
    let dev = std::fs::read_to_string("/proc/net/dev").expect("/proc/net/dev");
    let ifaces: Vec<&str> = dev.lines().skip(2).filter_map(|l| l.split(':').next()).map(str::trim).collect();
    assert_eq!(ifaces, ["lo"], "DDS tests must run in a private network namespace; use scripts/test.sh");
}

fn node(ns: &str, name: &str, extra: &[&str]) -> RosNode<NoParams> {
    std::env::set_var("ROS_LOCALHOST_ONLY", "1");
    let ns_arg = format!("__ns:=/{ns}");
    let mut args = vec!["--ros-args", "-r", &ns_arg];
    args.extend_from_slice(extra);
    RosNode::new(name, RosArgs::parse(args).unwrap()).unwrap()
}

#[test]
fn a_topic_or_service_of_another_type_is_refused() {
    let mut n = node("ex_types", "wrong", &[]);
    let e = n.publisher::<Float64>(&names::SUPERVISOR_STATE).err().expect("refused").to_string();
    assert_eq!(e, "topic supervisor/state: carries plume_msgs/msg/MissionState, not std_msgs/msg/Float64");
    let e = n.subscription::<Float64>(&names::CLOCK).err().expect("refused").to_string();
    assert!(e.contains("carries rosgraph_msgs/msg/Clock"), "{e}");
    let mut ex = Executor::<u32, NoParams>::new(&mut n).unwrap();
    let e = ex.serve::<Trigger, _>(&mut n, &names::SRV_CONTROLLER_SELECT, |_, _, _| Default::default()).expect_err("refused").to_string();
    assert_eq!(e, "service controller/select: is plume_msgs/srv/SelectController, not std_srvs/srv/Trigger");
}

/// Publishes 0, 1, 2, ... on `numbers` every `every` until `done`.
fn count_up(ns: &'static str, every: Duration, done: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut driver = node(ns, "driver", &[]);
        let p = driver.publisher::<Float64>(&NUMBERS).unwrap();
        let mut k = 0.0;
        while !done.load(Ordering::Acquire) {
            p.publish(Float64 { data: k }).unwrap();
            k += 1.0;
            std::thread::sleep(every);
        }
    })
}

#[derive(Default)]
struct Seen {
    values: Vec<f64>,
    stamps_ns: Vec<i64>,
}

#[test]
fn every_message_reaches_its_handler_in_order() {
    assert_isolated();
    let done = Arc::new(AtomicBool::new(false));
    let driver = count_up("ex_each", Duration::from_millis(5), done.clone());
    let mut n = node("ex_each", "under_test", &[]);
    let mut ex = Executor::<Seen, NoParams>::new(&mut n).unwrap();
    ex.subscribe(&mut n, &NUMBERS, Delivery::Each, |s: &mut Seen, m: Float64, ctx: &mut Ctx| {
        s.values.push(m.data);
        if s.values.len() == 200 {
            ctx.stop();
        }
        Ok::<_, String>(())
    })
    .unwrap();
    ex.timer(TimeBase::Wall, GIVE_UP, |_, ctx| ctx.stop());
    let mut seen = Seen::default();
    ex.run(&mut seen).unwrap();
    done.store(true, Ordering::Release);
    driver.join().unwrap();
    assert_eq!(seen.values.len(), 200, "stopped by the give-up timer");
    // Reliable: once matched, no gaps and no reordering.
    assert!(seen.values.windows(2).all(|w| w[1] == w[0] + 1.0), "{:?}", seen.values);
}

#[test]
fn newest_delivery_skips_what_a_slow_handler_missed() {
    assert_isolated();
    let done = Arc::new(AtomicBool::new(false));
    let driver = count_up("ex_newest", Duration::from_millis(2), done.clone());
    let mut n = node("ex_newest", "under_test", &[]);
    let mut ex = Executor::<Seen, NoParams>::new(&mut n).unwrap();
    ex.subscribe(&mut n, &NUMBERS, Delivery::Newest, |s: &mut Seen, m: Float64, ctx: &mut Ctx| {
        s.values.push(m.data);
        // Work that takes longer than the input period, as inference does.
        std::thread::sleep(Duration::from_millis(40));
        if s.values.len() == 10 {
            ctx.stop();
        }
        Ok::<_, String>(())
    })
    .unwrap();
    ex.timer(TimeBase::Wall, GIVE_UP, |_, ctx| ctx.stop());
    let mut seen = Seen::default();
    ex.run(&mut seen).unwrap();
    done.store(true, Ordering::Release);
    driver.join().unwrap();
    assert_eq!(seen.values.len(), 10);
    assert!(seen.values.windows(2).all(|w| w[1] > w[0]), "{:?}", seen.values);
    // About 20 messages arrive during each 40 ms call: the handler sees jumps, not each one.
    let jumps = seen.values.windows(2).filter(|w| w[1] - w[0] > 3.0).count();
    assert!(jumps >= 5, "{:?}", seen.values);
}

#[test]
fn a_service_request_is_answered_by_its_handler() {
    assert_isolated();
    let mut n = node("ex_srv", "under_test", &[]);
    let mut ex = Executor::<u32, NoParams>::new(&mut n).unwrap();
    ex.serve::<Trigger, _>(&mut n, &POKE, |calls: &mut u32, _req, _| {
        *calls += 1;
        TriggerResponse { success: true, message: format!("call {calls}") }
    })
    .unwrap();
    // The server runs until the caller has its answer: a reply DDS drops (sent before the reply
    // writer matched the caller's reader) is asked for again, and must find the server there.
    let answered = Arc::new(AtomicBool::new(false));
    let done = answered.clone();
    ex.timer(TimeBase::Wall, Duration::from_millis(20), move |_, ctx| {
        if done.load(Ordering::Acquire) {
            ctx.stop();
        }
    });
    ex.timer(TimeBase::Wall, GIVE_UP, |_, ctx| ctx.stop());
    let caller = std::thread::spawn(move || {
        let mut driver = node("ex_srv", "driver", &[]);
        let client = driver.client::<Trigger>("/ex_srv/under_test/poke").unwrap();
        let r = smol::block_on(async {
            // A request or reply sent before discovery has matched both ways is lost: ask again.
            for _ in 0..10 {
                let attempt = futures::future::select(
                    Box::pin(client.async_call_service(TriggerRequest::default())),
                    Box::pin(smol::Timer::after(Duration::from_secs(2))),
                )
                .await;
                if let futures::future::Either::Left((r, _)) = attempt {
                    return r.expect("service call");
                }
            }
            panic!("no answer in 10 tries");
        });
        answered.store(true, Ordering::Release);
        r
    });
    let mut calls = 0;
    ex.run(&mut calls).unwrap();
    let r = caller.join().unwrap();
    // Each request that reached the server was handled once; the answer is the last handling's.
    assert!(r.success && r.message == format!("call {calls}"), "{r:?} after {calls} calls");
    assert!(calls >= 1);
}

#[test]
fn a_readable_socket_wakes_the_loop_and_descriptors_follow_the_app() {
    assert_isolated();
    let mut n = node("ex_io", "under_test", &[]);
    struct App {
        sock: UdpSocket,
        got: Vec<Vec<u8>>,
    }
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_nonblocking(true).unwrap();
    let to = sock.local_addr().unwrap();
    let mut ex = Executor::<App, NoParams>::new(&mut n).unwrap();
    ex.io(
        "test socket",
        |a: &App| vec![a.sock.as_raw_fd()],
        |a: &mut App, ctx| {
            let mut buf = [0u8; 64];
            while let Ok(k) = a.sock.recv(&mut buf) {
                a.got.push(buf[..k].to_vec());
            }
            if a.got.len() == 3 {
                ctx.stop();
            }
            false
        },
    );
    ex.timer(TimeBase::Wall, GIVE_UP, |_, ctx| ctx.stop());
    let sender = std::thread::spawn(move || {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        for k in 0..3u8 {
            std::thread::sleep(Duration::from_millis(200));
            s.send_to(&[k; 4], to).unwrap();
        }
    });
    let mut app = App { sock, got: Vec::new() };
    ex.run(&mut app).unwrap();
    sender.join().unwrap();
    assert_eq!(app.got, vec![vec![0; 4], vec![1; 4], vec![2; 4]]);
}

#[test]
fn node_clock_timers_follow_clock_under_sim_time_and_go_on_after_it_goes_back() {
    // one test for both (/clock is one topic for every namespace: two tests publishing it side
    // by side would each hear the other's)
    assert_isolated();
    let mut n = node("ex_clock", "under_test", &["-p", "use_sim_time:=true"]);
    let mut ex = Executor::<Seen, NoParams>::new(&mut n).unwrap();
    ex.timer(TimeBase::Node, Duration::from_millis(500), |s: &mut Seen, ctx| s.stamps_ns.push(ctx.now_ns));
    ex.timer(TimeBase::Wall, Duration::from_secs(7), |_, ctx| ctx.stop());
    let clock = std::thread::spawn(|| {
        let mut driver = node("ex_clock", "driver", &[]);
        let p = driver.publisher::<ClockMsg>(&names::CLOCK).unwrap();
        // Discovery first, then 2 s of sim time in 0.4 s of wall time, then the clock stops;
        // 1 s later a restarted simulation: 1 s to 3 s the same way.
        std::thread::sleep(Duration::from_secs(2));
        for start in [10_000_000_000, 1_000_000_000] {
            for k in 0..=20 {
                p.publish(ClockMsg { clock: Time::from_nanos(start + k * 100_000_000) }).unwrap();
                std::thread::sleep(Duration::from_millis(20));
            }
            std::thread::sleep(Duration::from_secs(1));
        }
    });
    let mut seen = Seen::default();
    ex.run(&mut seen).unwrap();
    clock.join().unwrap();
    // Fired on sim time only: stamps from /clock, half a second of it apart, and nothing while
    // the clock stood still (a wall timer would have fired about 14 times); after the clock went
    // back, at the same period in the new run (not only once it passed 12 s again).
    let s: Vec<f64> = seen.stamps_ns.iter().map(|t| *t as f64 * 1e-9).collect();
    let first: Vec<f64> = s.iter().copied().filter(|t| (10.0..=12.0).contains(t)).collect();
    let then: Vec<f64> = s.iter().copied().filter(|t| (1.0..=3.0).contains(t)).collect();
    assert_eq!(first.len() + then.len(), s.len(), "{s:?}");
    for run in [&first, &then] {
        assert!((3..=5).contains(&run.len()), "{s:?}");
        assert!(run.windows(2).all(|w| w[1] - w[0] >= 0.49), "{s:?}");
    }
}
