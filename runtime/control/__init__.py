"""Controllers: the Controller protocol, state feedback (eq. 21), the observer-based
output-feedback law, the observer and its tuning (the C twin lives in
:mod:`quadpath.control.c_controller`)."""

from quadpath.control.observer_law import ObserverController
from quadpath.control.protocol import (
    STATUS_BAD_MEASUREMENT,
    STATUS_NOT_INITIALISED,
    STATUS_OK,
    STATUS_PROJECTION_FAILED,
    STATUS_REACQUIRED,
    STATUS_REJECTED,
    STATUS_STATE_RESET,
    STATUS_TIMESTAMP_FAULT,
    ContinuousController,
    Controller,
    ObserverEstimates,
)
from quadpath.control.state_feedback import StateFeedbackController
from quadpath.control.tuning import Gains, default_gains

__all__ = [
    "STATUS_BAD_MEASUREMENT", "STATUS_NOT_INITIALISED", "STATUS_OK", "STATUS_PROJECTION_FAILED",
    "STATUS_REACQUIRED", "STATUS_REJECTED", "STATUS_STATE_RESET", "STATUS_TIMESTAMP_FAULT",
    "ContinuousController", "Controller", "Gains", "ObserverController", "ObserverEstimates",
    "StateFeedbackController", "default_gains",
]
