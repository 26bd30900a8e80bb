"""Managed nodes (ROS 2 lifecycle), as nav2's and slam_toolbox's are.

A managed node starts unconfigured; ``configure`` reads its parameters and builds its state
and topics, ``activate`` starts its work, ``deactivate`` pauses it (inputs are ignored,
outputs stay silent), ``cleanup`` drops its state (a robot then starts afresh, e.g. from a
new start pose set as a parameter in between), ``shutdown`` ends it. ``ros2 lifecycle
set /robot1/fastslam configure`` and a launch file's lifecycle events drive these
transitions through the node's ``~/change_state`` service.

:class:`ManagedNode` adds the ``autostart`` parameter: true (the default), the node
configures and activates itself once it is up, so that ``ros2 run`` starts a working node;
``run_scenario`` starts its nodes with ``autostart:=false`` and drives them
(:func:`change_states`). An autostarted node that cannot configure (bad parameters) exits
with status 1. The state is part of the node's ``/diagnostics``.

Parameters a node reads at ``configure`` may be set while it is unconfigured or inactive:
they are not read-only, and take effect at the next ``configure``.
"""
import time

from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from .parameters import descriptor

AUTOSTART_PARAMETER = ('autostart', True, descriptor(
    'Configure and activate at start-up (false: wait for a lifecycle manager, e.g. '
    'ros2 lifecycle set or run_scenario)'))
TRANSITIONS = {
    'configure': Transition.TRANSITION_CONFIGURE,
    'activate': Transition.TRANSITION_ACTIVATE,
    'deactivate': Transition.TRANSITION_DEACTIVATE,
    'cleanup': Transition.TRANSITION_CLEANUP,
}
# The state each of TRANSITIONS starts from.
START_STATES = {'configure': 'unconfigured', 'activate': 'inactive', 'deactivate': 'active',
                'cleanup': 'inactive'}
# The state each of TRANSITIONS and 'shutdown' ends in.
GOAL_STATES = {'configure': 'inactive', 'activate': 'active', 'deactivate': 'inactive',
               'cleanup': 'unconfigured', 'shutdown': 'finalized'}
# A request unanswered this long [s] is asked again: a service can answer before its response
# writer has matched the client, and the answer is then lost (rmw: "failed to send response
# (timeout): client will not receive response"), seen on a busy machine.
RESEND_S = 2.0
# 'shutdown' is a transition of its own from each primary state.
SHUTDOWNS = {'unconfigured': Transition.TRANSITION_UNCONFIGURED_SHUTDOWN,
             'inactive': Transition.TRANSITION_INACTIVE_SHUTDOWN,
             'active': Transition.TRANSITION_ACTIVE_SHUTDOWN}
STATE_LABELS = {State.PRIMARY_STATE_UNCONFIGURED: 'unconfigured',
                State.PRIMARY_STATE_INACTIVE: 'inactive', State.PRIMARY_STATE_ACTIVE: 'active',
                State.PRIMARY_STATE_FINALIZED: 'finalized'}
SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE


class ManagedNode(LifecycleNode):
    """A lifecycle node with ``autostart`` and its state at hand (module docstring).

    Subclasses implement ``on_configure`` (read parameters, build state and topics; return
    FAILURE with a logged reason for bad parameters), and may extend ``on_activate``,
    ``on_deactivate``, ``on_cleanup``; ``active`` says whether inputs are to be processed.
    """

    def __init__(self, node_name, **kwargs):
        super().__init__(node_name, **kwargs)
        self.declare_parameter(*AUTOSTART_PARAMETER)
        self.active = False
        if self.get_parameter('autostart').value:
            # Once spinning: the transitions publish their state changes.
            self._autostart_timer = self.create_timer(0.0, self._autostart)

    def _autostart(self):
        """Configure and activate; a node that cannot configure (bad parameters, logged by
        ``on_configure``) exits with status 1, as a node without lifecycle would."""
        self.destroy_timer(self._autostart_timer)
        if self.trigger_configure() != SUCCESS:
            self.exit_status = 1
            return
        self.trigger_activate()

    @property
    def state_label(self):
        """str: unconfigured, inactive, active or finalized."""
        return STATE_LABELS.get(self._state_machine.current_state[0], 'transitioning')

    def on_activate(self, state):
        self.active = True
        return super().on_activate(state)

    def on_deactivate(self, state):
        self.active = False
        return super().on_deactivate(state)

    def on_shutdown(self, state):
        self.active = False
        return SUCCESS


class TransitionFailed(RuntimeError):
    """A managed node that did not make a transition: ``node`` (its full name),
    ``transition`` (None: unknown), ``reason`` and ``kind``: ``no_service`` (it did not come
    up in time), ``no_answer``, ``unexpected_state`` (not in the transition's start state:
    nothing was asked) or ``refused``; the message is ``node: reason``."""

    def __init__(self, node, transition, reason, kind='refused'):
        super().__init__(f'{node}: {reason}')
        self.node, self.transition, self.reason, self.kind = node, transition, reason, kind


def change_states(client_node, executor, node_names, transitions, timeout_s=30.0, check=None):
    """Drive managed nodes through transitions, each node in turn, waiting for each.

    Parameters
    ----------
    client_node : rclpy.node.Node
        A node of the caller's, spun by ``executor``.
    node_names : sequence of str
        Fully qualified names (``/robot1/fastslam``).
    transitions : sequence of str
        Of ``TRANSITIONS`` and ``'shutdown'``, in order.
    timeout_s : float
        Wall time each node has for its service to come up and answer every transition.
    check : callable, optional
        Called with the node's name while waiting (every spin of ``executor``); what it
        raises ends the wait (a lifecycle manager's stop request, a node's process that
        died).

    Raises
    ------
    TransitionFailed
        A node whose service does not come up within ``timeout_s``, or a transition it
        refuses, named with its state.
    """
    for name in node_names:
        change = client_node.create_client(ChangeState, f'{name}/change_state')
        get = client_node.create_client(GetState, f'{name}/get_state')
        try:
            deadline = time.monotonic() + timeout_s
            # (Each service is discovered on its own: a request to one not yet matched is lost.)
            while not (change.service_is_ready() and get.service_is_ready()):
                if time.monotonic() > deadline:
                    raise TransitionFailed(name, transitions[0],
                                           f'no lifecycle service within {timeout_s:g} s',
                                           'no_service')
                if check is not None:
                    check(name)
                executor.spin_once(timeout_sec=0.05)
            for transition in transitions:
                state = _call(executor, get, GetState.Request(), deadline, name, check)
                if transition == 'shutdown':
                    transition_id = SHUTDOWNS.get(state.current_state.label)
                    if transition_id is None:
                        raise TransitionFailed(name, transition, 'no shutdown from state '
                                               f'{state.current_state.label}')
                else:
                    # Asked only from its start state: a node that is elsewhere (another of
                    # that name answering, say) is named rather than sent a transition.
                    if state.current_state.label != START_STATES[transition]:
                        raise TransitionFailed(name, transition, f'{transition} not asked: '
                                               f'{state.current_state.label}, not '
                                               f'{START_STATES[transition]}',
                                               'unexpected_state')
                    transition_id = TRANSITIONS[transition]
                if not _change(executor, change, get, transition, transition_id,
                               state.current_state.label, deadline, name, check):
                    state = _call(executor, get, GetState.Request(), deadline, name, check)
                    raise TransitionFailed(name, transition, f'{transition} refused in state '
                                           f'{state.current_state.label}')
        finally:
            client_node.destroy_client(change)
            client_node.destroy_client(get)


def _call(executor, client, request, deadline, name, check, transition=None,
          unanswered=None):
    """The response to ``request``, waited for until ``deadline``. Unanswered for RESEND_S,
    ``unanswered(future)`` says what to do: ``(future, None)`` waits on that future (by
    default the request asked again, for one that is idempotent), ``(None, result)``
    returns ``result`` at once."""
    future = client.call_async(request)
    resend = time.monotonic() + RESEND_S
    while not future.done():
        now = time.monotonic()
        if now > deadline:
            raise TransitionFailed(name, transition, f'no answer from {client.srv_name}',
                                   'no_answer')
        if now > resend:
            if unanswered is None:
                client.remove_pending_request(future)
                future, result = client.call_async(request), None
            else:
                future, result = unanswered(future)
            if future is None:
                return result
            resend = time.monotonic() + RESEND_S
        if check is not None:
            check(name)
        executor.spin_once(timeout_sec=0.05)
    return future.result()


def _change(executor, change, get, transition, transition_id, start, deadline, name, check):
    """Whether ``transition`` succeeded from state ``start``. Unanswered for RESEND_S, the
    node's state says what happened: in its goal state the transition is done, still in
    ``start`` the request was lost and is sent again, in between it is under way. A refusal
    in the goal state is the answer to a request sent again after the first went through."""
    request = ChangeState.Request(transition=Transition(id=transition_id))

    def state():
        return _call(executor, get, GetState.Request(), deadline, name,
                     check).current_state.label

    def unanswered(future):
        label = state()
        if label == GOAL_STATES[transition]:
            change.remove_pending_request(future)
            return None, True
        if label == start:
            change.remove_pending_request(future)
            return change.call_async(request), None
        return future, None

    answer = _call(executor, change, request, deadline, name, check, transition, unanswered)
    if answer is True:  # done unanswered
        return True
    return answer.success or state() == GOAL_STATES[transition]
