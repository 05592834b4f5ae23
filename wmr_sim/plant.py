"""What ``plant_sim`` does, without ROS: the simulated robot under held commands, and the
lockstep handshake that decides when robot time may advance.

``PlantSimulator``: a Plant advanced on an integer-nanosecond clock with the latest valid
command held; after ``command_timeout`` without one the wheels get zero torque, from the
instant the timeout expires (the interval is split there). A command stamped by its source
(ct_controller labels each with its sample instant) is refused when it is older than
``command_timeout`` on arrival (it would act after the plant had already given up on it), or
not newer than that source's last one taken (a duplicate, or overtaken on the way), as
diff_drive_controller refuses a stamped cmd_vel older than its timeout.

``Lockstep``: the plant is the master of a lockstep run. Before t = 0 it waits until every
participant said it is ready (each has matched the plant's publishers) and the plant's own
publishers have matched their subscribers; then it publishes sample t_0 = 0. Each participant
other than the controller tells the plant how far it is finished (the recorder: the last /clock
it recorded; the path publisher: one point before the end of the reference it has published).
Robot time advances from t_k to t_{k+1} only when the loop's controller answered t_k (a command
labelled with its name and t_k) and every participant is finished through t_k. A participant given a
``lag`` (the recorder: it does not affect the result) may be up to that many robot ns behind:
robot time runs ahead of its acknowledgements by a bounded window, and the last sample waits
for it to be finished through that sample too (nothing lost). A command that is
not the controller's answer to the current sample is refused and counted per source. Waiting
longer than ``timeout`` (wall time) for an answer ends the run, naming who is missing and the
robot time: nothing hangs, nothing is silently skipped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from wmr_controller.common.constants import NS
from wmr_controller.common.topics import parse_command_label
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import Plant, RobotState


class PlantSimulator:
    """A Plant advanced on an integer-nanosecond clock with the latest valid command held."""

    def __init__(
        self,
        model: DiffDriveModel,
        state: RobotState,
        integration_step: float,
        command_timeout: float,
        start_ns: int = 0,
    ):
        self.plant = Plant(model, state, integration_step)
        self.model = model
        self.time_ns = int(start_ns)
        self.command_timeout_ns = int(round(command_timeout * NS))
        self.command = (0.0, 0.0)
        self.command_ns: int | None = None
        self.refused = 0  # malformed
        self.accepted = 0
        self.stamps: dict[str, int] = {}  # source -> stamp of its last command taken [ns]
        self.stale: dict[str, int] = {}  # source -> stamped commands refused (late, out of order)

    def check_command(self, values) -> str | None:
        if len(values) != 2:
            return f"expected 2 efforts [left, right], got {len(values)}"
        if not all(math.isfinite(v) for v in values):
            return f"non-finite effort {list(values)}"
        return None

    def check_stamp(self, source: str, stamp_ns: int, now_ns: int) -> str | None:
        """Why ``source``'s command stamped ``stamp_ns`` may not act at ``now_ns``, or None."""
        age_ns = now_ns - stamp_ns
        if age_ns > self.command_timeout_ns:
            return (
                f"{source}'s command of t = {stamp_ns / NS:.3f} s is {age_ns / NS:.3f} s old on "
                f"arrival (command_timeout {self.command_timeout_ns / NS:g} s): a late link, or "
                "its clock behind the plant's"
            )
        last_ns = self.stamps.get(source)
        if last_ns is not None and stamp_ns <= last_ns:
            order = "a duplicate of" if stamp_ns == last_ns else "older than"
            return (
                f"{source}'s command of t = {stamp_ns / NS:.3f} s is {order} the one it sent "
                f"for t = {last_ns / NS:.3f} s"
            )
        return None

    def set_command(
        self, values, now_ns: int, source: str = "", stamp_ns: int | None = None
    ) -> str | None:
        """Hold ``values`` from now on; the reason it is refused, or None. ``stamp_ns``: the
        instant ``source`` sent it for, checked by ``check_stamp`` (None: unstamped, taken)."""
        reason = self.check_command(values)
        if reason:
            self.refused += 1
            return reason
        if stamp_ns is not None:
            reason = self.check_stamp(source, stamp_ns, now_ns)
            if reason:
                self.stale[source] = self.stale.get(source, 0) + 1
                return reason
            self.stamps[source] = stamp_ns
        self.accepted += 1
        self.command = (float(values[0]), float(values[1]))
        self.command_ns = now_ns
        return None

    def drop_command(self) -> None:
        """Zero torque from now on (a lockstep sample the controller answered badly)."""
        self.command_ns = None

    def timed_out(self, now_ns: int) -> bool:
        return self.command_ns is None or now_ns - self.command_ns >= self.command_timeout_ns

    def applied_command(self, now_ns: int) -> tuple[float, float]:
        return (0.0, 0.0) if self.timed_out(now_ns) else self.model.saturate(*self.command)

    def advance_to(self, t_ns: int) -> None:
        if t_ns <= self.time_ns:
            return
        if self.command_ns is not None:
            expiry = self.command_ns + self.command_timeout_ns
            if self.time_ns < expiry < t_ns:
                self.plant.advance(*self.command, (expiry - self.time_ns) / NS)
                self.time_ns = expiry
        tau = (0.0, 0.0) if self.timed_out(self.time_ns) else self.command
        self.plant.advance(*tau, (t_ns - self.time_ns) / NS)
        self.time_ns = t_ns


# ---- lockstep -------------------------------------------------------------------------------
UNNAMED = "_NODE_NAME_UNKNOWN_"  # rmw_fastrtps: the node of an endpoint not yet known


def rival_publishers(publishers: list[str], owners: set[str]) -> list[str]:
    """Node names publishing a topic that only ``owners`` may publish, once each, sorted; an
    owner's name on two publishers is "another <owner>" (another run's node of that name:
    each owner has one). An endpoint whose node is not yet known by name (UNNAMED: its
    participant's node list has not arrived) is judged at a later look, once named: under load
    at t = 0 the loop's own path publisher was once taken for a rival."""
    named = [p for p in publishers if p != UNNAMED]
    twice = {f"another {p}" for p in owners if named.count(p) > 1}
    return sorted(set(named) - owners | twice)


@dataclass
class Stall:
    """Answers missing for sample ``t_ns`` since ``waited`` wall seconds."""

    t_ns: int
    missing: tuple[str, ...]
    waited: float
    final: bool  # past the timeout: the run ends

    def text(self) -> str:
        who = ", ".join(self.missing)
        t = self.t_ns / NS
        if self.final:
            return f"lockstep: no answer from {who} for {self.waited:.1f} s at t = {t:.3f} s"
        return f"lockstep: waiting {self.waited:.1f} s for {who} to finish t = {t:.3f} s"


@dataclass
class Lockstep:
    """The plant's side of the handshake (see the module docstring). Wall times are seconds
    of a monotonic clock, robot times integer ns."""

    controller: str  # answers each lockstep sample with its labelled command
    participants: tuple[str, ...]  # waited for before t = 0; those but the controller allow time
    timeout: float  # wall s without the answers of a sample: the run ends
    start_timeout: float  # wall s to wait for every participant to be ready
    settle: float = 0.0  # wall s between all ready and t = 0 (discovery of the far side)
    lag: dict = field(default_factory=dict)  # participant -> robot ns it may be behind
    ready: set = field(default_factory=set)
    allowed: dict = field(default_factory=dict)  # participant -> finished through [ns]
    current_ns: int | None = None  # the sample published and not yet finished
    answered: bool = False  # the controller answered current_ns
    last: bool = False  # current_ns is the run's last sample: no lag allowed
    refused: dict = field(default_factory=dict)  # source -> commands refused
    _since: float | None = None  # wall time the wait began (start, or current sample)
    _all_ready_at: float | None = None

    def everyone(self) -> tuple[str, ...]:
        return self.participants

    def allowing(self) -> tuple[str, ...]:
        return tuple(n for n in self.participants if n != self.controller)

    # ---- before t = 0 -------------------------------------------------------------------------
    def participant_ready(self, name: str, allowed_ns: int | None = None) -> None:
        if name in self.everyone():
            self.ready.add(name)
            if allowed_ns is not None:
                self.acknowledged(name, allowed_ns)

    def not_ready(self) -> tuple[str, ...]:
        return tuple(n for n in self.everyone() if n not in self.ready)

    def start_due(self, wall_now: float, publishers_matched: bool) -> bool:
        """True once t = 0 may be published: everyone ready, our publishers matched, then
        ``settle`` more seconds."""
        if self._since is None:
            self._since = wall_now
        ok = not self.not_ready() and publishers_matched
        if not ok:
            self._all_ready_at = None
            return False
        if self._all_ready_at is None:
            self._all_ready_at = wall_now
        return wall_now - self._all_ready_at >= self.settle

    def start_overdue(self, wall_now: float) -> bool:
        return self._since is not None and wall_now - self._since > self.start_timeout

    # ---- samples ------------------------------------------------------------------------------
    def published(self, t_ns: int, wall_now: float, last: bool = False) -> None:
        """Sample t_ns is out: its answers are awaited from now on (``last``: the run ends
        after it, so every participant must be finished through it, lag or not)."""
        self.current_ns, self.answered, self._since = t_ns, False, wall_now
        self.last = last

    def command(self, label: str) -> str | None:
        """A command arrived: None if it is the controller's answer to the current sample (it
        is then taken), else the source to refuse it from."""
        source, t_ns = parse_command_label(label)
        if source == self.controller and t_ns is not None and t_ns == self.current_ns:
            if not self.answered:
                self.answered = True
                return None
        who = source or "an unlabelled publisher"
        self.refused[who] = self.refused.get(who, 0) + 1
        return who

    def acknowledged(self, name: str, allowed_ns: int) -> None:
        """``name`` is finished through robot time ``allowed_ns``."""
        if name in self.allowing() and allowed_ns > self.allowed.get(name, -1):
            self.allowed[name] = allowed_ns

    def _lagging(self, t_ns: int):
        """The participants (not the controller) not finished through t_ns, lag allowed."""
        lag, allowed, controller = {} if self.last else self.lag, self.allowed, self.controller
        for n in self.participants:
            if n != controller and allowed.get(n, -1) < t_ns - lag.get(n, 0):
                yield n

    def missing(self) -> tuple[str, ...]:
        """Who keeps robot time from advancing past the current sample (empty: it may)."""
        if self.current_ns is None:
            return ()
        out = () if self.answered else (self.controller,)
        return out + tuple(self._lagging(self.current_ns))

    def complete(self) -> bool:
        """``not missing()``, without building it (asked at every command and ack)."""
        return (
            self.current_ns is not None
            and self.answered
            and next(self._lagging(self.current_ns), None) is None
        )

    def stall(self, wall_now: float) -> Stall | None:
        """The current wait, if answers are missing (``final`` once past the timeout)."""
        missing = self.missing()
        if not missing or self._since is None:
            return None
        waited = wall_now - self._since
        return Stall(self.current_ns, missing, waited, waited > self.timeout)
