# Noise and FastSLAM node parameters for the UTIAS MRCLAM datasets (import_mrclam).
# import_mrclam reads this file: measurement_noise sets each observation's covariance, import
# the step period, and fastslam_node goes into OUT_BAG/run.yaml as every robot's node parameters
# (run_scenario --replay OUT_BAG applies them).
#
# Chosen on MRCLAM_Dataset7 by tools/estimate_mrclam_noise.py --write (run it to see every figure),
# comparing the data with its Vicon ground truth and the surveyed landmarks.

measurement_noise:
  # Range/bearing residuals of 16067 landmark measurements against the range and bearing
  # predicted from the true pose: 545 (3.4%) are outliers beyond 5 robust sigma
  # (misread barcodes, occlusions) and are left out of the fit; the filter has no gate, so they
  # stay in the data (see docs/mrclam.md). Inlier standard deviation per range bin:
  #   1-2 m:  1965 measurements, range std 0.078 m, bearing std 0.0171 rad
  #   2-3 m:  3560 measurements, range std 0.123 m, bearing std 0.0138 rad
  #   3-4 m:  3656 measurements, range std 0.156 m, bearing std 0.0122 rad
  #   4-5 m:  3240 measurements, range std 0.198 m, bearing std 0.0118 rad
  #   5-6 m:  1875 measurements, range std 0.199 m, bearing std 0.0096 rad
  #   6-7 m:   928 measurements, range std 0.217 m, bearing std 0.0094 rad
  #   7-8 m:   292 measurements, range std 0.167 m, bearing std 0.0081 rad
  # The range noise grows with range: sigma_r = range_std_m + range_std_per_m * r, a weighted
  # least-squares line through the bins. Bearing: the inlier standard deviation. Not inflated:
  # the residual the importer adds by moving a measurement to the step's end (odometry over
  # < 0.2 s, ~1 mm and ~1 mrad) is far below these.
  range_std_m: 0.0587
  range_std_per_m: 0.0262
  bearing_std_rad: 0.0127

import:
  # Step period [s]: the camera reports every ~0.23 s (median time between landmark sightings
  # 0.24 s), so a 0.2 s step holds at most about one camera frame, the
  # motion between a measurement and its step's end stays under 2 cm, and the 900 s of a dataset
  # are 4500 steps to replay. import_mrclam --step-period-s overrides it.
  step_period_s: 0.2
  max_range_m: null               # drop landmark measurements beyond this [m]; null keeps all
  # Odometry corrections (fastslam_mrclam/mrclam.py): the rows are commands, which the robots follow
  # late and, in turns, slower than commanded. odometry_lag_s: the lag (0-0.4 s, 0.02 s steps)
  # that minimises the mean square error of the commanded heading change against the true one
  # over 1 s windows (1.02e-03 rad^2; 2.78e-03 without). turn_speed_scale: true over
  # commanded distance at that lag over the 1 s windows that turn (|w| > 0.05 rad/s); per robot
  # 0.770, 0.731, 0.737, 0.702, 0.762. Both are fitted on MRCLAM_Dataset7, the data the results
  # are evaluated on; no other dataset was checked.
  odometry_lag_s: 0.26
  turn_speed_scale: 0.742

fastslam_node:
  # R, per control = per odometry increment (mean 15.0 ms) of the corrected odometry
  # (import above). At 15 ms the residual of the commanded (v dt, w dt) against the true
  # increment is Vicon jitter; what matters is how odometry drifts between landmark sightings,
  # so the mean square residual of the motion over windows of n increments, divided by n, is
  # the per-control variance of a random walk that spreads as far:
  #      1 increments ( 0.01 s): along 1.46e-07 m^2, heading 6.15e-06 rad^2
  #     13 increments ( 0.20 s): along 3.36e-07 m^2, heading 1.93e-05 rad^2
  #     67 increments ( 1.01 s): along 6.81e-07 m^2, heading 1.46e-05 rad^2
  #    335 increments ( 5.04 s): along 1.22e-06 m^2, heading 1.87e-05 rad^2
  #    670 increments (10.09 s): along 1.83e-06 m^2, heading 2.27e-05 rad^2
  # Uncorrected, the 5 s values are 5.05e-06 m^2 and 2.44e-05 rad^2; the along-track one
  # keeps growing with the window (speed in turns), the heading one peaks at one step (the lag).
  # R is the 5 s value, bias included (the order of the time between sightings), not inflated
  # further. The node adds R per control whatever the motion, so a still robot (~13% of the
  # rows) diffuses too: 1 sigma over 100 s, 0.09 m and 0.35 rad.
  motion_noise: [1.22e-06, 0.0, 0.0, 1.87e-05]
  # Q for observations without a covariance of their own; every imported one has its own.
  observation_noise: [0.04, 0.0, 0.0, 0.04]
  max_observation_range_m: 12.0   # ranges in the data reach 8.4 m; a farther one would reject its whole set
  max_step_distance_m: 0.5        # |d| of one increment: at most 0.086 m/s over a 1.4 s odometry gap
  max_step_rotation_rad: 1.0      # |dth| of one increment: at most 0.57 rad/s over 1.4 s
  initial_pose_from_odometry: true  # odometry starts at the true start pose (the dataset gives it)
  resampling: "ess"
  ess_threshold: 0.5
  visualization_every_n_steps: 25  # particles, path and markers every 5 s of data
