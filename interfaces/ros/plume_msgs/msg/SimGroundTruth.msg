# What the simulator knows and a real vehicle would not: published by plume_sim at 10 Hz.
# Frames: ENU metres from home (x east = crosswind, y north = downwind in the paper's scenarios, z up).
std_msgs/Header header
string scenario
# vehicle
geometry_msgs/Point position
geometry_msgs/Vector3 velocity
# ENU heading, radians from east, counter-clockwise
float64 yaw_rad
# 0 forward, -90 straight down
float64 gimbal_pitch_deg
string flight_mode
bool armed
# plume
geometry_msgs/Point source
# scenario wind plus the plume's meander, m/s
geometry_msgs/Vector3 wind
# flow ground truth: the way the smoke travels (`wind`, which every puff shares), as the ENU heading
# of its horizontal part (radians from east, CCW) and as the gimbal camera sees it at the image's
# centre (atan2(-v, u), radians CCW from the image's right, as plume_msgs/SmokeFlow gives it)
float64 flow_direction_enu_rad
float64 flow_direction_image_rad
uint32 puff_count
# smoke concentration at the vehicle, kg/m^3
float64 concentration_kgpm3
# top-down observer: is the vehicle inside the plume's largest contour, and how far from its mean line
bool inside_plume
float64 distance_to_mean_line_m
