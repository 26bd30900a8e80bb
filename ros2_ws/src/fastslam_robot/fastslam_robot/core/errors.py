"""Exceptions raised by the FastSLAM core.

Bad input raises a subclass of :class:`InvalidInputError` (itself a ``ValueError``)
before any state is changed. Each carries a short machine-readable ``reason`` that a
caller can count:

=================================== ==================================================
reason                              raised when
=================================== ==================================================
``control_shape_invalid``           a control is not two numbers ``(d, dth)``
``control_non_finite``              a control component is NaN or infinite
``control_out_of_range``            ``|d|`` or ``|dth|`` exceeds its configured bound
``observation_shape_invalid``       ids, xy, covariances or flags disagree in shape
``observation_non_finite``          an observed ``(x, y)`` is NaN or infinite
``observation_out_of_range``        an observation is farther than the configured range
``landmark_id_not_integer``         landmark ids are not of an integer dtype
``landmark_id_negative``            a landmark id is below zero
``landmark_id_out_of_range``        a landmark id exceeds ``max_landmark_id``
``estimate_shape_invalid``          an external mean is not ``(2,)`` or its covariance
                                    is not ``(2, 2)``
``estimate_non_finite``             an external mean is NaN or infinite
``estimate_out_of_range``           an external mean coordinate exceeds ``1e9`` m
``covariance_non_finite``           a covariance (observation or external) has NaN/inf
``covariance_out_of_range``         a variance exceeds ``1e12`` m^2
``covariance_not_symmetric``        a covariance differs from its transpose
``covariance_not_positive_definite`` a covariance is not positive definite
``map_full``                        a new landmark would exceed ``max_landmarks``
``initial_pose_invalid``            the initial pose is not three finite numbers
=================================== ==================================================
"""


class InvalidInputError(ValueError):
    """Input rejected by the core; the filter state is unchanged.

    Parameters
    ----------
    reason : str
        Machine-readable kind of rejection (see the module docstring).
    message : str
        Human-readable detail.
    """

    def __init__(self, reason: str, message: str):
        super().__init__(f'{reason}: {message}')
        self.reason = reason


class InvalidControlError(InvalidInputError):
    """A control ``(d, dth)`` that is non-finite, malformed or out of range."""


class InvalidObservationError(InvalidInputError):
    """An observation set that is malformed, non-finite, out of range or overfills the map."""


class InvalidEstimateError(InvalidInputError):
    """An external landmark estimate (mean, covariance, id) that cannot be applied."""


class ConfigError(ValueError):
    """A :class:`~fastslam_robot.core.config.FastSlamConfig` field with an invalid value.

    Parameters
    ----------
    field : str
        Name of the offending configuration field.
    message : str
        Human-readable detail.
    """

    def __init__(self, field: str, message: str):
        super().__init__(f'{field}: {message}')
        self.field = field
