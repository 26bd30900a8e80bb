# Scenario two_robots_disjoint: see `description`. Units: metres; radians for computed angles;
# degrees where a key ends in _deg. Step indexing: steps 0 .. steps-1; step k applies
# each robot's control k to its true pose (report eqs. 1-3, noise drawn from motion_R),
# then observes, from the new true pose, every landmark in range and field of view
# (eqs. 4-5, noise drawn from observation_Q).

name: two_robots_disjoint               # scenario name, equal to the file stem
description: >                          # free text (folded), shown in the docs
  Two robots that never observe a common landmark: the four columns of
  paper_two_robots pulled apart into two groups of two, 12 m apart (24 landmarks on
  a 26 m x 20 m field). Each robot drives a stadium loop inside its own group, robot1
  clockwise on the left, robot2 counter-clockwise on the right (mirror images), with
  the noise and timing of paper_two_robots. Each sees its own 12 landmarks only; the
  closest a robot's noise-free path comes to the other group is 10 m, 6 m beyond the
  sensor range, far more than the drift of the noisy truth over 500 steps. With no
  shared landmark, multi-robot FastSLAM must match single-robot FastSLAM here.
seed: 7                                 # default seed of a run (int >= 0); runs may override it
steps: 500                              # number of simulation steps T (int >= 1)
step_period_s: 0.1                      # [s] wall-clock period of one step in paced playback

field:                                  # [m] the rectangular field, world frame
  x_min: -13.0                          # [m] left edge
  x_max: 13.0                           # [m] right edge
  y_min: -10.0                          # [m] bottom edge
  y_max: 10.0                           # [m] top edge

sensor:                                 # landmark sensor (report section 2.2); optional
  max_range_m: 4.0                      # [m] visible if true distance <= this (default 4.0)
  fov_deg: 180.0                        # [deg] full field of view centred on the heading;
                                        # visible if |true bearing| <= fov_deg / 2, so a
                                        # landmark exactly abeam counts (default 180.0)

noise:                                  # noise of the simulated world
  # Covariance R of the control noise (v1 [m], v2 [rad]) added to the commanded (d, dth)
  # of every step: [[var v1 [m^2], cov [m rad]], [cov [m rad], var v2 [rad^2]]].
  motion_R: [[1.0e-4, 0.0], [0.0, 1.0e-5]]  # std 1 cm and 0.18 deg per step
  # Covariance Q [m^2] of the observation noise (w_x, w_y), robot frame (x ahead, y left).
  observation_Q: [[0.01, 0.0], [0.0, 0.01]]  # std 10 cm per axis

landmarks:                              # labelled landmarks: id (int >= 0, unique), x, y [m]
  # four columns of six, numbered column by column from the left, bottom to top:
  # ids 1 to 12 are robot1's group, ids 13 to 24 robot2's
  # column 1: x = -10.0
  - {id: 1, x: -10.0, y: -5.0}
  - {id: 2, x: -10.0, y: -3.0}
  - {id: 3, x: -10.0, y: -1.0}
  - {id: 4, x: -10.0, y: 1.0}
  - {id: 5, x: -10.0, y: 3.0}
  - {id: 6, x: -10.0, y: 5.0}
  # column 2: x = -6.0
  - {id: 7, x: -6.0, y: -5.0}
  - {id: 8, x: -6.0, y: -3.0}
  - {id: 9, x: -6.0, y: -1.0}
  - {id: 10, x: -6.0, y: 1.0}
  - {id: 11, x: -6.0, y: 3.0}
  - {id: 12, x: -6.0, y: 5.0}
  # column 3: x = 6.0
  - {id: 13, x: 6.0, y: -5.0}
  - {id: 14, x: 6.0, y: -3.0}
  - {id: 15, x: 6.0, y: -1.0}
  - {id: 16, x: 6.0, y: 1.0}
  - {id: 17, x: 6.0, y: 3.0}
  - {id: 18, x: 6.0, y: 5.0}
  # column 4: x = 10.0
  - {id: 19, x: 10.0, y: -5.0}
  - {id: 20, x: 10.0, y: -3.0}
  - {id: 21, x: 10.0, y: -1.0}
  - {id: 22, x: 10.0, y: 1.0}
  - {id: 23, x: 10.0, y: 3.0}
  - {id: 24, x: 10.0, y: 5.0}

robots:                                 # simulated robots, in this order
  - name: robot1                        # ROS name token, also its namespace
    start_pose: {x: -8.0, y: -6.5, theta_deg: 90.0}  # x [m], y [m], heading [deg]
    # Controls: consecutive segments of constant control, each `steps` long, with forward
    # distance d [m] per step and a heading change turn_deg [deg] in total, spread evenly
    # over its steps (or `dth` [rad] per step instead). They must add up to `steps`.
    # Clockwise stadium loop around column 2: up x = -8, down x = -4.
    controls:
      segments:                         # runs of constant control, in order
        - {steps: 130, d: 0.1, turn_deg: 0.0}  # up x = -8, y from -6.5 to 6.5
        - {steps: 63, d: 0.1, turn_deg: -180.0}  # U-turn right, radius 2 m
        - {steps: 130, d: 0.1, turn_deg: 0.0}  # down x = -4
        - {steps: 63, d: 0.1, turn_deg: -180.0}  # U-turn right, to the start
        - {steps: 114, d: 0.1, turn_deg: 0.0}  # up x = -8 again
  - name: robot2                        # ROS name token, also its namespace
    start_pose: {x: 8.0, y: -6.5, theta_deg: 90.0}  # mirror image of robot1 in x = 0
    # Counter-clockwise stadium loop around column 3: up x = 8, down x = 4.
    controls:
      segments:                         # runs of constant control, in order
        - {steps: 130, d: 0.1, turn_deg: 0.0}  # up x = 8
        - {steps: 63, d: 0.1, turn_deg: 180.0}  # U-turn left, radius 2 m
        - {steps: 130, d: 0.1, turn_deg: 0.0}  # down x = 4
        - {steps: 63, d: 0.1, turn_deg: 180.0}  # U-turn left, to the start
        - {steps: 114, d: 0.1, turn_deg: 0.0}  # up x = 8 again
