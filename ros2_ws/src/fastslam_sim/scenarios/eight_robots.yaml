# Scenario eight_robots: see `description`. Units: metres; radians for computed angles;
# degrees where a key ends in _deg. Step indexing: steps 0 .. steps-1; step k applies
# each robot's control k to its true pose (report eqs. 1-3, noise drawn from motion_R),
# then observes, from the new true pose, every landmark in range and field of view
# (eqs. 4-5, noise drawn from observation_Q).

name: eight_robots                      # scenario name, equal to the file stem
description: >                          # free text (folded), shown in the docs
  Eight robots on a 54 m x 30 m field with 128 landmarks on a 3 m grid, 4 x 4 in each
  of eight 12 m x 12 m cells in a 4 x 2 arrangement, one robot per cell: the stadium
  loops of four_robots, vertical and horizontal alternating like the squares of a
  checkerboard, so every pair of neighbouring robots shares landmarks.
seed: 7                                 # default seed of a run (int >= 0); runs may override it
steps: 500                              # number of simulation steps T (int >= 1)
step_period_s: 0.1                      # [s] wall-clock period of one step in paced playback

field:                                  # [m] the rectangular field, world frame
  x_min: -27.0                          # [m] left edge
  x_max: 27.0                           # [m] right edge
  y_min: -15.0                          # [m] bottom edge
  y_max: 15.0                           # [m] top edge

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
  # a grid with 3 m spacing, 16 columns of 8, 4 x 4 per 12 m cell,
  # numbered column by column from the left, bottom to top
  # column 1: x = -22.5
  - {id: 1, x: -22.5, y: -10.5}
  - {id: 2, x: -22.5, y: -7.5}
  - {id: 3, x: -22.5, y: -4.5}
  - {id: 4, x: -22.5, y: -1.5}
  - {id: 5, x: -22.5, y: 1.5}
  - {id: 6, x: -22.5, y: 4.5}
  - {id: 7, x: -22.5, y: 7.5}
  - {id: 8, x: -22.5, y: 10.5}
  # column 2: x = -19.5
  - {id: 9, x: -19.5, y: -10.5}
  - {id: 10, x: -19.5, y: -7.5}
  - {id: 11, x: -19.5, y: -4.5}
  - {id: 12, x: -19.5, y: -1.5}
  - {id: 13, x: -19.5, y: 1.5}
  - {id: 14, x: -19.5, y: 4.5}
  - {id: 15, x: -19.5, y: 7.5}
  - {id: 16, x: -19.5, y: 10.5}
  # column 3: x = -16.5
  - {id: 17, x: -16.5, y: -10.5}
  - {id: 18, x: -16.5, y: -7.5}
  - {id: 19, x: -16.5, y: -4.5}
  - {id: 20, x: -16.5, y: -1.5}
  - {id: 21, x: -16.5, y: 1.5}
  - {id: 22, x: -16.5, y: 4.5}
  - {id: 23, x: -16.5, y: 7.5}
  - {id: 24, x: -16.5, y: 10.5}
  # column 4: x = -13.5
  - {id: 25, x: -13.5, y: -10.5}
  - {id: 26, x: -13.5, y: -7.5}
  - {id: 27, x: -13.5, y: -4.5}
  - {id: 28, x: -13.5, y: -1.5}
  - {id: 29, x: -13.5, y: 1.5}
  - {id: 30, x: -13.5, y: 4.5}
  - {id: 31, x: -13.5, y: 7.5}
  - {id: 32, x: -13.5, y: 10.5}
  # column 5: x = -10.5
  - {id: 33, x: -10.5, y: -10.5}
  - {id: 34, x: -10.5, y: -7.5}
  - {id: 35, x: -10.5, y: -4.5}
  - {id: 36, x: -10.5, y: -1.5}
  - {id: 37, x: -10.5, y: 1.5}
  - {id: 38, x: -10.5, y: 4.5}
  - {id: 39, x: -10.5, y: 7.5}
  - {id: 40, x: -10.5, y: 10.5}
  # column 6: x = -7.5
  - {id: 41, x: -7.5, y: -10.5}
  - {id: 42, x: -7.5, y: -7.5}
  - {id: 43, x: -7.5, y: -4.5}
  - {id: 44, x: -7.5, y: -1.5}
  - {id: 45, x: -7.5, y: 1.5}
  - {id: 46, x: -7.5, y: 4.5}
  - {id: 47, x: -7.5, y: 7.5}
  - {id: 48, x: -7.5, y: 10.5}
  # column 7: x = -4.5
  - {id: 49, x: -4.5, y: -10.5}
  - {id: 50, x: -4.5, y: -7.5}
  - {id: 51, x: -4.5, y: -4.5}
  - {id: 52, x: -4.5, y: -1.5}
  - {id: 53, x: -4.5, y: 1.5}
  - {id: 54, x: -4.5, y: 4.5}
  - {id: 55, x: -4.5, y: 7.5}
  - {id: 56, x: -4.5, y: 10.5}
  # column 8: x = -1.5
  - {id: 57, x: -1.5, y: -10.5}
  - {id: 58, x: -1.5, y: -7.5}
  - {id: 59, x: -1.5, y: -4.5}
  - {id: 60, x: -1.5, y: -1.5}
  - {id: 61, x: -1.5, y: 1.5}
  - {id: 62, x: -1.5, y: 4.5}
  - {id: 63, x: -1.5, y: 7.5}
  - {id: 64, x: -1.5, y: 10.5}
  # column 9: x = 1.5
  - {id: 65, x: 1.5, y: -10.5}
  - {id: 66, x: 1.5, y: -7.5}
  - {id: 67, x: 1.5, y: -4.5}
  - {id: 68, x: 1.5, y: -1.5}
  - {id: 69, x: 1.5, y: 1.5}
  - {id: 70, x: 1.5, y: 4.5}
  - {id: 71, x: 1.5, y: 7.5}
  - {id: 72, x: 1.5, y: 10.5}
  # column 10: x = 4.5
  - {id: 73, x: 4.5, y: -10.5}
  - {id: 74, x: 4.5, y: -7.5}
  - {id: 75, x: 4.5, y: -4.5}
  - {id: 76, x: 4.5, y: -1.5}
  - {id: 77, x: 4.5, y: 1.5}
  - {id: 78, x: 4.5, y: 4.5}
  - {id: 79, x: 4.5, y: 7.5}
  - {id: 80, x: 4.5, y: 10.5}
  # column 11: x = 7.5
  - {id: 81, x: 7.5, y: -10.5}
  - {id: 82, x: 7.5, y: -7.5}
  - {id: 83, x: 7.5, y: -4.5}
  - {id: 84, x: 7.5, y: -1.5}
  - {id: 85, x: 7.5, y: 1.5}
  - {id: 86, x: 7.5, y: 4.5}
  - {id: 87, x: 7.5, y: 7.5}
  - {id: 88, x: 7.5, y: 10.5}
  # column 12: x = 10.5
  - {id: 89, x: 10.5, y: -10.5}
  - {id: 90, x: 10.5, y: -7.5}
  - {id: 91, x: 10.5, y: -4.5}
  - {id: 92, x: 10.5, y: -1.5}
  - {id: 93, x: 10.5, y: 1.5}
  - {id: 94, x: 10.5, y: 4.5}
  - {id: 95, x: 10.5, y: 7.5}
  - {id: 96, x: 10.5, y: 10.5}
  # column 13: x = 13.5
  - {id: 97, x: 13.5, y: -10.5}
  - {id: 98, x: 13.5, y: -7.5}
  - {id: 99, x: 13.5, y: -4.5}
  - {id: 100, x: 13.5, y: -1.5}
  - {id: 101, x: 13.5, y: 1.5}
  - {id: 102, x: 13.5, y: 4.5}
  - {id: 103, x: 13.5, y: 7.5}
  - {id: 104, x: 13.5, y: 10.5}
  # column 14: x = 16.5
  - {id: 105, x: 16.5, y: -10.5}
  - {id: 106, x: 16.5, y: -7.5}
  - {id: 107, x: 16.5, y: -4.5}
  - {id: 108, x: 16.5, y: -1.5}
  - {id: 109, x: 16.5, y: 1.5}
  - {id: 110, x: 16.5, y: 4.5}
  - {id: 111, x: 16.5, y: 7.5}
  - {id: 112, x: 16.5, y: 10.5}
  # column 15: x = 19.5
  - {id: 113, x: 19.5, y: -10.5}
  - {id: 114, x: 19.5, y: -7.5}
  - {id: 115, x: 19.5, y: -4.5}
  - {id: 116, x: 19.5, y: -1.5}
  - {id: 117, x: 19.5, y: 1.5}
  - {id: 118, x: 19.5, y: 4.5}
  - {id: 119, x: 19.5, y: 7.5}
  - {id: 120, x: 19.5, y: 10.5}
  # column 16: x = 22.5
  - {id: 121, x: 22.5, y: -10.5}
  - {id: 122, x: 22.5, y: -7.5}
  - {id: 123, x: 22.5, y: -4.5}
  - {id: 124, x: 22.5, y: -1.5}
  - {id: 125, x: 22.5, y: 1.5}
  - {id: 126, x: 22.5, y: 4.5}
  - {id: 127, x: 22.5, y: 7.5}
  - {id: 128, x: 22.5, y: 10.5}

robots:                                 # simulated robots, in this order
  - name: robot1                        # ROS name token; cell (-18.0, -6.0), vertical stadium
    start_pose: {x: -21.0, y: -10.0, theta_deg: 90.0}  # x [m], y [m], heading [deg]
    # Controls: consecutive segments of constant control, each `steps` long, with forward
    # distance d [m] per step and a heading change turn_deg [deg] in total, spread evenly
    # over its steps (or `dth` [rad] per step instead). They must add up to `steps`.
    # A clockwise stadium: 9 m straight (8.5 m the first time), a U-turn of radius
    # 3 m to the right, 9 m back, a U-turn to the lane start, and again: 1.36 laps.
    # Every robot uses these controls; starting headings alternate between north (a
    # vertical stadium reaching into the cells above and below) and west (a
    # horizontal one reaching into the cells left and right) like a checkerboard.
    controls: &stadium_loop             # YAML anchor, reused by every robot
      segments:                         # runs of constant control, in order
        - {steps: 85, d: 0.1, turn_deg: 0.0}  # first lane, from 0.5 m in
        - {steps: 94, d: 0.1, turn_deg: -180.0}  # U-turn right, radius 3 m
        - {steps: 90, d: 0.1, turn_deg: 0.0}  # second lane
        - {steps: 94, d: 0.1, turn_deg: -180.0}  # U-turn right, to the start
        - {steps: 90, d: 0.1, turn_deg: 0.0}  # first lane again
        - {steps: 47, d: 0.1, turn_deg: -90.0}  # the first half of the U-turn
  - name: robot2                        # ROS name token; cell (-6.0, -6.0), horizontal stadium
    start_pose: {x: -2.0, y: -9.0, theta_deg: 180.0}  # x [m], y [m], heading [deg]
    controls: *stadium_loop             # robot1's controls
  - name: robot3                        # ROS name token; cell (6.0, -6.0), vertical stadium
    start_pose: {x: 3.0, y: -10.0, theta_deg: 90.0}  # x [m], y [m], heading [deg]
    controls: *stadium_loop             # robot1's controls
  - name: robot4                        # ROS name token; cell (18.0, -6.0), horizontal stadium
    start_pose: {x: 22.0, y: -9.0, theta_deg: 180.0}  # x [m], y [m], heading [deg]
    controls: *stadium_loop             # robot1's controls
  - name: robot5                        # ROS name token; cell (-18.0, 6.0), horizontal stadium
    start_pose: {x: -14.0, y: 3.0, theta_deg: 180.0}  # x [m], y [m], heading [deg]
    controls: *stadium_loop             # robot1's controls
  - name: robot6                        # ROS name token; cell (-6.0, 6.0), vertical stadium
    start_pose: {x: -9.0, y: 2.0, theta_deg: 90.0}  # x [m], y [m], heading [deg]
    controls: *stadium_loop             # robot1's controls
  - name: robot7                        # ROS name token; cell (6.0, 6.0), horizontal stadium
    start_pose: {x: 10.0, y: 3.0, theta_deg: 180.0}  # x [m], y [m], heading [deg]
    controls: *stadium_loop             # robot1's controls
  - name: robot8                        # ROS name token; cell (18.0, 6.0), vertical stadium
    start_pose: {x: 15.0, y: 2.0, theta_deg: 90.0}  # x [m], y [m], heading [deg]
    controls: *stadium_loop             # robot1's controls
