# The paper's Table 1 tracking metrics, running values for one tracking run.
std_msgs/Header header
string scenario
string controller
uint32 samples
# L_ref: distance between first and last tracking positions, metres
float32 l_ref_m
# mean and max distance to the plume mean line, percent of L_ref
float32 mean_dm_pct
float32 max_dm_pct
# mean and max distance to the plume contour when outside, percent of L_ref
float32 mean_dc_pct
float32 max_dc_pct
# percent of samples inside the plume
float32 t_r_pct
# current sample: distances in metres and whether the drone is inside
float32 d_m_m
float32 d_c_m
bool inside
