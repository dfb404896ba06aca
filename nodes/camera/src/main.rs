//! `image_folder_camera`: publishes a folder of PNG frames as a camera. See docs/nodes.md.
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use log::{info, warn};
use plume_camera::frames::{list, load};
use plume_camera::params::CameraParams;
use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::sensor_msgs::{CameraInfo, Image};
use plume_interfaces::std_msgs::Header;
use plume_runtime::{diagnostics, names, RosNode};

/// Longest sleep between two checks of the clock and of shutdown.
const TICK: Duration = Duration::from_millis(5);
/// Minimum time between two warnings about unreadable frames.
const WARN_EVERY: Duration = Duration::from_secs(5);

fn run(mut node: RosNode<CameraParams>) -> anyhow::Result<()> {
    let p = node.params();
    let files = list(Path::new(&p.folder)).context("folder")?;
    let image_pub = node.publisher::<Image>(&names::CAMERA_IMAGE)?;
    let info_pub = node.publisher::<CameraInfo>(&names::CAMERA_INFO)?;
    let diag = node.diagnostics_publisher()?;
    let fqn = node.fully_qualified_name();
    info!("{} frames from {} at {} Hz{}", files.len(), p.folder, p.rate_hz, if p.loop_ { ", looping" } else { "" });
    let period = Duration::from_secs_f64(1.0 / p.rate_hz);
    let diag_period = Duration::from_secs_f64(p.diagnostics_period_s);
    let mut next = Instant::now();
    let mut next_diag = Instant::now() + diag_period;
    let (mut index, mut published, mut bad) = (0usize, 0u64, 0u64);
    let mut last_error = String::new();
    let mut last_warn: Option<Instant> = None;
    let mut rate = diagnostics::RateMonitor::new(format!("{}: frames", node.name()), 0.8 * p.rate_hz, 1.2 * p.rate_hz, 5.0);
    let mut done = false;
    while !node.is_shutdown() {
        let now = Instant::now();
        if !done && now >= next {
            next = (next + period).max(now - period);
            match load(&files[index]) {
                Ok(f) => {
                    let header = Header::new(node.clock().now(), p.frame_id.clone());
                    let img = Image {
                        header: header.clone(),
                        height: f.height,
                        width: f.width,
                        encoding: "rgb8".into(),
                        is_bigendian: 0,
                        step: f.width * 3,
                        data: f.rgb,
                    };
                    if let Err(e) = image_pub.publish(img) {
                        warn!("publish camera/image_raw: {e:?}");
                    }
                    if let Err(e) = info_pub.publish(p.camera_info(header, f.width, f.height)) {
                        warn!("publish camera/camera_info: {e:?}");
                    }
                    published += 1;
                    rate.tick(node.clock().now_nanos());
                }
                Err(e) => {
                    bad += 1;
                    last_error = e.to_string();
                    if last_warn.is_none_or(|t| t.elapsed() >= WARN_EVERY) {
                        warn!("frame skipped: {e}");
                        last_warn = Some(Instant::now());
                    }
                }
            }
            index += 1;
            if index == files.len() {
                index = 0;
                if !p.loop_ {
                    done = true;
                    info!("end of {} after {published} frames", p.folder);
                }
            }
        }
        if Instant::now() >= next_diag {
            next_diag += diag_period;
            let status = DiagnosticStatus {
                level: if bad > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
                name: format!("{}: frames", node.name()),
                message: format!("{published} frames published from {}", p.folder),
                hardware_id: fqn.clone(),
                values: vec![
                    diagnostics::kv("files", files.len().to_string()),
                    diagnostics::kv("frames published", published.to_string()),
                    diagnostics::kv("unreadable frames", bad.to_string()),
                    diagnostics::kv("last error", last_error.clone()),
                ],
            };
            let now_ns = node.clock().now_nanos();
            if let Err(e) = diag.publish(diagnostics::array(node.clock().now(), vec![status, rate.status(now_ns, &fqn)])) {
                warn!("publish /diagnostics: {e:?}");
            }
        }
        node.sleep(TICK.min(next.saturating_duration_since(Instant::now())).max(Duration::from_millis(1)));
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("image_folder_camera", || run(RosNode::from_env("image_folder_camera").context("image_folder_camera")?))
}
