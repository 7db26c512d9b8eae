"""Errors of c4il_sim: one small hierarchy, so that callers can catch everything from this package
with ``except SimError`` and still tell the causes apart.
"""

from __future__ import annotations


class SimError(Exception):
    """Base of every error raised by c4il_sim (bad environment id, bad action, bad policy file...)."""


class UnknownEnvError(SimError):
    """The environment id is not one of the supported ones."""


class ActionError(SimError):
    """An action was rejected (wrong length, NaN/inf, or no episode running); nothing changed."""


class PolicyError(SimError):
    """A policy file is missing, unreadable, or does not fit the environment."""
