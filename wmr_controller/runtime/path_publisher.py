"""What ``path_publisher`` decides, without ROS: when a reference window is due, how far a
lockstep run may go as far as it is concerned, and when the reference starts.

Times are integer ns of the node's clock (robot time on sim time). Each method returns what
the shell must do, in order: ``DISPLAY`` (republish /desired_path), a ``Window`` (publish it,
then acknowledge ``allowed()``), or a warning's text.

- Windows: one at start-up, then every ``publish_period`` (a timer; in lockstep each is due
  at a robot time and published as the /odom of that time is handled, ``sample``), and one at
  once when the reference changes (a plan, or the start on the robot's odometry).
- Waiting for the robot (``start_on_odometry`` on the wall clock): no window until the first
  usable odometry, which restarts the reference at its stamp (a window timed from the wrong
  origin would be worse than none).
- Lockstep: finished through the last /odom handled (plus ``lockstep.lag`` while no plan has
  come: its checks change nothing then, only the windows' cover matters), as far as the
  windows cover with one point to spare; nothing before the first /odom is handled.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from wmr_controller.common.constants import NS
from wmr_controller.common.topics import MAX_LAG_SAMPLES, RECORDER_DEPTH
from wmr_controller.runtime.path import ReferencePublisher

DISPLAY = "display"  # republish the whole reference (/desired_path)


class Window(NamedTuple):
    """A /desired_trajectory window: grid instants [ns] and q, dq, d2q there."""

    grid: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    d2q: np.ndarray


def ns(seconds: float) -> int:
    return int(round(seconds * NS))


class PathPublisherCore:
    """The reference's windows and the node's lockstep acknowledgements.

    ``reference``: the ReferencePublisher (its grid spacing is the sample period);
    ``publish_period_ns``: between windows; ``lag_ns``: lockstep.lag (lockstep only, else 0);
    ``wait_for_robot``: no window before the first usable odometry."""

    def __init__(
        self,
        reference: ReferencePublisher,
        publish_period_ns: int,
        lockstep: bool = False,
        lag_ns: int = 0,
        wait_for_robot: bool = False,
    ):
        self.reference = reference
        self.publish_period_ns = int(publish_period_ns)
        self.lockstep = lockstep
        self.lag_ns = int(lag_ns) if lockstep else 0
        self._lag_unchecked = bool(self.lag_ns)  # against the sample period, at the 2nd /odom
        self.waiting_for_robot = wait_for_robot
        self.odom_ns: int | None = None  # the last usable /odom's stamp (the latest)
        self.covered_ns: int | None = None  # the last instant of the last window, one spare
        self.window_due_ns = 0  # lockstep: the robot time of the next window
        self.windows_published = 0

    @classmethod
    def from_values(cls, trajectory, origin_ns: int, v: dict) -> PathPublisherCore:
        """From path_publisher's parameter values (runtime/path_params.py)."""
        reference = ReferencePublisher(
            trajectory, origin_ns, ns(v["sample_period"]), ns(v["horizon"])
        )
        return cls(
            reference,
            ns(v["publish_period"]),
            v["lockstep.participate"],
            ns(v["lockstep.lag"]),
            # on sim time robot time starts at 0 with this reference already
            v["start_on_odometry"] and not v["use_sim_time"],
        )

    def configure(self, v: dict) -> None:
        """The parameters that may change while it runs (horizon, publish_period)."""
        self.reference.horizon_ns = ns(v["horizon"])
        self.publish_period_ns = ns(v["publish_period"])

    # ---- windows --------------------------------------------------------------------------
    def window(self, now_ns: int) -> list:
        """[the Window of now] (the timer's, or the one at start-up), [] while waiting."""
        if self.waiting_for_robot:
            return []
        self.window_due_ns = now_ns + self.publish_period_ns
        window = Window(*self.reference.window(now_ns))
        self.windows_published += 1
        self.covered_ns = int(window.grid[-2])  # finished through it with one point to spare
        return [window]

    def sample(self, stamp_ns: int) -> list:
        """Lockstep: the /odom of robot time ``stamp_ns`` is handled: [its Window] if due."""
        if self.lockstep and stamp_ns >= self.window_due_ns:
            return self.window(stamp_ns)
        return []

    def replaced(self, now_ns: int) -> list:
        """The reference changed (a plan): it is the reference from now on."""
        self.waiting_for_robot = False
        return [DISPLAY, *self.window(now_ns)]

    # ---- inputs ---------------------------------------------------------------------------
    def odometry(self, stamp_ns: int, now_ns: int) -> list:
        """A usable /odom stamped ``stamp_ns``: the start on the robot (DISPLAY, Window) and
        the lag's check against the sample period (a warning's text)."""
        out = []
        if self.waiting_for_robot:  # its first usable odometry starts the reference
            self.waiting_for_robot = False
            if stamp_ns != self.reference.origin_ns:
                self.reference.restart(stamp_ns)
                out.append(DISPLAY)
            out += self.window(now_ns)
        if self._lag_unchecked and self.odom_ns is not None and stamp_ns > self.odom_ns:
            out += self._check_lag(stamp_ns - self.odom_ns)
        self.odom_ns = stamp_ns if self.odom_ns is None else max(stamp_ns, self.odom_ns)
        return out

    def _check_lag(self, period_ns: int) -> list:
        """The lag in samples (lockstep samples are period_ns apart) against the /odom history:
        a longer one could drop an /odom a window is due at (its windows would then come at
        other robot times than in another run)."""
        self._lag_unchecked = False
        samples = min(self.lag_ns, self.reference.horizon_ns) / period_ns
        if samples <= MAX_LAG_SAMPLES:
            return []
        return [
            f"lockstep.lag is {samples:.0f} samples of {period_ns / NS:g} s, more than its "
            f"/odom history ({RECORDER_DEPTH}) - 2: a window may come late"
        ]

    def plan_arrived(self) -> list:
        """A plan came: from now on its checks can change the reference at any sample, so
        robot time waits for every /odom's (the lag ends, with a warning if there was one)."""
        if not self.lag_ns:
            return []
        self.lag_ns = 0
        return [
            "lockstep: a plan came with lockstep.lag > 0: robot time may have run ahead of its "
            "first checks (this run may not be reproducible); each sample waits for this node "
            "from now on. Set lockstep.lag 0 when a planner takes part"
        ]

    def allowed(self) -> int | None:
        """Lockstep: the robot time finished through (None: nothing yet, not even t = 0: a
        window alone, the one at start-up, let robot time run on to its end while a starved
        node took none of those samples)."""
        if not self.lockstep or self.covered_ns is None or self.odom_ns is None:
            return None
        return min(self.covered_ns, self.odom_ns + self.lag_ns)
