"""What ``plant_sim`` does, without ROS: command validation and timeout, zero-order hold."""

from __future__ import annotations

import math

from wmr_sim.integrator import Plant, RobotState
from wmr_sim.model import DiffDriveModel

NS = 1_000_000_000


class PlantSimulator:
    """A Plant advanced on an integer-nanosecond clock with the latest valid command held.

    After ``command_timeout`` without a valid command the wheels get zero torque, from the
    instant the timeout expires (the interval is split there).
    """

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
        self.refused = 0
        self.accepted = 0

    def check_command(self, values) -> str | None:
        if len(values) != 2:
            return f"expected 2 efforts [left, right], got {len(values)}"
        if not all(math.isfinite(v) for v in values):
            return f"non-finite effort {list(values)}"
        return None

    def set_command(self, values, now_ns: int) -> str | None:
        """Hold ``values`` from now on; the reason it is refused, or None."""
        reason = self.check_command(values)
        if reason:
            self.refused += 1
            return reason
        self.accepted += 1
        self.command = (float(values[0]), float(values[1]))
        self.command_ns = now_ns
        return None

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
