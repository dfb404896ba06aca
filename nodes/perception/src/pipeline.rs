//! One camera frame through a model: image checks, letterbox, inference, decoding, and the
//! messages the node publishes, with the time each stage took.
use std::time::Instant;

use plume_interfaces::plume_msgs::SmokeSegment;
use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::std_msgs::Header;
use plume_interfaces::vision_msgs::{Detection2D, Detection2DArray};

use crate::decode::{decode, mask, DecodeError, DecodeParams, Detection, Mask};
use crate::letterbox::Letterbox;
use crate::onnx::{ModelError, RawOutputs, Task, YoloModel};
use crate::segment::{choose, mask_image, segment_msg, Chosen};
use plume_interfaces::image::{to_rgb, ImageError};

#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    #[error("bad image: {0}")]
    Image(#[from] ImageError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("the {0:?} model cannot be used for this mode")]
    WrongTask(Task),
    #[error("mode {0:?} has no model (set detect.model / segment.model)")]
    NoModel(crate::params::Mode),
}

/// Milliseconds per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timings {
    pub pre_ms: f64,
    pub infer_ms: f64,
    pub post_ms: f64,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// What the shared stages leave for a mode's post-processing.
struct Stages {
    width: usize,
    height: usize,
    lb: Letterbox,
    out: RawOutputs,
    dets: Vec<Detection>,
    pre_ms: f64,
    infer_ms: f64,
    /// Start of post-processing (decoding included).
    post_start: Instant,
}

/// Image checks, letterbox, inference and decoding: the stages every mode runs.
fn stages(model: &mut YoloModel, img: &Image, p: DecodeParams) -> Result<Stages, FrameError> {
    let t0 = Instant::now();
    let rgb = to_rgb(img)?;
    let lb = Letterbox::new(rgb.width, rgb.height, model.input_w, model.input_h);
    let input = lb.input(&rgb);
    let pre_ms = ms(t0);
    let t1 = Instant::now();
    let out = model.run(input)?;
    let infer_ms = ms(t1);
    let post_start = Instant::now();
    let dets = decode(&out.output0, model.layout, p).map_err(ModelError::from)?;
    Ok(Stages { width: rgb.width, height: rgb.height, lb, out, dets, pre_ms, infer_ms, post_start })
}

/// Detections of `img` as vision_msgs/Detection2DArray (boxes in image pixels, class index as id).
pub fn detect_frame(model: &mut YoloModel, img: &Image, p: DecodeParams) -> Result<(Detection2DArray, Timings), FrameError> {
    let Stages { lb, dets, pre_ms, infer_ms, post_start, .. } = stages(model, img, p)?;
    let detections =
        dets.iter().map(|d| Detection2D::from_corners(img.header.clone(), d.class.to_string(), f64::from(d.score), d.box_image(&lb).map(f64::from))).collect();
    Ok((Detection2DArray { header: img.header.clone(), detections }, Timings { pre_ms, infer_ms, post_ms: ms(post_start) }))
}

/// The densest-smoke segment of `img`: `smoke/segment` and the `side` x `side` `smoke/mask`.
pub fn segment_frame(
    model: &mut YoloModel,
    img: &Image,
    p: DecodeParams,
    min_area_px: usize,
    side: usize,
) -> Result<(SmokeSegment, Image, Timings), FrameError> {
    if model.task != Task::Segment {
        return Err(FrameError::WrongTask(model.task));
    }
    let Stages { width, height, lb, out, dets, pre_ms, infer_ms, post_start } = stages(model, img, p)?;
    let (protos, shape) = match (&out.protos, model.proto_shape) {
        (Some(pr), Some(s)) => (pr, s),
        _ => return Err(FrameError::WrongTask(model.task)),
    };
    let frame = SegmentFrame { input_w: model.input_w, input_h: model.input_h, lb: &lb, width, height, header: &img.header };
    let (seg, mask_img) = segment_outputs(&dets, protos, shape, &frame, min_area_px, side).map_err(ModelError::from)?;
    Ok((seg, mask_img, Timings { pre_ms, infer_ms, post_ms: ms(post_start) }))
}

/// The frame a segmentation model's outputs belong to.
pub struct SegmentFrame<'a> {
    /// The model's input size.
    pub input_w: usize,
    pub input_h: usize,
    /// The image's place in that input.
    pub lb: &'a Letterbox,
    /// The image's size.
    pub width: usize,
    pub height: usize,
    pub header: &'a Header,
}

/// Segmentation post-processing of decoded detections: each one's mask from the prototypes, the
/// largest over `min_area_px` image pixels, and from it `smoke/segment` and the `side` x `side`
/// `smoke/mask`.
pub fn segment_outputs(
    dets: &[Detection],
    protos: &[f32],
    proto_shape: [usize; 3],
    frame: &SegmentFrame<'_>,
    min_area_px: usize,
    side: usize,
) -> Result<(SmokeSegment, Image), DecodeError> {
    let (lb, width, height) = (frame.lb, frame.width, frame.height);
    // masks at the input size; only the chosen one is made at the image's
    let mut masks: Vec<Mask> = Vec::with_capacity(dets.len());
    for d in dets {
        masks.push(mask(d, protos, proto_shape, frame.input_w, frame.input_h)?);
    }
    let areas: Vec<usize> = masks.iter().map(|m| m.image_area(lb, width, height)).collect();
    let full = choose(&areas, min_area_px).map(|i| (masks[i].to_image(lb, width, height), dets[i].score));
    let chosen = full.as_ref().map(|(mask, confidence)| Chosen { mask, confidence: *confidence });
    let seg = segment_msg(chosen.as_ref(), width, height, frame.header.stamp, &frame.header.frame_id);
    let mask_img = mask_image(chosen.as_ref(), side, frame.header.stamp, &frame.header.frame_id);
    Ok((seg, mask_img))
}
