"""Plant variations: the one model ``tune`` and ``sweep`` share (docs/tuning.md).

A variation is a value u per quantity of QUANTITIES: a robot parameter (``relative``: nominal
x (1 + u); ``offset``: nominal + u), the scenario's disturbance or start state + u, or the
odometry noise std, latency or jitter u itself. A ``Distribution`` says how u is drawn
(uniform, normal with an optional clip, constant), and what it must keep valid (a mass > 0).
``varied_plant`` and the other ``*_of`` functions apply u to a scenario, for both tools.

How u is drawn is each tool's: ``sweep`` draws variation i from its own stream
``default_rng(SeedSequence(seed, spawn_key=(i,)))`` (``draw``: independent of the chunks),
``tune`` its few variations from one stream (``draw_tune``: the nominal first, then uniform
+- ranges), each a pure function of the seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import NodeSpec, double, doubles
from wmr_controller.model.dynamics import RobotParameters

# name: (how u enters, unit, what must hold). relative: nominal x (1 + u); offset: nominal + u;
# value: the quantity is u itself.
QUANTITIES = {
    "mass": ("relative", "", "positive"),
    "inertia_z": ("relative", "", "positive"),
    "cg_offset": ("offset", "m", None),
    "wheel_radius": ("relative", "", "positive"),
    "wheel_separation": ("relative", "", "positive"),
    "wheel_inertia": ("relative", "", "nonnegative"),
    "wheel_viscous_friction": ("relative", "", "nonnegative"),
    "max_wheel_torque": ("relative", "", "positive"),
    "disturbance_fx": ("offset", "N", None),
    "disturbance_fy": ("offset", "N", None),
    "disturbance_mz": ("offset", "N m", None),
    "initial_x": ("offset", "m", None),
    "initial_y": ("offset", "m", None),
    "initial_theta": ("offset", "rad", None),
    "initial_v": ("offset", "m/s", None),
    "initial_omega": ("offset", "rad/s", None),
    "noise_position": ("value", "m", "nonnegative"),
    "noise_heading": ("value", "rad", "nonnegative"),
    "noise_velocity": ("value", "m/s", "nonnegative"),
    "noise_rate": ("value", "rad/s", "nonnegative"),
    "latency": ("value", "s", "nonnegative"),
    "sample_jitter": ("value", "s", "nonnegative"),
}
ROBOT_FIELDS = ("mass", "inertia_z", "cg_offset", "wheel_radius", "wheel_separation")
ROBOT_FIELDS += ("wheel_inertia", "wheel_viscous_friction", "max_wheel_torque")
NOISE = ("noise_position", "noise_position", "noise_heading", "noise_velocity")
NOISE += ("noise_velocity", "noise_rate")  # per channel x, y, theta, dx, dy, dtheta
INITIAL = ("initial_x", "initial_y", "initial_theta", "initial_v", "initial_omega")
DISTURBANCE = ("disturbance_fx", "disturbance_fy", "disturbance_mz")
DELAY = ("latency", "sample_jitter")
KINDS = ("uniform", "normal", "constant")

# the keys of one quantity's distribution, ``vary.<quantity>.<key>`` in a sweep file
DISTRIBUTION_KEYS = NodeSpec(
    "distribution",
    "How one quantity's u is drawn: exactly one of uniform, normal, constant.",
    (
        doubles("uniform", None, "u uniform in [lo, hi]", "", 2, default_text="-"),
        doubles("normal", None, "u normal [mean, std], std >= 0", "", 2, default_text="-"),
        doubles(
            "clip",
            None,
            "normal only: u beyond [lo, hi] is set to the bound",
            "",
            2,
            default_text="none",
        ),  # fmt: skip
        double("constant", None, "u is this value", default_text="-"),
    ),
    what="distribution key",
)


@dataclass(frozen=True)
class Distribution:
    """u ~ uniform(a, b), normal(a, b) (mean, std; clipped to ``clip``) or constant a."""

    kind: str
    a: float
    b: float = 0.0
    clip: tuple | None = None

    def support(self) -> tuple[float, float]:
        if self.kind == "uniform":
            return self.a, self.b
        if self.kind == "constant":
            return self.a, self.a
        return self.clip or (-math.inf, math.inf)

    def draw(self, rng) -> float:
        if self.kind == "uniform":
            return float(rng.uniform(self.a, self.b))
        if self.kind == "constant":
            return self.a
        u = float(rng.normal(self.a, self.b))
        return min(max(u, self.clip[0]), self.clip[1]) if self.clip else u

    def at(self, f: float) -> float:
        """The value of a uniform at f in [-1, 1] (its centre + f x its half width; a
        constant: itself): how ``tune`` draws from one stream."""
        if self.kind == "constant":
            return self.a
        if self.kind != "uniform":
            raise ConfigError(f"{self.kind}: tune draws uniform or constant variations only")
        return 0.5 * (self.a + self.b) + 0.5 * (self.b - self.a) * f

    def as_dict(self) -> dict:
        out = {self.kind: self.a if self.kind == "constant" else [self.a, self.b]}
        if self.clip:
            out["clip"] = list(self.clip)
        return out


def symmetric(half_width: float) -> Distribution:
    """u uniform in [-half_width, half_width] (tune's +- ranges)."""
    return Distribution("uniform", -float(half_width), float(half_width))


def parse_distribution(name: str, value, where: str | None = None) -> Distribution:
    """A Distribution of quantity ``name`` from its mapping, its support checked against
    what the quantity must keep (``vary.mass: every value must keep mass > 0 ...``)."""
    where = where or f"vary.{name}"
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: expected a mapping like {{uniform: [lo, hi]}}, got {value!r}")
    keys = DISTRIBUTION_KEYS.prefixed(where)
    kinds = [k for k in KINDS if k in value]
    if len(kinds) != 1:
        raise ConfigError(f"{where}: expected exactly one of uniform, normal, constant")
    known = {f"{where}.{k}": x for k, x in value.items() if k in DISTRIBUTION_KEYS.by_name}
    v = keys.validate(known)  # an unknown key: the file's one warning (sweep_file.py)
    kind = kinds[0]
    clip = v[f"{where}.clip"]
    if clip is not None:
        if kind != "normal":
            raise ConfigError(f"{where}.clip: only for a normal distribution")
        if not clip[0] < clip[1]:
            raise ConfigError(f"{where}.clip: expected lo < hi, got {clip}")
    if kind == "constant":
        dist = Distribution(kind, v[f"{where}.constant"])
    else:
        a, b = v[f"{where}.{kind}"]
        if kind == "uniform" and not a <= b:
            raise ConfigError(f"{where}.uniform: expected lo <= hi, got {[a, b]}")
        if kind == "normal" and not b >= 0:
            raise ConfigError(f"{where}.normal: the std must be >= 0, got {b}")
        dist = Distribution(kind, a, b, None if clip is None else tuple(clip))
    check_support(name, dist, where)
    return dist


def check_support(name: str, dist: Distribution, where: str) -> None:
    """ConfigError unless every value of ``dist`` keeps quantity ``name`` valid."""
    how, _, must = QUANTITIES[name]
    lo, hi = dist.support()
    low_limit = -1.0 if how == "relative" else 0.0
    if must == "positive" and not lo > low_limit:
        raise ConfigError(
            f"{where}: every value must keep {name} > 0: need u > {low_limit:g} "
            f"(add clip: [lo, hi] to a normal), got support [{lo:g}, {hi:g}]"
        )
    if must == "nonnegative" and not lo >= low_limit:
        raise ConfigError(
            f"{where}: every value must keep {name} >= 0: need u >= {low_limit:g} "
            f"(add clip: [lo, hi] to a normal), got support [{lo:g}, {hi:g}]"
        )


# ---- the draws -----------------------------------------------------------------------------
def nominal_draws(n: int = 1) -> dict:
    """{quantity: (n,) u = 0} and zero ``noise_seed``, ``delay_seed``: the scenario as written."""
    out = {name: np.zeros(n) for name in QUANTITIES}
    out["noise_seed"] = np.zeros(n, dtype=np.uint64)
    out["delay_seed"] = np.zeros(n, dtype=np.uint64)
    return out


def variation_rng(seed: int, i: int):
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,)))


def draw(seed: int, vary: dict, i0: int, i1: int) -> dict:
    """sweep's: {quantity: (n,) u} for the declared quantities (0 for the others), and (n,)
    uint64 ``noise_seed``, ``delay_seed``, for variations i0 .. i1 - 1: variation i from its
    own stream, the quantities in QUANTITIES order, then the two seeds."""
    out = nominal_draws(i1 - i0)
    for j, i in enumerate(range(i0, i1)):
        rng = variation_rng(seed, i)
        for name, dist in vary.items():
            out[name][j] = dist.draw(rng)
        out["noise_seed"][j], out["delay_seed"][j] = rng.integers(0, 2**63, 2, dtype=np.uint64)
    return out


TUNE_QUANTITIES = ("mass", "inertia_z", "cg_offset", "wheel_viscous_friction", *DISTURBANCE)


def draw_tune(vary: dict, count: int, rng) -> dict:
    """tune's: {quantity: (count,) u}, variation 0 the nominal one, then for each other one
    f uniform in [-1, 1] per quantity of TUNE_QUANTITIES (one stream, in that order) and
    u = ``Distribution.at(f)``; the noise std of every variation but the nominal."""
    out = nominal_draws(count)
    for j in range(1, count):
        f = rng.uniform(-1.0, 1.0, len(TUNE_QUANTITIES))
        for k, name in enumerate(TUNE_QUANTITIES):
            if name in vary:
                out[name][j] = vary[name].at(f[k])
    for name in ("noise_position", "noise_heading", "noise_velocity", "noise_rate"):
        if name in vary:
            out[name][1:] = vary[name].at(0.0)
    return out


# ---- a variation applied to a scenario -----------------------------------------------------
def varied_plant(base: RobotParameters, u: dict, j: int) -> RobotParameters:
    values = {}
    for name in ROBOT_FIELDS:
        how = QUANTITIES[name][0]
        nominal = getattr(base, name)
        values[name] = nominal * (1.0 + u[name][j]) if how == "relative" else nominal + u[name][j]
    return RobotParameters(**values)


def varied_disturbances(base, u: dict) -> np.ndarray:
    """(n, 3) the scenario's constant disturbance + u of every variation."""
    return np.asarray(base) + np.stack([u[k] for k in DISTURBANCE], axis=1)


def varied_starts(start, u: dict) -> np.ndarray:
    """(n, 5) the scenario's start state + u of every variation."""
    return np.asarray(start) + np.stack([u[k] for k in INITIAL], axis=1)


def noise_std(u: dict, j: int) -> list:
    """The odometry noise std of variation j per channel (x, y, theta, dx, dy, dtheta)."""
    return [float(u[name][j]) for name in NOISE]
