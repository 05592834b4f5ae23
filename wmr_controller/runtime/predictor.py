"""The state a command will act on: odometry predicted forward through the loop's latency.

A command computed at the sample instant t_k from odometry stamped t_o acts on the wheels from
t_a = t_k + L (L: the actuation latency: transport to the drives, the drive's own cycle). By
then the robot has moved on for t_a - t_o (the odometry's age at t_k, measured from its stamp
at every sample, plus L). A law that nulls q_d(t_k) - q(t_o) leaves the robot ahead of the
reference by about v (t_k - t_o) in steady state (docs/reliability.md). ``StatePredictor``
integrates the controller's own model (the reduced (v, omega) dynamics of model/dynamics.py,
RK4 of model/integrator.py) from the odometry at t_o to t_a under the commands the
controller has itself sent, each taken to act from its sample instant + L, so that the law can
null q_d(t_a) - q(t_a) instead: a Smith predictor for the delay it can see.

Odometry age: measured, exactly, from the odometry's stamp (the same clock as the sample
instant). Actuation latency: a parameter. The commands (std_msgs/Float64MultiArray) carry no
stamp, and nothing the controller receives tells when one started to act; in steady state L
only changes which of nearly equal commands the prediction applies, so its value sets the
loop's damping more than its tracking error (docs/controllers.md measures both).

With the sample instant equal to the odometry's stamp and L = 0 (lockstep) the horizon is
zero and the odometry is returned as it is: the predictor is then inert, bit for bit.
"""

from __future__ import annotations

import math
from collections import deque

from wmr_controller.common.constants import NS
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import rk4_step_scalar

PREDICTION_STEP = 0.002  # s: longest RK4 step of a prediction (the plant's is 1 ms)


class StatePredictor:
    """The controller's own model run forward under the commands it has sent."""

    def __init__(self, model: DiffDriveModel, actuation_latency: float = 0.0, enabled=True):
        self.model = model
        self.enabled = bool(enabled)  # off: the commands are still learnt
        self.set_actuation_latency(actuation_latency)
        self._commands: deque = deque()  # (acting from [ns], (tau_l, tau_r)), in time order
        self.predictions = 0
        self.last_horizon_ns = 0

    def set_actuation_latency(self, seconds: float) -> None:
        """The latency of commands sent from now on; those already sent keep theirs."""
        self.latency_ns = int(round(seconds * NS))

    def reset(self) -> None:
        """Forget the commands sent (before them the wheels are taken to get zero torque)."""
        self._commands.clear()

    def target_ns(self, sample_ns: int) -> int:
        """The instant the command of the sample at ``sample_ns`` acts: t_k + L."""
        return sample_ns + self.latency_ns

    def command_sent(self, sample_ns: int, tau_wheels, keep_from_ns: int | None = None) -> None:
        """The command of the sample at ``sample_ns`` (saturated as the plant saturates it)
        acts from sample_ns + L. Commands no prediction from ``keep_from_ns`` on needs are
        forgotten (all but the one acting at keep_from_ns)."""
        tau = self.model.saturate(float(tau_wheels[0]), float(tau_wheels[1]))
        start = sample_ns + self.latency_ns
        commands = self._commands
        while commands and commands[-1][0] >= start:  # a later latency never reorders them
            commands.pop()
        commands.append((start, tau))
        if keep_from_ns is not None:
            while len(commands) > 1 and commands[1][0] <= keep_from_ns:
                commands.popleft()

    def commands(self) -> list:
        return list(self._commands)

    def torque_at(self, t_ns: int) -> tuple[float, float]:
        """The command taken to act at t_ns (zero before the first one)."""
        tau = (0.0, 0.0)
        for start, value in self._commands:
            if start > t_ns:
                break
            tau = value
        return tau

    def predict(self, stamp_ns: int, q, dq, target_ns: int, model: DiffDriveModel | None = None):
        """(q, dq) of the CG at ``target_ns`` from the odometry (q, dq) stamped ``stamp_ns``,
        or None if the prediction is not finite (inputs far outside any robot's range). A
        horizon <= 0 returns q and dq themselves (nothing is integrated). ``model``: the
        robot to integrate instead of the predictor's own (adaptive_ct's estimate)."""
        self.last_horizon_ns = target_ns - stamp_ns
        if target_ns <= stamp_ns:
            return q, dq
        self.predictions += 1
        try:
            out = self._integrate(model or self.model, stamp_ns, q, dq, target_ns)
        except (ValueError, OverflowError):  # sin/cos of inf: the state overflowed
            return None
        if not all(math.isfinite(v) for v in (*out[0], *out[1])):
            return None
        return out

    def _integrate(self, model, stamp_ns, q, dq, target_ns):
        theta = q[2]
        v, omega = model.twist_from_velocity(theta, dq)
        state = (q[0], q[1], theta, v, omega, 0.0, 0.0)
        # the command acting at the stamp, then each one that starts before the target
        tau = (0.0, 0.0)
        switches = []
        for start, value in self._commands:
            if start <= stamp_ns:
                tau = value
            elif start < target_ns:
                switches.append((start, value))
        t = stamp_ns
        for end, value in [*switches, (target_ns, None)]:
            duration = (end - t) / NS
            n = max(1, math.ceil(duration / PREDICTION_STEP - 1e-9))
            h = duration / n
            for _ in range(n):
                state = rk4_step_scalar(model, state, tau[0], tau[1], h)
            t, tau = end, value
        x, y, th, v, omega = state[:5]
        return (x, y, th), model.velocity_from_twist(th, v, omega)
