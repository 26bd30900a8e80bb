# Noise and FastSLAM node parameters for the UTIAS MRCLAM datasets (import_mrclam).
# import_mrclam reads this file: measurement_noise sets each observation's covariance, import
# the step period, and fastslam_node goes into OUT_BAG/run.yaml as every robot's node parameters
# (run_scenario --replay OUT_BAG applies them).
#
# Chosen on MRCLAM_Dataset7, 0.0-445.7 s of its step grid, fractions 0-0.5,
# by tools/estimate_mrclam_noise.py --write (run it to see every figure), comparing the data
# with its own SLAM estimates (--reference slam, 8 passes from no correction; the noise kept).

measurement_noise:
  # The noise values of this file (range_std_m, range_std_per_m, bearing_std_rad and
  # fastslam_node's motion_noise*) are not fitted here: properties of the robots' camera and
  # odometry, fitted once against Vicon (tools/estimate_mrclam_noise.py --fit-span 0,0.5 on
  # Dataset 7). The residual figures in the comments are against the SLAM estimates.
  # Range/bearing residuals of 8438 landmark measurements against the range and bearing
  # predicted from the true pose: 232 (2.7%) are outliers beyond 5 robust sigma
  # (misread barcodes, occlusions) and are left out of the fit; they stay in the data, for the
  # filter's gate (fastslam_node below). Inlier standard deviation per range bin:
  #   1-2 m:   801 measurements, range std 0.078 m, bearing std 0.0222 rad
  #   2-3 m:  1550 measurements, range std 0.112 m, bearing std 0.0179 rad
  #   3-4 m:  2045 measurements, range std 0.150 m, bearing std 0.0157 rad
  #   4-5 m:  2034 measurements, range std 0.176 m, bearing std 0.0163 rad
  #   5-6 m:  1143 measurements, range std 0.205 m, bearing std 0.0165 rad
  #   6-7 m:   427 measurements, range std 0.240 m, bearing std 0.0171 rad
  #   7-8 m:   205 measurements, range std 0.161 m, bearing std 0.0157 rad
  # The range noise grows with range: sigma_r = range_std_m + range_std_per_m * r, a weighted
  # least-squares line through the bins. Bearing: the inlier standard deviation. Not inflated:
  # the residual the importer adds by moving a measurement to the step's end (odometry over
  # < 0.2 s, ~1 mm and ~1 mrad) is far below these.
  range_std_m: 0.0645
  range_std_per_m: 0.0253
  bearing_std_rad: 0.0115

import:
  # Step period [s]: the camera reports every ~0.23 s (median time between landmark sightings
  # 0.24 s), so a 0.2 s step holds at most about one camera frame, the
  # motion between a measurement and its step's end stays under 2 cm, and the 900 s of a dataset
  # are 4500 steps to replay. import_mrclam --step-period-s overrides it.
  step_period_s: 0.2
  max_range_m: null               # drop landmark measurements beyond this [m]; null keeps all
  # Odometry corrections (fastslam_mrclam/mrclam_conversion.py): the rows are commands, which the robots follow
  # late and, in turns, slower than commanded. odometry_lag_s: the lag (0-0.4 s, 0.02 s steps)
  # that minimises the mean square error of the commanded heading change against the true one
  # over 1 s windows (1.93e-03 rad^2; 4.09e-03 without). turn_speed_scale: true over
  # commanded distance at that lag over the 1 s windows that turn (|w| > 0.05 rad/s); per robot
  # 0.743, 0.665, 0.695, 0.689, 0.786. Fitted on MRCLAM_Dataset7,
  # 0.0-445.7 s of its step grid, fractions 0-0.5.
  odometry_lag_s: 0.3
  turn_speed_scale: 0.71
  # straight_speed_scale: true over commanded distance over the 1 s windows without a turning
  # row; turn_rate_scale: least-squares slope of the true on the commanded heading change over
  # the 1 s windows that turn throughout (both at the lag above).
  straight_speed_scale: 1.014
  turn_rate_scale: 0.94
  # measurement_delay_s: the camera's measurements are older than their stamps: least-squares
  # slope of the inlier bearing residual on the true (Vicon) turn rate.
  measurement_delay_s: 0.018

fastslam_node:
  # R(u), per control = per odometry increment (mean 15.7 ms) of the corrected odometry
  # (import above). At 15 ms the residual of the commanded (v dt, w dt) against the true
  # increment is Vicon jitter; what matters is how odometry drifts between landmark sightings,
  # so the mean square residual of the motion over windows of n increments, divided by n, is
  # the per-control variance of a random walk that spreads as far:
  #      1 increments ( 0.01 s): along 5.68e-07 m^2, heading 4.03e-06 rad^2
  #     13 increments ( 0.20 s): along 3.71e-06 m^2, heading 2.37e-05 rad^2
  #     67 increments ( 1.05 s): along 6.65e-06 m^2, heading 2.85e-05 rad^2
  #    335 increments ( 5.27 s): along 7.94e-06 m^2, heading 3.34e-05 rad^2
  #    670 increments (10.54 s): along 8.19e-06 m^2, heading 3.97e-05 rad^2
  # Uncorrected, the 5 s values are 1.36e-05 m^2 and 4.31e-05 rad^2. The heading error
  # comes from turning, not from time: a variance per control, per metre and per radian is
  # fitted (non-negative least squares) to the 5 s windows' squared errors:
  #   var_d  = 7.94e-06 + 0 |d|
  #   var_th = 8.21e-07 + 0 |d| + 0.0185 |dth|
  # (moving time and distance are nearly collinear here: the robots drive at one speed, so the
  # split of var_d between "per control" and "per metre" is not determined, its size is).
  # The node's R(u) = motion_noise + diag(motion_noise_per_m) |d| + diag(motion_noise_per_rad) |dth|
  # is that fit times 1.5, the margin for what a random walk does not model (the
  # robots' slow heading drift, the timing jitter), chosen in docs/mrclam.md on the same part.
  motion_noise: [2.17e-06, 0.0, 0.0, 3.45e-06]
  motion_noise_per_m: [0.0, 0.0]
  motion_noise_per_rad: [0.0, 0.0148]
  # The measurements have heavy tails (misread barcodes, occlusions: the outliers above): an
  # observation beyond the 0.999 chi-square quantile of its innovation is left out, and after
  # 5 in a row the next ones are taken until one falls inside (a robot that lost lock
  # takes the map again). docs/mrclam.md measures both.
  outlier_gate_probability: 0.999
  outlier_gate_recovery: 5
  # Q for observations without a covariance of their own; every imported one has its own.
  observation_noise: [0.04, 0.0, 0.0, 0.04]
  max_observation_range_m: 12.0   # ranges in the data reach 8.4 m; a farther one would reject its whole set
  max_step_distance_m: 0.5        # |d| of one increment: at most 0.086 m/s over a 1.4 s odometry gap
  max_step_rotation_rad: 1.0      # |dth| of one increment: at most 0.57 rad/s over 1.4 s
  initial_pose_from_odometry: true  # odometry starts at the true start pose (the dataset gives it)
  # FastSLAM 2.0's proposal (each pose sampled given the step's observations): on the fitted
  # part more accurate than 1.0 at the same consistency (docs/mrclam.md).
  proposal: "fastslam2"
  resampling: "ess"
  ess_threshold: 0.5
  visualization_every_n_steps: 25  # particles, path and markers every 5 s of data
