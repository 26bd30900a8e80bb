"""Plumbing shared by the node packages of the multi-robot FastSLAM system.

ROS-free (standard library and numpy): :mod:`.rules` (angle wrapping, covariance validity),
:mod:`.errors` (error base classes), :mod:`.lockstep`. The rest needs rclpy or messages:
:mod:`.node` (``main()`` and shutdown), :mod:`.qos`, :mod:`.parameters`,
:mod:`.conversions` (stamps, orientations), :mod:`.input_feeder` (base node of the
simulator and the bag player). Importing the package imports none of them.
"""
