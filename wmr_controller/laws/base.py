"""What every control law shares: gains, the output, and how a law is built from its mapping.

A law class says what its mapping (``make_law``'s: the paper's symbols kp, kv, ki per axis)
may hold: ``gain_terms`` (of kp, kv, ki), whether it takes ``integral_limit``, and
``settings``, its own numbers as ParamSpecs named by their key. ``from_spec`` checks a mapping
against exactly these specs, which are also ct_controller's ROS parameters and a scenario's
``controller`` keys (``gains.<axis>.<p|d|i>``, ros2_control's pid vocabulary: ``gain_spec``;
``integral_limit``, 0 for none; ``<law>.<key>`` on the node): offline and on the robot the
same values are refused, in the same words (laws/parameters.py translates).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

from wmr_controller.common.constants import DEFAULT_SAMPLE_PERIOD
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import per_axis
from wmr_controller.common.params import ParamSpec, double

GAIN_LIMIT = 1e6  # largest gain accepted: beyond it the products in a law near overflow
GAIN_TERMS = {  # make_law key: (gains.<axis>.<suffix>, unit, what it is)
    "kp": ("p", "1/s^2", "proportional gain Kp"),
    "kv": ("d", "1/s", "derivative gain Kv"),
    "ki": ("i", "1/s^3", "integral gain Ki"),
}
GAIN_DEFAULTS = {"kp": 2.0, "kv": 1.0, "ki": 0.0}  # per axis, on the node and in a scenario
# The shortest sample period accepted anywhere (scenarios, ct_controller, plant_sim,
# path_publisher): 0.1 ms, where rclpy's EventsExecutor still returns from every spin slice
# with a sample's work in its timer callback on this 2-core machine, under load too (shorter:
# its slices stopped returning at 1 us, bench/bench_timer_floor.py, results_timer_floor.json)
MIN_SAMPLE_PERIOD = 1e-4
SAMPLE_PERIOD = double(
    "sample_period",
    DEFAULT_SAMPLE_PERIOD,
    "Sample period T of the law",
    "s",
    MIN_SAMPLE_PERIOD,
    10.0,
)
INTEGRAL_LIMIT = double(
    "integral_limit",
    0.0,
    "Bound on each axis' error integral, 0 for none",
    "m s | rad s",
    0.0,
    1e6,
)


def gain_spec(axis: str, term: str) -> ParamSpec:
    """``gains.<axis>.<p|d|i>``: one gain of one axis, as ct_controller and a scenario take it."""
    suffix, unit, what = GAIN_TERMS[term]
    return double(
        f"gains.{axis}.{suffix}", GAIN_DEFAULTS[term], f"{what} ({term}) of axis {axis}", unit,
        0.0, GAIN_LIMIT,
    )  # fmt: skip


def sample_period(spec: dict) -> float:
    """The sample period T a law runs at on ct_controller, in tune and in sweep (and at which
    every run's metrics are taken): its mapping's ``sample_period``, else the node's default
    (a continuous law has none of its own). The one place this is decided."""
    period = spec.get("sample_period")
    return DEFAULT_SAMPLE_PERIOD if period is None else float(period)


@dataclass(frozen=True)
class Gains:
    """Per-axis gains (x, y, theta): Kp [1/s^2], Kv [1/s], Ki [1/s^3], each in [0, 1e6]."""

    kp: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kv: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ki: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def create(cls, kp=0.0, kv=0.0, ki=0.0, where: str = "gains") -> Gains:
        return cls(
            *(
                per_axis(value, f"{where}.{term}", 0.0, GAIN_LIMIT)
                for term, value in (("kp", kp), ("kv", kv), ("ki", ki))
            )
        )


class ControlOutput(NamedTuple):
    tau_wheels: tuple[float, float]  # [left, right] N m, after saturation
    tau3: tuple[float, float, float]  # generalized force of eq. 4
    error: tuple[float, float, float]  # e = q_d - q
    error_rate: tuple[float, float, float]  # de = dq_d - dq
    saturated: bool


def check_setting(spec: ParamSpec, value, where: str):
    """``spec.check(value)`` with the error naming ``<where>.<key>``."""
    return replace(spec, name=f"{where}.{spec.name}").check(value)


class LawSpec:
    """Building a law from its mapping (mixed into every law class)."""

    name = ""
    gain_terms: tuple[str, ...] = ()
    takes_integral_limit = False
    settings: tuple[ParamSpec, ...] = ()
    default_sample_period: float | None = None  # None: continuous unless a period is given

    @classmethod
    def spec_keys(cls) -> set[str]:
        keys = {"sample_period", *cls.gain_terms, *(s.name for s in cls.settings)}
        return keys | ({"integral_limit"} if cls.takes_integral_limit else set())

    @classmethod
    def tunable_settings(cls) -> tuple[ParamSpec, ...]:
        """The settings ``tune`` searches: those whose spec has a ``search_range``."""
        return tuple(s for s in cls.settings if s.search_range)

    @classmethod
    def arguments(cls, spec: dict, where: str = "controller") -> dict:
        """The constructor's keyword arguments from a mapping, every value checked."""
        allowed = cls.spec_keys()
        unknown = sorted(set(spec) - allowed - {"type"}, key=str)
        if unknown:
            raise ConfigError(
                f"{where}.{unknown[0]}: unknown key (expected: {', '.join(sorted(allowed))})"
            )
        period = spec.get("sample_period", cls.default_sample_period)
        args = {
            "sample_period": None if period is None else check_setting(SAMPLE_PERIOD, period, where)
        }
        if cls.gain_terms:
            args["gains"] = Gains.create(
                **{t: spec.get(t, 0.0) for t in cls.gain_terms}, where=where
            )
        if cls.takes_integral_limit:  # 0 (the default) for none
            limit = check_setting(INTEGRAL_LIMIT, spec.get("integral_limit", 0.0), where)
            args["integral_limit"] = limit or None
        for s in cls.settings:
            args[s.name] = check_setting(s, spec.get(s.name, s.default_value), where)
        return args

    @classmethod
    def from_spec(cls, spec: dict, model, where: str = "controller"):
        return cls(model, **cls.arguments(spec, where))

    def restart(self) -> None:
        """Control resumes after a gap (zero torque): forget the loop's state. What a law has
        learnt about the robot (adaptive_ct's estimate) is kept; ``reset`` forgets it too."""
        self.reset()
