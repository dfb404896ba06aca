# Densest-smoke segment seen by the in-plume camera (one per segmentation frame).
# Image coordinates are normalised: x in [0,1] left->right, y in [0,1] top->bottom.
std_msgs/Header header
# true when the segment's area is at least the configured threshold
bool valid
uint32 area_px
# area_px / (image_width * image_height)
float32 area_fraction
# centroid: mean of the segment's pixel centres (x + 0.5, y + 0.5) divided by the image size
float32 centroid_x
float32 centroid_y
# horizontal error, cx - 0.5 (right positive)
float32 eh
# vertical error, 0.5 - cy (up positive)
float32 ev
float32 confidence
uint32 image_width
uint32 image_height
