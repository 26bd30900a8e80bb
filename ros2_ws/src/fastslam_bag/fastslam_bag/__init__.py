"""fastslam_bag."""
