//! plume_controller's policy benchmark (plain `main`, no harness):
//! `taskset -c 1 cargo bench -p plume_controller --bench policy_bench [-- POLICY.onnx]`
//!
//! The shipped policy (default models/ppo_policy.onnx) on one intra-op thread, as the node runs it:
//! each decision reduces a 320 x 320 `smoke/mask` to the policy's input, pushes it on the frame stack
//! and runs the policy (`plume_controller::drl::Drl`); prints p50 / p90 / p99 of the inference alone
//! and of the whole decision, in ms, over masks of a band of smoke that moves across the frame.
//! `taskset` pins the process to one core, as on a companion computer's spare core.
use std::path::PathBuf;
use std::time::Instant;

use plume_controller::drl::Drl;
use plume_controller::params::DrlParams;
use plume_controller::policy::{OnnxPolicy, Policy};
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::std_msgs::Header;

const WARMUP: usize = 20;
const DECISIONS: usize = 1000;

fn pct(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let path = std::env::args().skip(1).find(|a| a.ends_with(".onnx")).map(PathBuf::from).unwrap_or_else(|| root.join("models/ppo_policy.onnx"));
    let library = std::env::var("ORT_DYLIB_PATH").unwrap_or_default();
    let mut policy = OnnxPolicy::load(&library, &path).unwrap_or_else(|e| panic!("{e}"));
    let (stack, side) = policy.input();
    let mut drl = Drl::new(&DrlParams::default(), stack, side);
    let (mut infer, mut decide) = (Vec::new(), Vec::new());
    for i in 0..WARMUP + DECISIONS {
        let c = 60 + (i * 7) % 200;
        let data = (0..320 * 320usize).map(|k| if (k % 320).abs_diff(c) < 40 && k / 320 > 80 { 255 } else { 0 }).collect();
        let m = Image {
            header: Header::new(Time::from_nanos(i as i64 * 100_000_000), "camera"),
            height: 320,
            width: 320,
            encoding: "mono8".into(),
            is_bigendian: 0,
            step: 320,
            data,
        };
        let t0 = Instant::now();
        drl.on_mask(&m);
        let d = drl.decide(&mut policy, false).unwrap_or_else(|e| panic!("{e}")).expect("a decision");
        let total = t0.elapsed().as_secs_f64() * 1e3;
        if i >= WARMUP {
            infer.push(f64::from(d.inference_ms));
            decide.push(total);
        }
    }
    println!("policy {} ({stack} x {side} x {side}), one intra-op thread, {DECISIONS} decisions:", path.display());
    for (name, v) in [("inference", &mut infer), ("decision (reduce + stack + inference + choice)", &mut decide)] {
        println!("  {name}: p50 {:.3} ms, p90 {:.3} ms, p99 {:.3} ms", pct(v, 0.5), pct(v, 0.9), pct(v, 0.99));
    }
}
