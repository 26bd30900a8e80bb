"""The runner's own view of its ROS domain: who else is on it, and whether discovery works.

:class:`DomainWatch` is a node of the runner's own (``run_scenario_<pid>``, no topics, no
services; the client of the managed nodes' lifecycle services) on the run's domain. Its graph (the middleware's, filled by discovery without
spinning) tells the nodes of another run apart from the run's own and from onlookers:

- another runner's watch node (``/run_scenario_*``);
- more nodes with the name of a node the run starts than it started: the recorder
  (``/bag_recorder``), ``/landmark_broker``, a robot (``/<robot>/fastslam``), the simulator
  (``/world_simulator``) or the bag player (``/bag_player``);
- a FastSLAM node of a robot the run does not have (``/<other>/fastslam``), a simulator or
  bag player the run does not start.

Nodes left to other machines (--external) may appear more than once (a restarted node's
predecessor stays in the graph until its lease runs out). Any other node (``ros2 topic
echo``, RViz, foxglove_live, a test's injector) is an onlooker, not another run.

:func:`check_discovery_server` sees whether the discovery server of ROS_DISCOVERY_SERVER
answers: two participants of this process that can only meet through it.
"""
import collections
import os
import time

from fastslam_util.dds import use_profile

# The node name of each executable a run starts (their own defaults).
NODE_NAMES = {'bag_recorder': 'bag_recorder', 'landmark_broker': 'landmark_broker',
              'fastslam_node': 'fastslam', 'world_simulator': 'world_simulator',
              'bag_player': 'bag_player', 'foxglove_live': 'foxglove_live'}
RUN_NODE_NAMES = {'/bag_recorder', '/landmark_broker', '/world_simulator', '/bag_player'}
WATCH_PREFIX = 'run_scenario_'
DISCOVERY_PROBE_TIMEOUT_S = 10.0


def _ros_context(domain):
    """An initialised rclpy context of its own on ``domain``, leaving signals to the runner."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions
    use_profile()  # the nodes' discovery timings: the runner discovers them as fast
    context = Context()
    rclpy.init(context=context, domain_id=domain,
               signal_handler_options=SignalHandlerOptions.NO)
    return context


def _node(name, context):
    import rclpy
    return rclpy.create_node(name, context=context, enable_rosout=False,
                             start_parameter_services=False)


def _close(node, context):
    import rclpy
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def full_name(name, namespace):
    return f'{namespace.rstrip("/")}/{name}'


def foreign_nodes(graph, own, external, watch_name):
    """The nodes of ``graph`` that belong to another run (the module docstring).

    Parameters
    ----------
    graph : iterable of str
        Full node names (``/robot1/fastslam``), one per node, duplicates kept.
    own : collections.Counter
        Full names of the nodes the run starts, with how many of each.
    external : set of str
        Full names of the nodes it leaves to other machines.
    watch_name : str
        The run's own watch node.

    Returns
    -------
    list of str
        ``name`` or ``name (N, this run has M)``, sorted; empty if there are none.
    """
    found = []
    for name, count in sorted(collections.Counter(graph).items()):
        if name == watch_name or name in external:
            continue
        base = name.rsplit('/', 1)[1]
        if base.startswith(WATCH_PREFIX):
            found.append(f'{name} (another run_scenario)')
        elif name in own:
            if count > own[name]:
                found.append(f'{name} ({count}, this run has {own[name]})')
        elif name in RUN_NODE_NAMES or base == NODE_NAMES['fastslam_node']:
            found.append(name)
    return found


class DomainWatch:
    """The runner's node on the run's domain (see the module docstring).

    Parameters
    ----------
    domain : int
    nodes : list of fastslam_bringup.run_plan.PlannedNode
        The run's processes.
    external : list of str
        Names (as the plan's) of those left to other machines.
    """

    def __init__(self, domain, nodes, external):
        self.domain = domain
        names = {node.name: node.node_name for node in nodes}
        self.external = {names[name] for name in external}
        self.own = collections.Counter(  # (a foxglove_live beside the run's is an onlooker)
            names[node.name] for node in nodes
            if node.name not in external and node.executable != 'foxglove_live')
        self.name = f'{WATCH_PREFIX}{os.getpid()}'
        self._context = _ros_context(domain)
        self._node = _node(self.name, self._context)
        self._executor = None

    def foreign(self):
        """The nodes of another run on the domain now (:func:`foreign_nodes`)."""
        graph = [full_name(name, namespace)
                 for name, namespace in self._node.get_node_names_and_namespaces()]
        return foreign_nodes(graph, self.own, self.external, f'/{self.name}')

    def change_states(self, node_names, transitions, timeout_s, check=None):
        """Drive managed nodes of the run through ``transitions`` from the watch node
        (:func:`fastslam_util.lifecycle.change_states`, which raises TransitionFailed)."""
        from fastslam_util.lifecycle import change_states
        from rclpy.executors import SingleThreadedExecutor
        if self._executor is None:
            self._executor = SingleThreadedExecutor(context=self._context)
            self._executor.add_node(self._node)
        change_states(self._node, self._executor, node_names, transitions, timeout_s, check)

    def close(self):
        if self._executor is not None:
            self._executor.shutdown(timeout_sec=1.0)
        _close(self._node, self._context)


def check_discovery_server(domain, server, timeout_s=DISCOVERY_PROBE_TIMEOUT_S):
    """None if a publisher and a subscriber in two participants of this process (clients
    of the discovery server, which alone can introduce them) match within ``timeout_s``,
    else the line that says the server does not answer."""
    from std_msgs.msg import Empty
    topic = f'/_{WATCH_PREFIX}probe_{os.getpid()}'
    ends = []
    try:
        for kind in ('publisher', 'subscriber'):
            context = _ros_context(domain)
            node = _node(f'{WATCH_PREFIX}{kind}_{os.getpid()}', context)
            ends.append((node, context))
        publisher = ends[0][0].create_publisher(Empty, topic, 1)
        ends[1][0].create_subscription(Empty, topic, lambda message: None, 1)
        deadline = time.monotonic() + timeout_s
        while publisher.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                return (f'ROS_DISCOVERY_SERVER={server}: no discovery server answers (two '
                        f'participants did not meet through it in {timeout_s:g} s): start it '
                        '(tools/discovery_server.sh), or unset ROS_DISCOVERY_SERVER')
            time.sleep(0.05)
        return None
    finally:
        for node, context in ends:
            _close(node, context)
