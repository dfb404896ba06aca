# The smoke's optical flow inside the detection box over one pair of top-down frames, the
# ground's own motion in the image (the camera's drift) removed. smoke_flow sends one per pair.
std_msgs/Header header
# median smoke flow in the image, pixels per second (u right, v down)
float32 u_px_s
float32 v_px_s
float32 speed_px_s
# direction of the flow in the image, atan2(-v, u), radians (counter-clockwise from the image's right, as seen)
float32 direction_image_rad
# on the ground, for a camera looking straight down with the image's top ahead: the speed, m/s
# (height above the smoke and focal length), and the direction the smoke travels (ENU heading,
# radians from east, CCW); NaN until the height, the heading and camera_info are known
float32 speed_mps
float32 direction_enu_rad
# mean resultant length of the smoke vectors' directions in [0,1]; 1 = all the same way
float32 coherence
# smoke vectors the median is taken over
uint32 sample_count
# vectors in the ring around the box that measured the ground (0: none; the camera taken as still)
uint32 background_count
# the ground's motion in the image, pixels per second
float32 background_u_px_s
float32 background_v_px_s
# time between the pair's frames, s
float32 dt_s
