//! `image_folder_camera`: publishes a folder of PNG frames as a camera, on the runtime's event
//! loop (a node-clock timer at `rate_hz`). See docs/nodes.md.
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use log::info;
use plume_camera::frames::{list, load};
use plume_camera::params::CameraParams;
use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::sensor_msgs::{CameraInfo, Image};
use plume_interfaces::std_msgs::Header;
use plume_runtime::{diagnostics, executor::WARN_EVERY, logging::Throttle, names, publish, Executor, Publisher, RosNode, TimeBase};

struct App {
    p: CameraParams,
    files: Vec<PathBuf>,
    image: Publisher<Image>,
    info: Publisher<CameraInfo>,
    index: usize,
    published: u64,
    bad: u64,
    last_error: String,
    throttle: Throttle,
    rate: diagnostics::RateMonitor,
    done: bool,
}

impl App {
    fn next_frame(&mut self, stamp_ns: i64) {
        if self.done {
            return;
        }
        match load(&self.files[self.index]) {
            Ok(f) => {
                let header = Header::new(plume_interfaces::builtin_interfaces::Time::from_nanos(stamp_ns), self.p.frame_id.clone());
                let img = Image {
                    header: header.clone(),
                    height: f.height,
                    width: f.width,
                    encoding: "rgb8".into(),
                    is_bigendian: 0,
                    step: f.width * 3,
                    data: f.rgb,
                };
                publish(&self.image, img, "camera/image_raw");
                publish(&self.info, self.p.camera_info(header, f.width, f.height), "camera/camera_info");
                self.published += 1;
                self.rate.tick(stamp_ns);
            }
            Err(e) => {
                self.bad += 1;
                self.last_error = e.to_string();
                self.throttle.warn(&format!("frame skipped: {e}"));
            }
        }
        self.index += 1;
        if self.index == self.files.len() {
            self.index = 0;
            if !self.p.loop_ {
                self.done = true;
                info!("end of {} after {} frames", self.p.folder, self.published);
            }
        }
    }
}

fn run(mut node: RosNode<CameraParams>) -> anyhow::Result<()> {
    let p = node.params();
    let files = list(Path::new(&p.folder)).context("folder")?;
    let mut ex = Executor::<App, CameraParams>::new(&mut node)?;
    let frames = ex.timer(TimeBase::Node, Duration::from_secs_f64(1.0 / p.rate_hz), |a: &mut App, ctx| a.next_frame(ctx.now_ns));
    let (name, fqn) = (node.name().to_owned(), node.fully_qualified_name());
    let rate_name = format!("{name}: frames");
    ex.on_params(move |a: &mut App, np: CameraParams, ctx| {
        info!("now rate_hz={}", np.rate_hz);
        ctx.set_period(frames, Duration::from_secs_f64(1.0 / np.rate_hz));
        a.rate = diagnostics::RateMonitor::new(rate_name.clone(), 0.8 * np.rate_hz, 1.2 * np.rate_hz, 5.0);
        a.p = np;
    });
    ex.diagnostics(&mut node, p.diagnostics_period_s, move |a: &mut App, ctx| {
        let status = DiagnosticStatus {
            level: if a.bad > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
            name: format!("{name}: frames"),
            message: format!("{} frames published from {}", a.published, a.p.folder),
            hardware_id: fqn.clone(),
            values: vec![
                diagnostics::kv("files", a.files.len().to_string()),
                diagnostics::kv("frames published", a.published.to_string()),
                diagnostics::kv("unreadable frames", a.bad.to_string()),
                diagnostics::kv("last error", a.last_error.clone()),
            ],
        };
        vec![status, a.rate.status(ctx.now_ns, &fqn)]
    })?;
    info!("{} frames from {} at {} Hz{}", files.len(), p.folder, p.rate_hz, if p.loop_ { ", looping" } else { "" });
    let mut app = App {
        rate: diagnostics::RateMonitor::new(format!("{}: frames", node.name()), 0.8 * p.rate_hz, 1.2 * p.rate_hz, 5.0),
        image: node.publisher(&names::CAMERA_IMAGE)?,
        info: node.publisher(&names::CAMERA_INFO)?,
        files,
        p,
        index: 0,
        published: 0,
        bad: 0,
        last_error: String::new(),
        throttle: Throttle::new(WARN_EVERY),
        done: false,
    };
    // The first frame goes out at once, then one per period.
    let now = node.clock().now_nanos();
    app.next_frame(now);
    ex.run(&mut app)
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("image_folder_camera", || run(RosNode::from_env("image_folder_camera").context("image_folder_camera")?))
}
