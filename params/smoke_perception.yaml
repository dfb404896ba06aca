# smoke_perception: every parameter with its default (docs/nodes.md has ranges and meanings).
#   smoke_perception --ros-args --params-file params/smoke_perception.yaml -p segment.model:=my_seg.onnx
# The shipped model (models/README.md) serves both modes; any ultralytics YOLOv8 det/seg ONNX export
# with a fixed input size works in its place. Relative paths are from the working directory (the
# repository root, where the launch scripts run). The node starts in mode "off"; the supervisor
# (or -p mode:=...) switches it.
/**/smoke_perception:
  ros__parameters:
    mode: "off"                  # detect (boxes, from above) | segment (masks, inside the plume) | off; settable at run time
    max_age_s: 0.5               # frames older than this (by stamp) are dropped
    onnxruntime:
      library: ""                # libonnxruntime.so; "" = ORT_DYLIB_PATH (source .local/env.sh)
      intra_threads: 1
      spinning: false
    detect:
      model: "models/smoke_seg_320x256.onnx"  # YOLOv8 detection export; a segmentation export's boxes serve too
      confidence: 0.4            # the authors' detection thresholds
      iou: 0.45
      max_detections: 100
    segment:
      model: "models/smoke_seg_320x256.onnx"  # YOLOv8 segmentation export
      confidence: 0.25           # the authors' segmentation thresholds
      iou: 0.7
      max_detections: 100
      min_area_px: 200           # smaller segments do not count
      mask_side: 320             # side of smoke/mask, the DRL policy's input
    diagnostics_period_s: 1.0
