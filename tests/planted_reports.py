"""Three robots' reports to the broker, one of them with its map 0.4 m off (a test helper).

    python planted_reports.py

Publishes on /fleet/landmark_estimates, as robot1, robot2 and robot3, estimates of the
landmarks each sees (the truth plus seeded noise of 0.07 m, stated as 0.1 m: conservative as the robots are; robot3's
moved 0.4 m along x), one step at a time, each answered on the broker's latched map before
the next, for STEPS steps; then prints, as one JSON object, the broker's last health report
(its values, level and message) and the contributors of its last fused map.
"""
import json

import numpy as np
import rclpy
from clockless_inputs import DT, QOS, T0, NodeUnderTest
from fastslam_msgs.msg import LandmarkEstimate, LandmarkEstimateArray
from fastslam_util.conversions import seconds_to_stamp
from fastslam_util.qos import LATEST_QOS
from std_msgs.msg import Header

STEPS = 12
# robot3 sees only landmarks both others see: a partner that met it alone would gather
# evidence against it too (docs/consistency.md)
SEEN = {'robot1': range(1, 6), 'robot2': range(3, 8), 'robot3': range(3, 6)}
OFFSET = {'robot3': 0.4}
VARIANCE = 0.01


def reports(source, step, rng):
    landmarks = [LandmarkEstimate(
        landmark_id=i, x=float(i) + OFFSET.get(source, 0.0) + rng.normal(0.0, 0.07),
        y=0.5 * i + rng.normal(0.0, 0.07), covariance=[VARIANCE, 0.0, 0.0, VARIANCE],
        observation_count=step + 1, contributing_robots=[source]) for i in SEEN[source]]
    return LandmarkEstimateArray(header=Header(stamp=seconds_to_stamp(T0 + DT * step),
                                               frame_id='map'),
                                 source=source, step=step, landmarks=landmarks)


def main():
    rclpy.init()
    node = rclpy.create_node('planted_reports')
    fusion = NodeUnderTest(node, '/fleet/fused_landmarks', 'landmark_broker: fusion')
    contributors = []
    node.create_subscription(
        LandmarkEstimateArray, '/fleet/fused_landmarks',
        lambda msg: contributors.append(sorted({r for e in msg.landmarks
                                                for r in e.contributing_robots})),
        LATEST_QOS)
    publisher = node.create_publisher(LandmarkEstimateArray, '/fleet/landmark_estimates', QOS)
    fusion.matched([publisher])
    rng = np.random.default_rng(0)
    for step in range(STEPS):
        for source in SEEN:
            publisher.publish(reports(source, step, rng))
        fusion.answered(step)
    # the health report of the last step (the broker reports once a second)
    fusion.wait(lambda: fusion.health and fusion.health[-1].get('step') == str(STEPS - 1))
    level, message = fusion.messages[-1] if fusion.messages else (None, '')
    print(json.dumps({'values': fusion.health[-1] if fusion.health else {}, 'level': level,
                      'message': message, 'contributors': contributors[-1:]}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
