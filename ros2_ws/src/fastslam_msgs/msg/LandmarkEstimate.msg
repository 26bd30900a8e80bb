# Estimate of one landmark's position in the world frame named by the enclosing array's header.

int64 landmark_id              # landmark label; >= 0
float64 x                      # [m] world frame
float64 y                      # [m] world frame
float64[4] covariance          # [m^2] row-major 2x2 covariance [xx, xy, yx, yy]; symmetric positive definite
uint32 observation_count       # times observed: by this robot, or summed over contributing robots when fused
string[] contributing_robots   # robots whose observations this estimate holds (the robot itself, or all fused)
