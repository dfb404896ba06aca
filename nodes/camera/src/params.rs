//! The `image_folder_camera` node's parameters and its pinhole camera model.
use plume_interfaces::sensor_msgs::{CameraInfo, RegionOfInterest};
use plume_interfaces::std_msgs::Header;
use plume_runtime::{NodeParams, ParamSpec};
use serde::{Deserialize, Serialize};

/// The simulator camera's focal length at 640 px wide (docs/simulator.md: 417 px, ~75° horizontal).
const SIM_FX_AT_640_PX: f64 = 417.0;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraParams {
    /// Folder of `.png` frames, published in name order.
    pub folder: String,
    pub rate_hz: f64,
    /// Start again at the first frame after the last (else stop publishing).
    #[serde(rename = "loop")]
    pub loop_: bool,
    pub frame_id: String,
    /// Focal lengths, px; 0 = the simulator camera's, scaled to the frame width.
    pub fx_px: f64,
    pub fy_px: f64,
    /// Principal point, px; negative = the frame centre.
    pub cx_px: f64,
    pub cy_px: f64,
    pub diagnostics_period_s: f64,
}

impl Default for CameraParams {
    fn default() -> Self {
        CameraParams {
            folder: String::new(),
            rate_hz: 30.0,
            loop_: true,
            frame_id: "camera_optical_frame".into(),
            fx_px: 0.0,
            fy_px: 0.0,
            cx_px: -1.0,
            cy_px: -1.0,
            diagnostics_period_s: 1.0,
        }
    }
}

impl CameraParams {
    /// The `CameraInfo` of a `width` x `height` frame.
    pub fn camera_info(&self, header: Header, width: u32, height: u32) -> CameraInfo {
        let scale = width as f64 / 640.0;
        let fx = if self.fx_px > 0.0 { self.fx_px } else { SIM_FX_AT_640_PX * scale };
        let fy = if self.fy_px > 0.0 { self.fy_px } else { SIM_FX_AT_640_PX * scale };
        let cx = if self.cx_px >= 0.0 { self.cx_px } else { width as f64 / 2.0 };
        let cy = if self.cy_px >= 0.0 { self.cy_px } else { height as f64 / 2.0 };
        CameraInfo {
            header,
            height,
            width,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            binning_x: 0,
            binning_y: 0,
            roi: RegionOfInterest::default(),
        }
    }
}

impl NodeParams for CameraParams {
    fn specs() -> Vec<ParamSpec> {
        vec![
            ParamSpec::new("folder", "folder of .png frames, published in name order").read_only(),
            ParamSpec::new("rate_hz", "frame rate (live)").double_range(0.1, 240.0),
            ParamSpec::new("loop", "start again after the last frame").read_only(),
            ParamSpec::new("frame_id", "frame of the images").read_only(),
            ParamSpec::new("fx_px", "focal length x, px (0: the simulator camera's)").double_range(0.0, 100_000.0).read_only(),
            ParamSpec::new("fy_px", "focal length y, px (0: the simulator camera's)").double_range(0.0, 100_000.0).read_only(),
            ParamSpec::new("cx_px", "principal point x, px (negative: centre)").read_only(),
            ParamSpec::new("cy_px", "principal point y, px (negative: centre)").read_only(),
            ParamSpec::new("diagnostics_period_s", "/diagnostics period").double_range(0.1, 60.0).read_only(),
        ]
    }

    fn validate(&self) -> Result<(), (String, String)> {
        if self.folder.is_empty() {
            return Err(("folder".into(), "a folder of .png frames is needed".into()));
        }
        Ok(())
    }
}
