# Optical flow of the smoke inside the detection box, background flow removed.
std_msgs/Header header
# true once enough samples were collected and the mean direction is stable
bool valid
# median flow in the image, pixels per second (u right, v down)
float32 u_px_s
float32 v_px_s
float32 magnitude_px_s
# direction of the flow in the image, atan2(-v, u), radians
float32 direction_image_rad
# direction the smoke travels in the world (ENU heading, radians from east, CCW)
float32 direction_enu_rad
# mean resultant length of the sample directions in [0,1]; 1 = perfectly steady
float32 stability
uint32 sample_count
float32 survey_time_s
