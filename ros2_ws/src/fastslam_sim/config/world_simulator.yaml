# Parameters of the world simulator (fastslam_sim world_simulator), with their defaults.
# Use:  ros2 run fastslam_sim world_simulator --ros-args \
#           --params-file $(ros2 pkg prefix fastslam_sim)/share/fastslam_sim/config/world_simulator.yaml
/**:
  ros__parameters:
    scenario: "paper_two_robots"        # shipped scenario (share/fastslam_sim/scenarios) or a YAML path
    seed: -1                            # run seed; -1: the scenario's
    start_time_s: 1.0                   # simulated time [s] of the start poses
    mode: "synchronous"                 # synchronous: step k+n only after every robot reported step k
                                        # (n = max_steps_ahead) | free_running: at rate_hz, waiting for nobody
    rate_hz: 0.0                        # free-running steps per second; 0: 1 / the scenario's step period
    required_subscribers: 1             # subscribers each robot's odom and observations need before step 0
    required_observers: 0               # subscribers ground_truth and /clock need before step 0 (a recorder)
    wait_for_recorder: false            # start only once /recorder/ready (std_msgs/Bool, latched) says true
    publish_tf: true                    # each robot's <robot>/odom -> <robot>/base_link on /tf
    startup_timeout_s: 60.0             # give up when the nodes are not there after this long [s]
    max_steps: 0                        # publish at most this many steps; 0: every step of the scenario
    max_steps_ahead: 2                  # synchronous: steps out but not yet reported by every robot (1: strict)
    sync_timeout_s: 5.0                 # synchronous: go on without a robot silent for this long [s]
    map_frame: "map"
    timing_file: ""                     # if set, a JSON file with the run's stepping time at the end
