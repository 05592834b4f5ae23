"""What ``ct_controller`` does at each sample, without ROS: inputs, watchdog, law, metrics.

Times are integer nanoseconds on the node's clock (ROS time, so sim time under /clock).
The inputs are refused when non-finite; a sample runs the law only if the latest odometry is
younger than ``input_timeout`` and the latest reference window covers the sample instant. A
window is a planned trajectory (as for ros2_controllers' JointTrajectoryController): it stays
valid to its last point, so a silent path publisher is noticed when its horizon runs out.
Otherwise it commands zero torque and says why; when good input returns, control resumes by
itself with the law's state (integrator) reset (``restart``: what a law has learnt about the
robot, adaptive_ct's estimate, is held meanwhile and kept).

Odometry is accepted here too (``accept_odometry``): a non-unit orientation, a value that is
not finite or above MAX_INPUT_MAGNITUDE, a stamp further in the future than input_timeout
(never usable, and it would make every later stamp look old) or older than the previous one
is refused with the reason. With the ``odom`` trigger (lockstep) each accepted odometry is one
sample, answered once, and only once a reference covers it (``pending_sample``).

With the ``timer`` trigger and a ``StatePredictor`` (runtime/predictor.py) enabled, the law
runs on the odometry predicted to the instant the sample's command acts (t_k + the actuation
latency) against the reference at that instant; the predictor learns every command sent.
With a law that estimates the robot (adaptive_ct) the prediction integrates its current
estimate (``estimated_model``), and each controlled sample's result carries the estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from wmr_controller.common.angles import quaternion_yaw
from wmr_controller.common.constants import AXES, NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.topics import MAX_INPUT_MAGNITUDE
from wmr_controller.laws.base import ControlOutput
from wmr_controller.model.dynamics import velocity_from_body_twist
from wmr_controller.reference.sampled import SampledTrajectory


@dataclass
class Odometry:
    stamp_ns: int
    q: tuple[float, float, float]
    dq: tuple[float, float, float]


@dataclass
class Reference:
    stamp_ns: int  # JointTrajectory header stamp: points are at stamp + time_from_start
    trajectory: SampledTrajectory

    def covers(self, t_ns: int) -> bool:
        t = (t_ns - self.stamp_ns) / NS
        return self.trajectory.start_time - 1e-9 <= t <= self.trajectory.end_time


class Fault(str):
    """Why a sample commands zero torque: the text, and ``kind`` naming the cause."""

    def __new__(cls, kind: str, text: str):
        fault = super().__new__(cls, text)
        fault.kind = kind
        return fault


@dataclass
class SampleResult:
    stamp_ns: int
    tau_wheels: tuple[float, float]
    output: ControlOutput | None  # None when the watchdog held zero torque
    fault: Fault | None  # why zero torque was commanded, or None
    notice: str | None = None  # something to say once (the reference turned infeasible)
    error_ns: int | None = None  # the instant output.error is for (stamp_ns unless predicted)
    estimate: tuple[float, ...] | None = None  # the law's theta_hat after the sample, if any


def odometry_from_body_twist(stamp_ns, x, y, yaw, vx_body, vy_body, omega) -> Odometry | None:
    """The CG's q, dq from a pose and a twist expressed in base_link (at the CG); None if a
    value is not finite or above MAX_INPUT_MAGNITUDE."""
    values = (x, y, yaw, vx_body, vy_body, omega)
    if not all(abs(v) <= MAX_INPUT_MAGNITUDE for v in values):  # False for NaN too
        return None
    return Odometry(stamp_ns, (x, y, yaw), velocity_from_body_twist(yaw, vx_body, vy_body, omega))


class TrackingMetrics:
    """Online per-axis max |e|, RMS, ISE and min/max of the tracking error: the definition of
    ``sim.metrics.tracking_metrics``, accumulated sample by sample."""

    def __init__(self):
        self.n = 0
        self.sum_sq = [0.0, 0.0, 0.0]
        self.ise = [0.0, 0.0, 0.0]
        self.lo = [math.inf] * 3
        self.hi = [-math.inf] * 3
        self._last = None

    def add(self, t: float, error) -> None:
        """One sample (plain floats: 3 values, a tenth of numpy's cost; the same arithmetic)."""
        e0, e1, e2 = (float(v) for v in error)
        sq = (e0 * e0, e1 * e1, e2 * e2)
        if self._last is not None:
            t0, sq0 = self._last
            dt, ise = t - t0, self.ise
            for i in range(3):
                ise[i] += 0.5 * (sq[i] + sq0[i]) * dt
        self._last = (t, sq)
        self.n += 1
        sum_sq, lo, hi = self.sum_sq, self.lo, self.hi
        for i, e in enumerate((e0, e1, e2)):
            sum_sq[i] += sq[i]
            lo[i] = min(lo[i], e)
            hi[i] = max(hi[i], e)

    def as_dict(self) -> dict:
        if self.n == 0:
            return {}
        return {
            axis: {
                "max_abs": float(max(abs(self.lo[i]), abs(self.hi[i]))),
                "rms": float(math.sqrt(self.sum_sq[i] / self.n)),
                "ise": float(self.ise[i]),
                "min": float(self.lo[i]),
                "max": float(self.hi[i]),
            }
            for i, axis in enumerate(AXES)
        }


INFEASIBLE_NOTICE = (
    "the reference asks for sideways motion the robot cannot make (lateral axle speed not ~0): "
    "following the nearest feasible one, heading from the path tangent"
)


class TrackingController:
    """Holds the latest inputs and runs one law at each sample instant."""

    def __init__(self, law, input_timeout: float, trigger: str = "timer", metrics_from=0.0):
        self.law = law
        self.metrics_from_ns = int(round(metrics_from * NS))  # after the first controlled sample
        self.first_controlled_ns: int | None = None
        self.input_timeout_ns = int(round(input_timeout * NS))
        self.trigger = trigger
        self.odometry: Odometry | None = None
        self.reference: Reference | None = None
        self.faulted = True  # no sample run yet: the first good one starts from reset state
        self.answered_ns: int | None = None  # the last sample's instant (odom trigger: its stamp)
        self.metrics = TrackingMetrics()
        self.odometry_age_max_ns = 0  # of the odometry each controlled sample used
        # of each accepted odometry when it was taken: the transport, and how late it ran
        self.odometry_arrival_age_max_ns = 0
        self.samples = 0
        self.zero_samples = 0
        self._told_infeasible = False
        self.predictor = None  # a runtime.predictor.StatePredictor, used with the timer trigger

    def set_law(self, law) -> None:
        """A new law (new gains or type) takes effect at the next sample, from reset state; an
        estimating law continues from the previous one's estimate (``continue_from``)."""
        previous, self.law = self.law, law
        law.reset()
        if hasattr(law, "continue_from"):
            law.continue_from(previous)

    def set_input_timeout(self, seconds: float) -> None:
        self.input_timeout_ns = int(round(seconds * NS))

    def set_predictor(self, predictor) -> None:
        """Run the law on the state ``predictor`` predicts to the instant its command acts,
        while ``predictor.enabled`` (it learns the commands sent either way; None: the
        odometry as received). Only with the timer trigger: with the odom trigger (lockstep)
        each sample is its odometry's instant and the plant holds the answer from then on,
        so there is no latency to predict through."""
        self.predictor = predictor

    def predicting(self) -> bool:
        p = self.predictor
        return p is not None and p.enabled and self.trigger == "timer"

    def accept_odometry(self, stamp_ns, x, y, orientation, vx_body, vy_body, omega, now_ns):
        """Take an odometry message (pose of the CG, ``orientation`` an (x, y, z, w) unit
        quaternion, twist in base_link at the CG) received at ``now_ns``: None, or the Fault
        saying why it is refused (the previous odometry is kept)."""
        yaw = quaternion_yaw(*orientation)
        if yaw is None:
            return Fault("bad_odometry", "odometry refused: orientation is not a unit quaternion")
        odom = odometry_from_body_twist(stamp_ns, x, y, yaw, vx_body, vy_body, omega)
        if odom is None:
            text = "odometry refused: pose or twist not finite or above 1e9"
            return Fault("bad_odometry", text)
        last = self.odometry
        if self.trigger == "odom" and last is not None:
            now_ns = max(now_ns, last.stamp_ns)  # lockstep: the clock may lag the odometry
        if odom.stamp_ns - now_ns > self.input_timeout_ns:
            ahead = (odom.stamp_ns - now_ns) / NS
            return Fault(
                "odometry_future", f"odometry refused: stamped {ahead:.3f} s ahead of the clock"
            )
        if last is not None and odom.stamp_ns < last.stamp_ns:
            return Fault(
                "odometry_backwards", "odometry refused: stamp older than the previous one"
            )
        self.odometry = odom
        self.odometry_arrival_age_max_ns = max(self.odometry_arrival_age_max_ns, now_ns - stamp_ns)
        return None

    def accept_reference(self, reference: Reference) -> None:
        self.reference = reference

    def pending_sample(self) -> int | None:
        """Odom trigger: the stamp of the odometry still to be answered, once a reference
        covers it (a lockstep sample waits for its reference), else None."""
        odom, ref = self.odometry, self.reference
        if odom is None or odom.stamp_ns == self.answered_ns:
            return None
        if ref is None or not ref.covers(odom.stamp_ns):
            return None
        return odom.stamp_ns

    def sampled_already(self, now_ns: int) -> bool:
        """Timer trigger: ``now_ns`` is the last sample's instant. A timer on /clock can fire
        twice on one clock reading; a second sample there would step the law's integrators
        twice for one period and send a second command for that instant. (An earlier instant
        is a clock reset, a replay started again: sampled.)"""
        return now_ns == self.answered_ns

    def fault(self, now_ns: int) -> Fault | None:
        """Why a sample at now_ns cannot run the law, or None."""
        odom, ref, timeout = self.odometry, self.reference, self.input_timeout_ns
        if odom is None:
            return Fault("no_odometry", "no odometry received yet")
        if now_ns - odom.stamp_ns > timeout:
            age = (now_ns - odom.stamp_ns) / NS
            return Fault("stale_odometry", f"odometry is {age:.3f} s old (input_timeout)")
        if odom.stamp_ns - now_ns > timeout:
            ahead = (odom.stamp_ns - now_ns) / NS
            return Fault("future_odometry", f"odometry stamped {ahead:.3f} s in the future")
        if ref is None:
            return Fault("no_reference", "no reference received yet")
        t = (now_ns - ref.stamp_ns) / NS
        if t < ref.trajectory.start_time - 1e-9:
            return Fault("reference_later", "reference window starts after this sample")
        if t > ref.trajectory.end_time:
            return Fault("reference_ended", "reference window ends before this sample")
        return None

    def sample(self, now_ns: int, dt: float) -> SampleResult:
        """One sample at now_ns; dt is the sample period (the law's integration step)."""
        self.samples += 1
        self.answered_ns = now_ns
        result = self._sample(now_ns, dt)
        if self.predictor is not None and self.trigger == "timer":  # every command, zeros too
            keep = now_ns - self.input_timeout_ns  # no older odometry is ever used
            self.predictor.command_sent(now_ns, result.tau_wheels, keep)
        return result

    def _sample(self, now_ns: int, dt: float) -> SampleResult:
        reason = self.fault(now_ns)
        if reason is None and self.predicting():
            act_ns = self.predictor.target_ns(now_ns)
            if not self.reference.covers(act_ns):
                text = "reference window ends before the instant this sample's command acts"
                reason = Fault("reference_ended", text)
        if reason is not None:
            self.faulted = True
            self.zero_samples += 1
            return SampleResult(now_ns, (0.0, 0.0), None, reason)
        if self.faulted:
            self.law.restart()
            self.faulted = False
        odom, ref = self.odometry, self.reference
        q, dq, at_ns = odom.q, odom.dq, now_ns
        if self.predicting():  # the state and the reference at the instant the command acts
            at_ns = self.predictor.target_ns(now_ns)
            estimated = getattr(self.law, "estimated_model", None)  # adaptive_ct's theta_hat
            model = estimated() if estimated is not None else None
            predicted = self.predictor.predict(odom.stamp_ns, q, dq, at_ns, model)
            if predicted is None:
                text = "prediction not finite: odometry or commands beyond the model's range"
                return self._refuse_output(now_ns, Fault("prediction", text))
            q, dq = predicted
        t = (at_ns - ref.stamp_ns) / NS
        q_d, dq_d, d2q_d = ref.trajectory.sample(t)
        try:
            out = self.law.compute(q, dq, q_d, dq_d, d2q_d, dt)
        except ConfigError as exc:  # the law refuses a non-finite input
            return self._refuse_output(now_ns, Fault("law_input", f"law refused its input: {exc}"))
        if not all(math.isfinite(v) for v in (*out.tau_wheels, *out.error)):
            text = f"law output not finite: {out.tau_wheels}"
            return self._refuse_output(now_ns, Fault("law_output", text))
        self.odometry_age_max_ns = max(self.odometry_age_max_ns, now_ns - odom.stamp_ns)
        if self.first_controlled_ns is None:
            self.first_controlled_ns = now_ns
        if now_ns - self.first_controlled_ns >= self.metrics_from_ns:
            self.metrics.add((now_ns - self.first_controlled_ns) / NS, out.error)
        infeasible = getattr(self.law, "infeasible_reference_seen", False)
        notice = INFEASIBLE_NOTICE if infeasible and not self._told_infeasible else None
        self._told_infeasible = infeasible
        theta = getattr(self.law, "theta", None)
        estimate = None if theta is None else tuple(float(v) for v in theta)
        return SampleResult(now_ns, out.tau_wheels, out, None, notice, at_ns, estimate)

    def _refuse_output(self, now_ns: int, reason: Fault) -> SampleResult:
        """Zero torque instead of a torque that cannot be trusted; the law restarts from its
        reset state at the next good sample (its state may hold the bad value)."""
        self.faulted = True
        self.zero_samples += 1
        return SampleResult(now_ns, (0.0, 0.0), None, reason)
