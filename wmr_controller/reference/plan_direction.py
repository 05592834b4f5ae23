"""Orientation of a plan's poses: driving direction per segment, cusps, the goal yaw.

A pose's yaw is the robot's heading there (Nav2's convention; Smac's Hybrid-A* and its
Reeds-Shepp expansions mark reverse motion with a yaw opposite to the motion). Segment i
(pose i to i+1, chord c) is driven forwards when c . (h(yaw_i) + h(yaw_i+1)) > 0 and in
reverse when < 0; when the poses' headings are nearly across the chord (|cos| below
AMBIGUOUS on both) the direction of the neighbouring segments is kept.

The last pose's orientation is the goal yaw, whatever its value (yaw 0 included); a plan may
ask for none only through ``plan.goal_yaw`` false. Yaw 0 is an orientation like any other,
with one exception, ``plan.identity_yaws``: a plan whose poses but the last all carry the
identity orientation (yaw exactly 0: NavFn's and many grid planners' output) may say nothing
about direction. "auto" (the default) reads them so only where that is unambiguous: the goal
pose faces elsewhere (its yaw is not 0), or some segment runs more than ALONG rad off the x
axis, so yaw 0 cannot be the heading there. A plan all of whose yaws are 0 along the x axis
keeps them as headings (poses moving towards -x with yaw 0 are a reverse drive, as a
Reeds-Shepp planner marks it). "none" always reads identity yaws as no direction,
"orientation" never. Without
direction, every segment is driven forwards.

A cusp is a change of direction: the plan is split there into legs, each driven from rest to
rest, with an in-place turn between them when the headings do not meet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

AMBIGUOUS = 0.2  # |cos(yaw - chord angle)| below this on both poses: no direction information
ALONG = 0.05  # rad: identity yaws on chords this close to the x axis may be headings
IDENTITY_CHOICES = ("auto", "orientation", "none")


@dataclass(frozen=True)
class Leg:
    """Poses first..last (inclusive, indices into the plan) driven in one direction."""

    first: int
    last: int
    reverse: bool


def orientations_informative(xy: np.ndarray, yaw: np.ndarray, identity: str = "auto") -> bool:
    """Whether the yaws say which way each segment is driven (see the module doc)."""
    if len(yaw) < 2 or np.any(yaw[:-1] != 0.0) or identity == "orientation":
        return True
    if identity == "none" or yaw[-1] != 0.0:
        return False
    chord = np.diff(np.asarray(xy, dtype=float), axis=0)
    length = np.hypot(*chord.T)
    across = np.abs(chord[:, 1]) > np.sin(ALONG) * length
    return not bool(np.any(across & (length > 0.0)))


def segment_directions(xy: np.ndarray, yaw: np.ndarray, informative: bool = True) -> np.ndarray:
    """+1 (forwards) or -1 (reverse) per segment (n - 1,); all forwards if not informative."""
    n = len(xy)
    if n < 2:
        return np.zeros(0)
    if not informative:
        return np.ones(n - 1)
    c = np.diff(xy, axis=0)
    c = c / np.hypot(*c.T)[:, None]
    h = np.stack([np.cos(yaw), np.sin(yaw)], 1)
    d0 = (c * h[:-1]).sum(1)
    d1 = (c * h[1:]).sum(1)
    score = d0 + d1
    clear = (np.abs(d0) >= AMBIGUOUS) | (np.abs(d1) >= AMBIGUOUS)
    sign = np.where(score < 0.0, -1.0, 1.0)
    if not np.any(clear):
        return np.ones(n - 1)
    # ambiguous segments take the previous clear one's direction (the first clear one's
    # before it)
    idx = np.where(clear, np.arange(n - 1), -1)
    idx = np.maximum.accumulate(idx)
    first = int(np.flatnonzero(clear)[0])
    idx = np.where(idx < 0, first, idx)
    return sign[idx]


def split_legs(directions: np.ndarray) -> list[Leg]:
    """Maximal runs of one direction; consecutive legs share their cusp pose."""
    if len(directions) == 0:
        return []
    change = np.flatnonzero(np.diff(directions) != 0.0) + 1  # segment index starting a leg
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(directions)]])
    return [
        Leg(int(a), int(b), bool(directions[a] < 0.0)) for a, b in zip(starts, ends, strict=True)
    ]
