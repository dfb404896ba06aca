# smoke_flow: every parameter with its default (docs/nodes.md has ranges and meanings).
#   smoke_flow --ros-args --params-file params/smoke_flow.yaml
/**/smoke_flow:
  ros__parameters:
    rate_hz: 10.0                # frames are paired 0.1 s apart
    max_pair_gap_s: 0.5          # frames further apart are not a pair
    max_box_age_s: 0.5           # a detection box older than this (by stamp) is stale
    min_box_score: 0.4           # the authors' detection confidence
    min_box_fraction: 0.10       # skip a box under 10 % of the image in either axis
    ring_fraction: 0.25          # the ground is measured in a ring a quarter of the box wide
    grid_px: 8.0                 # tracked-point spacing, widened to keep max_points
    max_points: 400              # in the box, and in the ring
    pyramid_levels: 3
    window_radius_px: 7          # 15 x 15 Lucas-Kanade windows
    min_eigen: 1.0               # least texture a window needs
    max_fb_error_px: 1.0         # forward-backward check
    min_separation_px: 0.3       # two motions closer than this per pair are one
    min_background_vectors: 8    # fewer ring vectors: the camera is taken as still
    min_smoke_vectors: 8         # fewer smoke vectors: no estimate
    smoke_height_m: 0.0          # the smoke's height above the ground (m/s uses rel_alt minus this)
    max_pose_age_s: 1.0          # rel_alt / compass_hdg older than this: m/s and ENU direction are NaN
    diagnostics_period_s: 1.0
