# image_folder_camera: every parameter with its default (docs/nodes.md has ranges and meanings).
#   image_folder_camera --ros-args --params-file params/image_folder_camera.yaml -p folder:=/data/flight3/frames
/**/image_folder_camera:
  ros__parameters:
    folder: ""                   # .png frames, published in name order (required)
    rate_hz: 30.0
    loop: true                   # start again after the last frame
    frame_id: "camera_optical_frame"
    fx_px: 0.0                   # pinhole model for camera_info; 0 = the simulator camera's 417 px at 640 wide
    fy_px: 0.0
    cx_px: -1.0                  # negative = the frame centre
    cy_px: -1.0
    diagnostics_period_s: 1.0
