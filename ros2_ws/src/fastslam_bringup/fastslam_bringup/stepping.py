"""The robot parameters a run's stepping mode sets (shared by run_scenario and the launch file)."""


def robot_stepping_parameters(synchronous, fusion):
    """FastSLAM node parameters that follow from the run's stepping mode and fusion.

    A synchronous robot waits for the broker's answer to each step (with fusion), and never
    predicts on odometry alone: every step brings an observation set, and a robot catching
    up (restarted, or reading its odometry ahead of its observations) would otherwise
    predict past observations still queued and reject them as out of order.
    """
    parameters = {'fusion_enabled': fusion, 'wait_for_fusion': fusion and synchronous}
    if synchronous:
        parameters['max_prediction_interval_s'] = 0.0
    return parameters
