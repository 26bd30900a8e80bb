"""fastslam_bringup."""
