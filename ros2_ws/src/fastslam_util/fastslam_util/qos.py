"""QoS profiles of the system's topics: every topic is reliable.

A reliable writer re-sends a sample until every matched reader acknowledged it, but a
KEEP_LAST history drops its oldest sample when full, acknowledged or not, and Fast DDS
collects acknowledgements with its heartbeats, every 3 s. So the depth of a writer's
history is a matter of time, not of bursts: it must hold a few seconds of samples, or one
that a loaded reader (a recorder) missed can no longer be re-sent. Volatile writers free
acknowledged samples, so a depth costs memory only while a reader lags; transient-local
ones keep ``depth`` samples for late joiners. The depths each node chose, and what
shorter ones lost, are in docs/nodes.md.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def reliable_keep_last(depth, durability=DurabilityPolicy.VOLATILE):
    """A reliable KEEP_LAST profile of ``depth`` samples."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=durability, history=HistoryPolicy.KEEP_LAST)


def reliable_keep_all(durability=DurabilityPolicy.VOLATILE):
    """A reliable KEEP_ALL profile (a reader that must never drop a sample: a recorder)."""
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=durability)


#: Latest state sent once (the true map, the recorder's readiness): a late joiner gets it.
LATCHED_QOS = reliable_keep_last(1, DurabilityPolicy.TRANSIENT_LOCAL)
