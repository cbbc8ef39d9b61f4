"""What a fixator treatment adds to a scene: structures at risk, start date, strut colours.

Pure data (no numerics beyond validation); the prescription
(:mod:`planning.schedule`) reads it from :attr:`planning.scene.Scene.treatment`.

Structures at risk
------------------
A nerve or vessel that must not be stretched faster than ``rate_mm_per_day``.
It is a point ``x`` that moves with the correction:

* ``location = "fragment"``: a point fixed to the moving fragment, given in the
  fragment (platform) frame, mm: ``x(t) = P(t) + R(t) p``.
* ``location = "soft_tissue"``: a point in the soft tissue between the two
  fragments, given in the base (reference) frame at the start pose, mm, with an
  attachment weight ``w`` in [0, 1]: it follows the fragment's rigid motion
  *from the start* by the fraction ``w``,
  ``x(t) = x0 + w (T(t) x0 - x0)``, ``T(t) = (P(t), R(t)) (P(0), R(0))^-1``;
  ``w = 0`` is a point of the reference fragment (it does not move), ``w = 1`` a
  point of the moving fragment. Its travel is ``w`` times that of the fragment
  point that coincides with it at the start (a linear model of tissue stretched
  between the bone ends; state a weight from its position along the gap, e.g.
  0.5 half way).

Its travel is measured like the fragment's (:mod:`planning.fixator`): summed
over every checked sample of the day's single-strut moves, intermediate states
included; the prescription's pace keeps every structure's day travel within its
rate, alongside the fragment's own rate.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass

import numpy as np

from planning.errors import InvalidInputError
from planning.units import FloatArray

LOCATIONS = ("fragment", "soft_tissue")
MAX_STRUCTURES = 16


@dataclass(frozen=True)
class StructureAtRisk:
    """A point (nerve, vessel) whose travel per day is limited; see the module docstring.

    Attributes
    ----------
    name : str
        1-80 characters (named in the prescription, e.g. ``"peroneal nerve"``).
    point_mm : (3,) float
        Fragment frame (``location="fragment"``) or base frame at the start pose
        (``"soft_tissue"``), mm.
    rate_mm_per_day : float
        Largest travel a day, (0, 10] mm/day.
    location : str
        ``"fragment"`` or ``"soft_tissue"``.
    weight : float
        Attachment to the moving fragment, [0, 1] (1 for a fragment point).
    """

    name: str
    point_mm: FloatArray
    rate_mm_per_day: float
    location: str = "fragment"
    weight: float = 1.0

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and 1 <= len(self.name) <= 80):
            raise InvalidInputError(
                f"structure at risk name must be 1-80 characters, got {self.name!r}"
            )
        p = np.array(self.point_mm, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InvalidInputError(
                f"structure '{self.name}' point_mm must be 3 finite numbers, got {p.tolist()}"
            )
        p.setflags(write=False)
        object.__setattr__(self, "point_mm", p)
        r = float(self.rate_mm_per_day)
        if not (np.isfinite(r) and 0.0 < r <= 10.0):
            raise InvalidInputError(
                f"structure '{self.name}' rate_mm_per_day {r} must be in (0, 10] mm/day"
            )
        if self.location not in LOCATIONS:
            raise InvalidInputError(
                f"structure '{self.name}' location must be one of {LOCATIONS}, "
                f"got {self.location!r}"
            )
        w = float(self.weight)
        if not (np.isfinite(w) and 0.0 <= w <= 1.0):
            raise InvalidInputError(f"structure '{self.name}' weight {w} must be in [0, 1]")
        if self.location == "fragment" and w != 1.0:
            raise InvalidInputError(
                f"structure '{self.name}' is on the fragment: its weight is 1, got {w}"
            )

    def platform_point_mm(self, position_mm: FloatArray, rotation: FloatArray) -> FloatArray:
        """The fragment-fixed point ``p`` (platform frame) whose travel, times
        :attr:`weight`, is this structure's travel; ``(position_mm, rotation)`` is the
        start pose (base frame). ``(3,)`` mm."""
        if self.location == "fragment":
            return np.asarray(self.point_mm, dtype=float)
        r = np.asarray(rotation, dtype=float)
        return np.asarray(r.T @ (self.point_mm - np.asarray(position_mm, float)), dtype=float)

    @property
    def label(self) -> str:
        """E.g. ``"structure 'peroneal nerve' at 0.5 mm/day"``."""
        return f"structure '{self.name}' at {self.rate_mm_per_day:g} mm/day"


@dataclass(frozen=True)
class Treatment:
    """Clinical data of a fixator case (all optional; see the module docstring).

    Attributes
    ----------
    structures_at_risk : tuple of StructureAtRisk
        At most :data:`MAX_STRUCTURES`, distinct names.
    start_date : datetime.date or None
        Date of day 0 (the readings as mounted): day ``d`` of the prescription is
        ``start_date + d`` days.
    strut_colours : tuple of str
        Empty, or six colour labels of struts 1..6 (each up to 40 characters).
    """

    structures_at_risk: tuple[StructureAtRisk, ...] = ()
    start_date: dt.date | None = None
    strut_colours: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "structures_at_risk", tuple(self.structures_at_risk))
        object.__setattr__(self, "strut_colours", tuple(self.strut_colours))
        names = [s.name for s in self.structures_at_risk]
        if len(names) > MAX_STRUCTURES:
            raise InvalidInputError(
                f"at most {MAX_STRUCTURES} structures at risk, got {len(names)}"
            )
        if len(set(names)) != len(names):
            raise InvalidInputError(f"structures at risk need distinct names, got {names}")
        if self.start_date is not None and not isinstance(self.start_date, dt.date):
            raise InvalidInputError(f"start_date must be a date, got {self.start_date!r}")
        c = self.strut_colours
        if c and (len(c) != 6 or any(not isinstance(x, str) or len(x) > 40 for x in c)):
            raise InvalidInputError(
                f"strut_colours must be six labels of up to 40 characters, got {list(c)}"
            )

    def date_of_day(self, day: int) -> dt.date | None:
        """Calendar date of prescription day ``day`` (day 0: mounting)."""
        if self.start_date is None:
            return None
        return self.start_date + dt.timedelta(days=int(day))
