"""Plumbing shared by the node packages of the multi-robot FastSLAM system.

ROS-free (standard library only): :mod:`.errors` (error base classes), :mod:`.lockstep`
(the feeders' bookkeeping of the robots' steps). The rest needs rclpy or messages:
:mod:`.node` (``main()`` and shutdown), :mod:`.qos`, :mod:`.parameters`, :mod:`.conversions`
(stamps, orientations), :mod:`.input_feeder` (base node of the world simulator and the bag
player). Importing the package imports none of them.
"""
