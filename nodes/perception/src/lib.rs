//! `smoke_perception`: YOLOv8-style detection (boxes, from above) and segmentation (masks, inside
//! the plume) of smoke, for any ultralytics YOLOv8 det/seg ONNX export; the project ships its own
//! (models/README.md).
//! The library holds the pieces with no DDS in them, each tested on its own (all but `onnx`
//! without ONNX Runtime):
//!
//! - frames come in through `plume_interfaces::image` (`sensor_msgs/Image` checks: encoding,
//!   size, step, data length; a packed RGB view), which smoke_flow reads them with too.
//! - `letterbox`: ultralytics' `LetterBox` — resize keeping the aspect ratio, pad with grey 114,
//!   RGB NCHW float in [0, 1] — and the mapping back to the original image.
//! - `decode`: the export formats — detection `[1, 4+nc, N]`, segmentation `[1, 4+nc+32, N]` with
//!   prototypes `[1, 32, H/4, W/4]` — confidence filter, per-class NMS, boxes in the original
//!   image, masks (sigmoid of coefficients × prototypes, cropped to the box, upsampled), as
//!   ultralytics' `non_max_suppression`, `scale_boxes` and `process_mask` do.
//! - `onnx`: ONNX Runtime through `ort` (load-dynamic), the YOLOv8 layout checked at load.
//! - `segment`: the in-plume measurement — the largest valid segment, its centroid and errors,
//!   `smoke/segment` and the 320 x 320 `smoke/mask`.
//!
//! - `params`, `pipeline`: the node's parameters; one frame through a model to the messages.
//! - `node`: `Perception`, the node's behaviour — frame admission (the newest waiting frame,
//!   stale drop), mode dispatch, diagnostics — tested on scripted streams.
//!
//! The binary (`src/main.rs`) wires `node` to `camera/image_raw`, `smoke/detections`,
//! `smoke/segment`, `smoke/mask` and `/diagnostics` (table in docs/nodes.md) on the runtime's
//! executor.

pub mod decode;
pub mod letterbox;
pub mod node;
pub mod onnx;
pub mod params;
pub mod pipeline;
pub mod segment;
