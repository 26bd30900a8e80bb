"""Plumbing shared by the node packages of the multi-robot FastSLAM system.

ROS-free (standard library only): :mod:`.errors` (error base classes). The rest needs rclpy
or messages: :mod:`.node` (``main()`` and shutdown), :mod:`.qos`, :mod:`.parameters`,
:mod:`.conversions` (stamps, orientations). Importing the package imports none of them.
"""
