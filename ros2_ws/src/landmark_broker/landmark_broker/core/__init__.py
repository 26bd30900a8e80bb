"""ROS-free core of the landmark broker: fusion strategies and the broker's bookkeeping.

numpy, the standard library and the ROS-free rules of fastslam_util only. The node builds a :class:`BrokerConfig` from its
parameters, feeds each robot report to :meth:`LandmarkBroker.receive` and publishes
:meth:`LandmarkBroker.fuse`.
"""
from .broker import BrokerConfig, LandmarkBroker, ReceiveResult, Rejection
from .estimates import FusedLandmark, LandmarkReport
from .fusion import (
    FUSION_STRATEGIES, covariance_intersection_weights, fuse, fuse_covariance_intersection,
    fuse_inverse_covariance, fuse_mean)
from .validation import (InvalidConfigError, InvalidEstimateError, validate_estimate,
                         validate_estimates)

__all__ = [
    'BrokerConfig',
    'FUSION_STRATEGIES',
    'FusedLandmark',
    'InvalidConfigError',
    'InvalidEstimateError',
    'LandmarkBroker',
    'LandmarkReport',
    'ReceiveResult',
    'Rejection',
    'covariance_intersection_weights',
    'fuse',
    'fuse_covariance_intersection',
    'fuse_inverse_covariance',
    'fuse_mean',
    'validate_estimate',
    'validate_estimates',
]
