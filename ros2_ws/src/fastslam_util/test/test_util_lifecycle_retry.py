"""change_states against lost service responses (a service that answers before its response
writer has matched the client loses the answer): requests are asked again, and a transition
that went through unanswered is known by the node's state, not sent twice."""
from concurrent.futures import Future

import pytest
from fastslam_util import lifecycle
from lifecycle_msgs.msg import State


class FakeService:
    """A client of one lifecycle service whose first ``lost`` answers never arrive."""

    def __init__(self, srv_name, answer, lost):
        self.srv_name = srv_name
        self._answer = answer
        self._lost = lost
        self.requests = 0
        self.removed = 0

    def service_is_ready(self):
        return True

    def call_async(self, request):
        self.requests += 1
        future = Future()
        response = self._answer(request)  # the node acts on every request it gets
        if self.requests > self._lost:
            future.set_result(response)
        return future

    def remove_pending_request(self, future):
        self.removed += 1


class FakeNode:
    """A lifecycle node: its state, and the two service clients of change_states."""

    def __init__(self, lost_changes=0, lost_gets=0):
        self.label = 'unconfigured'
        self.transitions = []
        self.change = FakeService('/robot1/fastslam/change_state', self._change, lost_changes)
        self.get = FakeService('/robot1/fastslam/get_state', self._get, lost_gets)

    def _change(self, request):
        names = {v: k for k, v in lifecycle.TRANSITIONS.items()}
        transition = names[request.transition.id]
        response = lifecycle.ChangeState.Response()
        response.success = self.label == lifecycle.START_STATES[transition]
        if response.success:
            self.transitions.append(transition)
            self.label = lifecycle.GOAL_STATES[transition]
        return response

    def _get(self, request):
        response = lifecycle.GetState.Response()
        response.current_state = State(label=self.label)
        return response

    def create_client(self, kind, name):
        return self.change if name.endswith('change_state') else self.get

    def destroy_client(self, client):
        pass


class FakeExecutor:
    def __init__(self):
        self.spins = 0

    def spin_once(self, timeout_sec):
        self.spins += 1


@pytest.fixture(autouse=True)
def fast_resend(monkeypatch):
    monkeypatch.setattr(lifecycle, 'RESEND_S', 0.01)


def test_a_lost_answer_to_a_transition_is_read_from_the_state_and_not_sent_again():
    node = FakeNode(lost_changes=1)
    lifecycle.change_states(node, FakeExecutor(), ['/robot1/fastslam'],
                            ['configure', 'activate'], timeout_s=5.0)
    assert node.transitions == ['configure', 'activate']  # each once
    assert node.label == 'active'
    assert node.change.removed == 1


def test_lost_answers_to_get_state_are_asked_again():
    node = FakeNode(lost_gets=2)
    lifecycle.change_states(node, FakeExecutor(), ['/robot1/fastslam'], ['configure'],
                            timeout_s=5.0)
    assert node.label == 'inactive' and node.get.removed == 2


def test_a_node_that_never_answers_fails_within_the_timeout():
    node = FakeNode(lost_gets=10**9)
    with pytest.raises(lifecycle.TransitionFailed, match='no answer from /robot1/fastslam/get_state'):
        lifecycle.change_states(node, FakeExecutor(), ['/robot1/fastslam'], ['configure'],
                                timeout_s=0.2)
