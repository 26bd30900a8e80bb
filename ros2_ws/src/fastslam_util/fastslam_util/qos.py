"""QoS profiles of the system's topics: every topic is reliable.

A reliable writer re-sends a sample until every matched reader acknowledged it, but a
KEEP_LAST history drops its oldest sample when full, acknowledged or not, and Fast DDS
collects acknowledgements with its heartbeats (every 100 ms in the nodes' profile,
fastslam_util/config/fastdds_profiles.xml; 3 s by Fast DDS's default, which a user's own
profile keeps). So the depth of a writer's history is a matter of time, not of bursts: it
must hold a few seconds of samples, or one
that a loaded reader (a recorder) missed can no longer be re-sent. Volatile writers free
acknowledged samples, so a depth costs memory only while a reader lags; transient-local
ones keep ``depth`` samples for late joiners. The depths each node chose, and what
shorter ones lost, are in docs/nodes.md.
"""
import weakref

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Longest wait [s] of a latest-state writer for its subscribers to acknowledge the sample
#: it is about to replace (publish_latest): longer than Fast DDS's default heartbeat period
#: (3 s; a user's own profile may keep it), after which a reader that missed the sample asks
#: for it again.
LATEST_STATE_HOLD_S = 4.0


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

#: Latest state, sent every step or so (a map, a path): transient local with the latest
#: sample only, so that a late joiner gets the current state and nothing older.
LATEST_QOS = reliable_keep_last(1, DurabilityPolicy.TRANSIENT_LOCAL)


def publish_latest(publisher, message, hold=False):
    """Publish on a latest-state (depth 1) writer.

    A depth-1 writer replaces its sample at once, acknowledged or not: a reader that lost it
    (a loaded recorder) would never get it. With ``hold`` (a run whose recorder must see
    every step), the writer first waits, up to LATEST_STATE_HOLD_S, until every subscriber
    acknowledged the sample it replaces; that is at once unless a reader lags. A reader that
    never acknowledges (its process was killed: DDS drops it only when its lease runs out)
    would stall every publish by the whole wait, so once a wait times out the writer does not
    wait again until its number of readers changes.
    """
    if hold:
        readers = publisher.get_subscription_count()
        if _TIMED_OUT_WITH.get(publisher) != readers:
            if publisher.wait_for_all_acked(Duration(seconds=LATEST_STATE_HOLD_S)):
                _TIMED_OUT_WITH.pop(publisher, None)
            else:
                _TIMED_OUT_WITH[publisher] = readers
    publisher.publish(message)


# Per writer, its number of readers when a hold last timed out (publish_latest).
_TIMED_OUT_WITH = weakref.WeakKeyDictionary()
