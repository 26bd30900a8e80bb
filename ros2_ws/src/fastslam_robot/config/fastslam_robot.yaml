# Parameters of the FastSLAM node (fastslam_robot fastslam_node), with their defaults.
# Use:  ros2 run fastslam_robot fastslam_node --ros-args -r __ns:=/robot1 \
#           --params-file $(ros2 pkg prefix fastslam_robot)/share/fastslam_robot/config/fastslam_robot.yaml
# A managed node (ros2 lifecycle): the parameters are read at every configure, so they may be
# set while the node is unconfigured or inactive (docs/nodes.md, "Lifecycle").
/**:
  ros__parameters:
    autostart: true                      # configure and activate at start-up; false: wait for
                                         # ros2 lifecycle set (or run_scenario) to drive it
    # Robot name used in messages and frames; empty: the last part of the namespace (/robot1 -> robot1).
    robot_id: ""

    # --- the filter (FastSLAM, report Algorithm 1; docs/core.md) ---
    num_particles: 100                   # N, particles over the robot's pose
    proposal: "fastslam1"                # fastslam1 (the report: poses from the motion model) |
                                         # fastslam2 (from the motion model given the observations)
    reported_covariance: "error_model"   # covariance of the published pose and landmarks:
                                         # particles (their spread, the report; far too small once
                                         # resampling has made them share one past) | error_model
                                         # (the linearised error covariance of the estimate)
    # R: covariance of the control noise (v1 [m] on d, v2 [rad] on dth), row-major 2x2, per control.
    motion_noise: [0.01, 0.0, 0.0, 0.0003]
    # R grows with the motion: R(u) = R + diag(motion_noise_per_m) |d| + diag(motion_noise_per_rad) |dth|,
    # variances [m^2, rad^2] per metre driven and per radian turned (odometry that drifts with the
    # distance, not the number of controls). Zero: R for every control, as the report.
    motion_noise_per_m: [0.0, 0.0]
    motion_noise_per_rad: [0.0, 0.0]
    # Q: covariance [m^2] of an observation's (x, y) in the robot frame, row-major 2x2; used when an
    # observation carries no covariance of its own.
    observation_noise: [0.01, 0.0, 0.0, 0.01]
    new_landmark_weight: 1.0             # p0, importance factor of a first sighting (Algorithm 1 line 10)
    resampling: "ess"                    # every_step (the report) | ess: when ESS < ess_threshold * N
    ess_threshold: 0.5                   # fraction of N, for resampling: ess
    resampler: "systematic"              # systematic (low variance) | multinomial (the report)
    log_weights: true                    # weights in log space; false: linear, as the report
    joseph_form: true                    # Joseph-form covariance update; false: (I - K H) S, as the report
    # Leave out an observation of a mapped landmark whose innovation lies beyond this chi-square
    # quantile (2 dof) under the reported covariances (a misread label); counted in status as
    # observation_outlier. 0: gate nothing (the simulator has no outliers).
    outlier_gate_probability: 0.0
    # After this many observations in a row beyond the gate, take the next ones until one falls
    # inside again (a filter that lost lock takes the map again instead of gating it for good); 0: never.
    outlier_gate_recovery: 0
    # Learn factors on the observation and the motion noise from landmarks seen again through the
    # odometry (docs/consistency.md); a factor departs from 1 (the noise as told above) only once
    # the data reject the told value. status: observation_noise_factor, motion_noise_factor. The
    # reported covariance takes a larger motion noise at its estimate at once (/diagnostics).
    learn_noise: false
    seed: 0                              # seed of the filter's random generator (runs are reproducible)

    # --- bad input bounds: inputs beyond them are rejected, counted in status and logged ---
    max_landmarks: 1024                  # map capacity
    # Landmarks the error model keeps jointly with the pose; beyond, the least recently observed
    # keep their own covariance and their correlation with the pose only (docs/big_maps.md).
    error_model_window: 1024
    max_landmark_id: 65535               # larger observed or fused ids are rejected (the broker's bound)
    max_observation_range_m: 10.0        # farther observations are rejected
    max_step_distance_m: 1.0             # largest |d| of one control
    max_step_rotation_rad: 3.141592653589793  # largest |dth| of one control
    # The two bounds above also apply between consecutive odometry samples (a jump is rejected).
    max_stamp_lead_s: 5.0                # odometry and observations stamped further ahead of the
                                         # node clock are rejected (before a simulated clock
                                         # runs: ahead of the newest odometry)

    # --- start ---
    initial_pose_from_odometry: true     # start the particles at the first odometry pose
    initial_pose: [0.0, 0.0, 0.0]        # [x m, y m, th rad] in map_frame, when the line above is false
    # The start is unknown (docs/fusion.md, "Alignment"): start at (0, 0, 0) in a frame of the
    # robot's own, <robot_id>/map (the two lines above are not used), and take the broker's fused
    # map in that frame from fused_landmarks (/<robot>/fused_landmarks) once the broker has
    # aligned the frame; until then the robot runs as alone.
    start_unknown: false

    # --- fusion with the landmark broker ---
    fusion_enabled: true                 # send landmark estimates to the broker and apply fused ones
    fusion_mode: "joint_correction"      # replace (the report: particles take the fused estimate) |
                                         # information_update (add the other robots' information to
                                         # each particle's landmark EKF) | joint_correction (move the
                                         # pose and map along the error model's correlations)
    # joint_correction: leave out a fused landmark that disagrees with the robot's other fused
    # landmarks beyond this chi-square quantile (2 dof), given the robot's own correlations;
    # counted as fused_landmark_inconsistent. 0: test nothing.
    fused_landmark_gate_probability: 0.0
    fused_map_correlation: "independent" # joint_correction: the fused estimates' errors independent |
                                         # as_own (correlated as the robot's own estimates of them)
    condition_on_fused: false            # joint_correction: publish the covariance given the last fused
                                         # map; the broker still gets the robot's own
    wait_for_fusion: false               # synchronous runs: finish a step only after the broker answered
    fusion_wait_timeout_s: 2.0           # wall time to wait for the broker before going on alone

    # --- frames and timing ---
    map_frame: ""                        # frame of poses and landmarks; empty: map, or
                                         # <robot_id>/map with start_unknown
    odom_frame: ""                       # frame of the odometry poses; empty: <robot_id>/odom
    base_frame: ""                       # frame of observations and odometry's child; empty: <robot_id>/base_link
    publish_tf: true                     # map -> odom_frame on /tf at every pose (REP 105)
    max_prediction_interval_s: 0.5       # predict on odometry alone once it is this far ahead of the
                                         # last observation; 0: only at observations
    required_output_subscribers: 0       # hold the first step until every output has this many
                                         # matched subscribers (1: a recorder must see step 0)
    visualization_every_n_steps: 10      # particles (while subscribed), path and markers every
                                         # n-th step
    path_max_poses: 10000                # the path keeps the latest poses; 0: the whole run
