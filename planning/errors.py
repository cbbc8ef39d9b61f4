"""Exception hierarchy of the planning core.

Exceptions are for bad input and broken invariants. Running out of time or
finding no path is an *outcome* (a status on a result), never an exception.
"""

from __future__ import annotations


class PlanningError(Exception):
    """Root of every error raised by :mod:`planning`."""


class InvalidInputError(PlanningError, ValueError):
    """An argument has the wrong shape, is not finite, or is out of its documented range."""


class KinematicsError(PlanningError):
    """A kinematic computation could not produce a trustworthy answer."""
