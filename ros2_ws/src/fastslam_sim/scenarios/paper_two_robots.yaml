# Scenario paper_two_robots: see `description`. Units: metres; radians for computed angles;
# degrees where a key ends in _deg. Step indexing: steps 0 .. steps-1; step k applies
# each robot's control k to its true pose (report eqs. 1-3, noise drawn from motion_R),
# then observes, from the new true pose, every landmark in range and field of view
# (eqs. 4-5, noise drawn from observation_Q).

name: paper_two_robots                  # scenario name, equal to the file stem
description: >                          # free text (folded), shown in the docs
  The two-robot experiment of the report (section 4.2): 24 landmarks in four columns
  of six on a 16 m x 20 m field. The robots start from opposite poses with respect
  to (0, 0) (robot2 at (-x0, -y0, theta0 + pi)) and get identical controls, so their
  noise-free paths are point reflections of each other. Each drives a clockwise
  stadium loop around a middle column, robot1 around column 2 (x = -2), robot2
  around column 3 (x = 2), and sees the three columns nearest to it (18 landmarks);
  together they see all 24. Robot1 first sees column 3, which robot2 has seen from
  the start, near the end of its first U-turn, and robot2 column 2 likewise: the
  first common landmark comes at about step 170, in the middle two columns (ids 7
  to 18, which hold the report's commonly observed landmarks 12 to 16).
seed: 7                                 # default seed of a run (int >= 0); runs may override it
steps: 500                              # number of simulation steps T (int >= 1)
step_period_s: 0.1                      # [s] wall-clock period of one step in paced playback

field:                                  # [m] the rectangular field, world frame
  x_min: -8.0                           # [m] left edge
  x_max: 8.0                            # [m] right edge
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
  # four columns of six, 4 m apart in x and 2 m in y, numbered column by column from
  # the left, bottom to top; the middle two columns hold ids 7 to 18
  # column 1: x = -6.0
  - {id: 1, x: -6.0, y: -5.0}
  - {id: 2, x: -6.0, y: -3.0}
  - {id: 3, x: -6.0, y: -1.0}
  - {id: 4, x: -6.0, y: 1.0}
  - {id: 5, x: -6.0, y: 3.0}
  - {id: 6, x: -6.0, y: 5.0}
  # column 2: x = -2.0
  - {id: 7, x: -2.0, y: -5.0}
  - {id: 8, x: -2.0, y: -3.0}
  - {id: 9, x: -2.0, y: -1.0}
  - {id: 10, x: -2.0, y: 1.0}
  - {id: 11, x: -2.0, y: 3.0}
  - {id: 12, x: -2.0, y: 5.0}
  # column 3: x = 2.0
  - {id: 13, x: 2.0, y: -5.0}
  - {id: 14, x: 2.0, y: -3.0}
  - {id: 15, x: 2.0, y: -1.0}
  - {id: 16, x: 2.0, y: 1.0}
  - {id: 17, x: 2.0, y: 3.0}
  - {id: 18, x: 2.0, y: 5.0}
  # column 4: x = 6.0
  - {id: 19, x: 6.0, y: -5.0}
  - {id: 20, x: 6.0, y: -3.0}
  - {id: 21, x: 6.0, y: -1.0}
  - {id: 22, x: 6.0, y: 1.0}
  - {id: 23, x: 6.0, y: 3.0}
  - {id: 24, x: 6.0, y: 5.0}

robots:                                 # simulated robots, in this order
  - name: robot1                        # ROS name token, also its namespace
    start_pose: {x: -4.0, y: -6.5, theta_deg: 90.0}  # x [m], y [m], heading [deg]
    # Controls: consecutive segments of constant control, each `steps` long, with forward
    # distance d [m] per step and a heading change turn_deg [deg] in total, spread evenly
    # over its steps (or `dth` [rad] per step instead). They must add up to `steps`.
    # A clockwise stadium loop: up the lane x = -4, a U-turn of radius 1.5 m to the
    # right, down the lane x = -1, a U-turn back to the start, and up x = -4 again.
    controls: &stadium_loop             # &: a YAML anchor, reused by robot2
      segments:                         # runs of constant control, in order
        - {steps: 130, d: 0.1, turn_deg: 0.0}  # up x = -4, y from -6.5 to 6.5
        - {steps: 47, d: 0.1, turn_deg: -180.0}  # U-turn right, radius 1.5 m
        - {steps: 130, d: 0.1, turn_deg: 0.0}  # down x = -1
        - {steps: 47, d: 0.1, turn_deg: -180.0}  # U-turn right, to the start
        - {steps: 146, d: 0.1, turn_deg: 0.0}  # up x = -4 again, to y = 8.1
  - name: robot2                        # ROS name token, also its namespace
    start_pose: {x: 4.0, y: 6.5, theta_deg: -90.0}  # (-x0, -y0, theta0 + 180 deg) of robot1
    controls: *stadium_loop             # identical controls (alias of robot1's)
