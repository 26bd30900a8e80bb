# One robot's frame in the fleet frame, as the landmark broker's alignment finds it from the
# landmarks that robot shares with the fleet map (docs/fusion.md, "Alignment").

string robot_id                # the robot
string frame_id                # its frame: <robot>/map when its start is unknown, else the common map frame
string status                  # waiting (too few shared landmarks) | aligned | rejected (a fit was refused)
uint32 shared_landmarks        # landmarks shared with the fleet map at the last fit (0 for the fleet robot)
int64 aligned_since_step       # first step of the current run of accepted fits; -1 when not aligned
string reason                  # why the last fit was refused (too_few_shared, residuals_inconsistent, ...); empty when aligned
# Pose of frame_id in the fleet frame when aligned (zeros otherwise): a point p of frame_id is
# R(yaw) p + (x, y) in the fleet frame. Identity for the fleet robot.
float64 x                      # [m]
float64 y                      # [m]
float64 yaw                    # [rad]
float64[9] covariance          # row-major 3x3 covariance of (x, y, yaw) [m^2, m rad, rad^2]; zeros when not aligned
