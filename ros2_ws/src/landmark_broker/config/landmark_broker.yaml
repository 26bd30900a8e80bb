# Parameters of the landmark broker (landmark_broker landmark_broker), with their defaults.
# Use:  ros2 run landmark_broker landmark_broker --ros-args \
#           --params-file $(ros2 pkg prefix landmark_broker)/share/landmark_broker/config/landmark_broker.yaml
# A managed node (ros2 lifecycle): the parameters are read at every configure.
/**:
  ros__parameters:
    autostart: true                     # configure and activate at start-up; false: wait for
                                        # ros2 lifecycle set (or run_scenario) to drive it
    # mean (the report: average of means and of covariances) | inverse_covariance (information
    # weighted, with channel-filter bookkeeping so returned information is not counted twice) |
    # covariance_intersection (consistent whatever the correlation between robots). docs/fusion.md compares them.
    strategy: "covariance_intersection"
    # Estimates stamped older than this [s] are rejected; a robot silent this long is stale and
    # left out of fusion until it reports again. Runs use simulated time (use_sim_time: true).
    staleness_timeout_s: 5.0
    allowed_robots: []                  # robot ids accepted (and waited for when synchronous); []: any
    synchronous: false                  # fuse a step once every expected robot reported it (deterministic runs)
    sync_wait_timeout_s: 1.0            # synchronous: wall time to wait for missing robots before fusing without them
    publish_period_s: 0.1               # free-running: period [s] of fusing and publishing
    # Hold back a robot's estimate of a landmark that disagrees with the others' beyond this
    # chi-square quantile (2 dof), and quarantine a robot that disagrees with the robots it meets
    # until it agrees again (status: quarantined_robots, estimates_held_back). 0: test nothing.
    consistency_gate_probability: 0.0
    # Distrust (fuse none of the estimates of) a robot whose evidence of disagreeing with the other
    # robots over time (the CUSUM of its tests, docs/consistency.md) passes this, until the
    # evidence is gone (diagnostics: distrusted robots). 0: test nothing (it also shuts out a robot
    # restarted from a wrong start); never with strategy mean.
    disagreement_cusum_limit: 0.0
    map_frame: "map"                    # frame of the estimates of robots whose start is known
    # Robots whose start is unknown (docs/fusion.md, "Alignment"): each reports in its own frame
    # <robot>/map and is aligned into the fleet frame from the landmarks it shares with the fleet
    # map; it gets the fused map in its frame on /<robot>/fused_landmarks, empty until aligned
    # (it runs as alone). The broker then publishes ~/alignment (FrameAlignmentArray), the
    # aligned frames on /tf and each alignment in /diagnostics. Needs covariance_intersection.
    unknown_start_robots: []
    fleet_robot: ""                     # whose frame is the fleet frame; "": the first of
                                        # allowed_robots whose start is known, else the first
    fleet_frame: "fleet"                # the fleet frame's name when the fleet robot's start is
                                        # unknown (known: map_frame); parent of <robot>/map on /tf
    required_output_subscribers: 0      # listen to the robots only once every output (fused maps,
                                        # status, alignment, diagnostics) has this many matched
                                        # subscribers (1: a recorder); 0: at once
