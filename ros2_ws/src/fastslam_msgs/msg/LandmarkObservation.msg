# One labelled landmark seen by a robot, in the robot's body frame (report eqs. 4-5):
#   x = cos(th) (x_m - x_r) + sin(th) (y_m - y_r)
#   y = -sin(th) (x_m - x_r) + cos(th) (y_m - y_r)

int64 landmark_id       # landmark label (known data association); valid ids are >= 0
float64 x               # [m] landmark position along the robot's forward axis (body frame)
float64 y               # [m] landmark position along the robot's left axis (body frame)
bool has_covariance     # true: `covariance` replaces the receiver's default noise Q for this observation
float64[4] covariance   # [m^2] row-major 2x2 covariance of (x, y) in the body frame; ignored unless has_covariance
