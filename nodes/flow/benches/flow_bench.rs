//! smoke_flow benchmark (plain `main`, no harness):
//! `taskset -c 1 cargo bench -p smoke_flow --bench flow_bench`
//!
//! The node's whole path for one frame pair at 640x480 on one core: an rgb8 `sensor_msgs/Image`
//! checked and turned grey, its pyramid, the points in a box of 40 % x 40 % of the frame and in
//! the ring around it tracked both ways, the split, the `SmokeFlow` message
//! (`SmokeFlowNode::process`), on a synthetic smoke-over-ground scene. Prints p50 / p90 / p99 in
//! ms and the rate one core sustains.
use std::time::Instant;

use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::vision_msgs::{Detection2D, Detection2DArray};
use smoke_flow::node::SmokeFlowNode;
use smoke_flow::params::FlowParams;
use smoke_flow::synthetic::{Scene, Texture};

const PAIRS: usize = 60;

fn pct(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let sc = Scene {
        width: 640,
        height: 480,
        ground: Texture::new(11, 20.0),
        smoke: Texture { seed: 5, cell_px: 30.0, octaves: 3, mean: 200.0, contrast: 50.0 },
        smoke_centre: [320.0, 240.0],
        smoke_axes: [128.0, 96.0],
        smoke_opacity: 0.95,
        ground_px: [0.3, -0.2],
        smoke_px: [2.0, -3.0],
    };
    let frames: Vec<Image> = (0..=PAIRS as u32).map(|k| sc.image(k, k as i64 * 100_000_000)).collect();
    let mut node = SmokeFlowNode::new(FlowParams::default(), "smoke_flow");
    let mut ms = vec![];
    for (k, f) in frames.into_iter().enumerate() {
        let t_ns = k as i64 * 100_000_000;
        let b = sc.smoke_box(k as u32);
        let det = Detection2D::from_corners(f.header.clone(), "0".into(), 0.9, b.map(f64::from));
        node.on_detections(&Detection2DArray { header: f.header.clone(), detections: vec![det] });
        node.on_image(f);
        let started = Instant::now();
        let out = node.process(t_ns);
        if k > 0 {
            if out.is_none() {
                let d = node.diagnostics(t_ns, "smoke_flow", "bench");
                let why = d[0].values.iter().find(|v| v.key == "last skip").map(|v| v.value.clone()).unwrap_or_default();
                panic!("pair {k} gave no estimate: {why}");
            }
            ms.push(started.elapsed().as_secs_f64() * 1e3);
        }
    }
    let (p50, p90, p99) = (pct(&mut ms, 0.5), pct(&mut ms, 0.9), pct(&mut ms, 0.99));
    println!(
        "smoke_flow 640x480, box 256x192 + ring, {PAIRS} pairs: p50 {p50:.1} ms, p90 {p90:.1} ms, p99 {p99:.1} ms per pair; {:.0} pairs/s on one core at p50",
        1e3 / p50
    );
}
