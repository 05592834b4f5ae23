# A speed limit for the robot, as Nav2's speed filter publishes it (topic speed_limit).
std_msgs/Header header
# true: speed_limit is a percentage of the maximum speed; false: an absolute speed, m/s
bool percentage
# 0.0: no limit
float64 speed_limit
