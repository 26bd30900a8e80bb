# A set of landmark estimates: one robot's map, its per-step report to the broker, the broker's
# fused map, or the true map (source "ground_truth", zero covariance).

std_msgs/Header header      # stamp: time of the estimate; frame_id: world frame (e.g. map)
string source               # producer: a robot id, the broker's node name, or "ground_truth"
uint64 step                 # step the estimates are valid after (see LandmarkObservationArray.step)
LandmarkEstimate[] landmarks
