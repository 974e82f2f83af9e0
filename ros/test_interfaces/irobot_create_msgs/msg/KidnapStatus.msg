# The robot is lifted (kidnapped) while is_kidnapped is true.
std_msgs/Header header
bool is_kidnapped
