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

fastslam_node:
  # R, per control = per odometry increment (mean 15.0 ms). At 15 ms the residual
  # of the commanded (v dt, w dt) against the true increment is Vicon jitter; what matters is how
  # odometry drifts between landmark sightings, so the mean square residual of the motion over
  # windows of n increments, divided by n, is the per-control variance of a random walk that
  # spreads as far:
  #      1 increments ( 0.01 s): along 2.04e-07 m^2, heading 9.39e-06 rad^2
  #     13 increments ( 0.20 s): along 1.14e-06 m^2, heading 4.91e-05 rad^2
  #     67 increments ( 1.01 s): along 2.69e-06 m^2, heading 3.26e-05 rad^2
  #    335 increments ( 5.04 s): along 5.05e-06 m^2, heading 2.44e-05 rad^2
  #    670 increments (10.09 s): along 6.91e-06 m^2, heading 2.57e-05 rad^2
  # The along-track value grows with the window: the commands are not what the wheels did
  # (speed in turns is lower than commanded), a systematic error. The heading value peaks at one
  # step (0.2 s): the robots follow their commands ~0.2 s late, so turns start and stop late.
  # R is the 5 s value, bias included (the order of the time between sightings), not inflated
  # further. The node adds R per control whatever the motion, so a still robot (~13% of the
  # rows) diffuses too: 1 sigma over 100 s, 0.18 m and 0.40 rad.
  motion_noise: [5.05e-06, 0.0, 0.0, 2.44e-05]
  # Q for observations without a covariance of their own; every imported one has its own.
  observation_noise: [0.04, 0.0, 0.0, 0.04]
  max_observation_range_m: 12.0   # ranges in the data reach 8.4 m; a farther one would reject its whole set
  max_step_distance_m: 0.5        # |d| of one increment: at most 0.086 m/s over a 1.4 s odometry gap
  max_step_rotation_rad: 1.0      # |dth| of one increment: at most 0.57 rad/s over 1.4 s
  initial_pose_from_odometry: true  # odometry starts at the true start pose (the dataset gives it)
  resampling: "ess"
  ess_threshold: 0.5
  visualization_every_n_steps: 25  # particles, path and markers every 5 s of data
