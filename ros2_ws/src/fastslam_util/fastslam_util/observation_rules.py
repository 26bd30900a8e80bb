"""When a robot drops a whole observation set before it becomes a step (ROS-free).

The FastSLAM node applies :func:`observation_set_rejection` to every
``LandmarkObservationArray`` it receives; the bag player applies the same rule to a
recorded run's observation sets (:class:`ObservationSequence`), so a replay publishes as
steps only the sets a robot would run: a set that ``ros2 topic pub`` injected into a run
(from the wrong frame, out of order, with a step far ahead) was rejected by the robot then
and is skipped, and counted, by the player now, instead of becoming a step that no robot
ever reports. (The checks of single entries, as non-finite values, cost an entry, not the
step: they stay with the filter.)
"""

OBSERVATION_SET_REASONS = (
    'observation_wrong_robot', 'observation_wrong_frame', 'observation_out_of_order',
    'observation_stamp_in_future', 'observation_step_out_of_order', 'observation_duplicate')


def observation_set_rejection(robot_id, frame_id, stamp_s, step, *, robot, base_frame,
                              last_stamp_s, last_step, pending_steps=(), stamp_in_future=False):
    """Why a robot drops an observation set whole, or None if it takes it.

    Parameters
    ----------
    robot_id, frame_id : str
        The set's ``robot_id`` (empty means "this robot") and ``header.frame_id``.
    stamp_s : float
        Its stamp [s].
    step : int
        Its ``step``.
    robot, base_frame : str
        The receiving robot's name and body frame.
    last_stamp_s : float
        Stamp [s] of the last set the robot ran (-inf before the first).
    last_step : int or None
        Step of the last set it ran (None before the first).
    pending_steps : collection of int
        Steps of sets taken but not yet run.
    stamp_in_future : bool
        The stamp lies beyond what the robot's clock allows (the node's check; a replay's
        clock is the bag's own stamps, so the player passes False).

    Returns
    -------
    (str, str) or None
        Reason (one of ``OBSERVATION_SET_REASONS``, in the order they are checked) and a
        detail for the log.
    """
    if robot_id and robot_id != robot:
        return 'observation_wrong_robot', f'robot_id {robot_id!r}'
    if frame_id != base_frame:
        return 'observation_wrong_frame', f'frame {frame_id!r}'
    if stamp_s <= last_stamp_s:
        return 'observation_out_of_order', f'stamp {stamp_s} after {last_stamp_s}'
    if stamp_in_future:
        return 'observation_stamp_in_future', f'stamp {stamp_s}'
    if last_step is not None and step <= last_step:
        return 'observation_step_out_of_order', f'step {step} after {last_step}'
    if step in pending_steps:
        return 'observation_duplicate', f'step {step}'
    return None


class ObservationSequence:
    """One robot's observation sets, in stamp order, judged as the robot judges them.

    Every set taken is assumed run before the next (what a robot does with sets that reach
    it in order), so the last one taken is the robot's last run.
    """

    def __init__(self, robot, base_frame):
        self.robot, self.base_frame = robot, base_frame
        self.last_stamp_s, self.last_step = float('-inf'), None

    def take(self, robot_id, frame_id, stamp_s, step):
        """The rejection of this set (see :func:`observation_set_rejection`), or None after
        taking it."""
        rejection = observation_set_rejection(
            robot_id, frame_id, stamp_s, step, robot=self.robot, base_frame=self.base_frame,
            last_stamp_s=self.last_stamp_s, last_step=self.last_step)
        if rejection is None:
            self.last_stamp_s, self.last_step = stamp_s, step
        return rejection
