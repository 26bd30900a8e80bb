"""fastslam_mrclam."""
