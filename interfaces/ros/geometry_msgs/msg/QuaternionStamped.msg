# An orientation with reference coordinate frame and timestamp.
std_msgs/Header header
Quaternion quaternion
