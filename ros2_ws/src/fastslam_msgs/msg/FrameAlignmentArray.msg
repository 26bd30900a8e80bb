# Every robot's alignment after one fusion of the landmark broker (robots whose start is unknown
# and the fleet robot).

std_msgs/Header header         # stamp: of the step fused; frame_id: the fleet frame
string fleet_robot             # the robot whose frame is the fleet frame
uint64 step                    # step fused
FrameAlignment[] robots        # by robot id
