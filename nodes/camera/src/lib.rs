//! `image_folder_camera`: a camera source from a folder of PNG frames, for running the graph on
//! recorded footage (or on a drone without a ROS 2 camera driver at hand). It publishes each file,
//! in name order, as a `sensor_msgs/Image` rgb8 stamped now, with a pinhole `CameraInfo`, at
//! `rate_hz`; at the end of the folder it starts again (`loop`) or stops.
//!
//! | | name | type | QoS |
//! |---|---|---|---|
//! | out | `camera/image_raw` | sensor_msgs/Image rgb8 | sensor |
//! | out | `camera/camera_info` | sensor_msgs/CameraInfo (plumb_bob, no distortion) | sensor |
//! | out | `/diagnostics` | diagnostic_msgs/DiagnosticArray, 1 Hz | reliable |
//!
//! Parameters ([`params::CameraParams`], `params/image_folder_camera.yaml`): `folder`, `rate_hz`,
//! `loop`, `frame_id`, `fx_px`, `fy_px` (0: the simulator camera's 417 px scaled to the width), `cx_px`, `cy_px` (negative: the centre).
//!
//! | module | what |
//! |---|---|
//! | [`frames`] | the folder's PNG files, decoded to packed RGB (8-bit grey, grey+alpha, RGB, RGBA; 16-bit scaled down) |
//! | [`params`] | the node's parameters and the camera model |
pub mod frames;
pub mod params;
