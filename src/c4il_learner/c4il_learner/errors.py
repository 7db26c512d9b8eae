"""Errors of c4il_learner: one small hierarchy, so that callers can catch everything from this
package with ``except LearnerError`` and still tell the causes apart.
"""

from __future__ import annotations


class LearnerError(Exception):
    """Base of every error raised by c4il_learner."""


class ConfigError(LearnerError):
    """A training or experiment setting is invalid (unknown reward mode, negative budget...)."""


class ExpertDataError(LearnerError):
    """The expert demonstration is missing, empty, or does not fit the expert robot."""


class ResumeError(LearnerError):
    """An output folder holds a run that cannot be resumed with the given settings."""


class ExperimentError(LearnerError):
    """One or more runs of an experiment failed; the message names them and their logs."""
