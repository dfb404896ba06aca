//! `smoke_perception`: YOLOv8-style detection (boxes, from above) and segmentation (masks, inside
//! the plume) of smoke, for any ultralytics YOLOv8 det/seg ONNX export (issue 5, in progress).
//! The library holds the pieces with no DDS and no ONNX Runtime in them, each tested on its own:
//!
//! - `image`: `sensor_msgs/Image` checks (encoding, size, step, data length) and a packed RGB view.
//! - `letterbox`: ultralytics' `LetterBox` — resize keeping the aspect ratio, pad with grey 114,
//!   RGB NCHW float in [0, 1] — and the mapping back to the original image.
//! - `decode`: the export formats — detection `[1, 4+nc, N]`, segmentation `[1, 4+nc+32, N]` with
//!   prototypes `[1, 32, H/4, W/4]` — confidence filter, per-class NMS, boxes in the original
//!   image, masks (sigmoid of coefficients × prototypes, cropped to the box, upsampled), as
//!   ultralytics' `non_max_suppression`, `scale_boxes` and `process_mask` do.
//!
//! Not yet: ONNX Runtime (`ort`), the node, training and the shipped models.

pub mod decode;
pub mod image;
pub mod letterbox;
pub mod runtime;
