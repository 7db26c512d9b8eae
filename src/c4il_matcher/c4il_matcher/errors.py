"""The errors of the correspondence core.

Every error says what was wrong and what was expected. All derive from :class:`MatcherError`, so a
caller (the matcher node, the command line) can catch the whole family in one place.
"""

from __future__ import annotations


class MatcherError(Exception):
    """Base class of every error raised by ``c4il_matcher``."""


class RobotDescriptionError(MatcherError, ValueError):
    """A robot description (URDF or MJCF) is missing, malformed or not a kinematic tree."""


class ConfigurationError(MatcherError, ValueError):
    """A joint configuration has wrong names, a wrong length, a wrong shape or non-finite values."""


class ParameterError(MatcherError, ValueError):
    """A method parameter (sigma, tau, solver, ...) is out of range or unknown."""


class MatchingError(MatcherError, RuntimeError):
    """The graph matching could not produce a correspondence (for example an empty graph)."""
