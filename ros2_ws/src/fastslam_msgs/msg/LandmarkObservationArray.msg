# Every landmark a robot observed at one instant.

std_msgs/Header header  # stamp: time of the measurement; frame_id: the robot's body frame (e.g. robot1/base_link)
string robot_id         # name of the observing robot (e.g. robot1)
uint64 step             # index of the simulation step (0 = first control); for real data a running count
LandmarkObservation[] observations  # may be empty: a step in which nothing was in view
