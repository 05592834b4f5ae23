"""Monte Carlo robustness sweep of one law and gain set, the pure core of ``sweep``
(docs/tuning.md): the distribution file, the draws, the evaluation of a chunk of variations in
one batched simulation, the aggregation and the worst cases. No I/O but reading files.

Variation i of a sweep is a pure function of (seed, i): its numbers come from
``default_rng(SeedSequence(seed, spawn_key=(i,)))``, in the fixed order of QUANTITIES, then two
seeds for its odometry noise and its actuation delay (sim/loop_effects.py). So the result
does not depend on how the variations are cut into chunks or on who computes them, and any one
variation can be re-drawn on its own (the worst cases are).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from wmr_controller.common.constants import AXES, DEFAULT_SAMPLE_PERIOD
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import per_axis
from wmr_controller.common.yaml_io import load_yaml
from wmr_controller.laws.paper_batch import batch_form, make_batch_law
from wmr_controller.laws.parameters import flatten, law_mapping
from wmr_controller.laws.registry import LAW_TYPES, make_law
from wmr_controller.model.dynamics import DiffDriveModel, RobotParameters, batch_model
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.sim.batch import simulate_batch
from wmr_controller.sim.loop_effects import delay_steps, noise_sequence
from wmr_controller.sim.sampling import step_times, steps_per_sample
from wmr_controller.sim.scenario import Scenario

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
SPEC_KEYS = {
    "count": "variations per scenario",
    "seed": "fixes every draw",
    "vary": "{quantity: distribution}",
    "scenarios": "scenario files, when none are given on the command line",
    "integration_step": "s, RK4 step of the plant (default 0.01); delays are whole steps",
    "chunk_size": "variations per batched simulation, the unit of work (default 1024)",
    "error_bound": "m and rad: a run fails beyond it (default automatic, as tune)",
    "worst_cases": "how many worst variations per scenario are written back (default 3)",
    "rank_by": "the metric that orders the worst cases (default max_position)",
}
QUANTILES = (0.5, 0.9, 0.99, 0.999)
RANK_METRICS = ("max_position",) + tuple(f"{m}_{a}" for m in ("max_abs", "rms") for a in AXES)
MAX_COUNT = 100_000_000
MAX_CHUNK_BYTES = 2**30  # per chunk: its noise (48 B) and delay (8 B) per sample and variation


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

    def as_dict(self) -> dict:
        out = {self.kind: self.a if self.kind == "constant" else [self.a, self.b]}
        if self.clip:
            out["clip"] = list(self.clip)
        return out


@dataclass(frozen=True)
class SweepSpec:
    count: int
    seed: int
    vary: dict  # name -> Distribution, in QUANTITIES order
    scenarios: tuple = ()
    integration_step: float = 0.01
    chunk_size: int = 1024
    error_bound: float | None = None
    worst_cases: int = 3
    rank_by: str = "max_position"

    def as_dict(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["vary"] = {k: d.as_dict() for k, d in self.vary.items()}
        out["scenarios"] = list(self.scenarios)
        return out


def _num(value, where, integer=False, minimum=None, exclusive=False):
    ok_type = int if integer else int | float
    if isinstance(value, bool) or not isinstance(value, ok_type):
        what = "an integer" if integer else "a number"
        raise ConfigError(f"{where}: expected {what}, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{where}: must be finite, got {value!r}")
    if minimum is not None and (value <= minimum if exclusive else value < minimum):
        raise ConfigError(f"{where}: must be {'>' if exclusive else '>='} {minimum}, got {value!r}")
    return value if integer else float(value)


def _pair(value, where):
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ConfigError(f"{where}: expected two numbers [a, b], got {value!r}")
    return tuple(_num(v, f"{where}[{i}]") for i, v in enumerate(value))


def parse_distribution(name: str, value) -> Distribution:
    where = f"vary.{name}"
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: expected a mapping like {{uniform: [lo, hi]}}, got {value!r}")
    kinds = [k for k in ("uniform", "normal", "constant") if k in value]
    unknown = sorted(set(value) - {"uniform", "normal", "constant", "clip"}, key=str)
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]}: unknown key (uniform, normal, constant, clip)")
    if len(kinds) != 1:
        raise ConfigError(f"{where}: expected exactly one of uniform, normal, constant")
    kind = kinds[0]
    clip = None
    if "clip" in value:
        if kind != "normal":
            raise ConfigError(f"{where}.clip: only for a normal distribution")
        clip = _pair(value["clip"], f"{where}.clip")
        if not clip[0] < clip[1]:
            raise ConfigError(f"{where}.clip: expected lo < hi, got {list(clip)}")
    if kind == "constant":
        dist = Distribution(kind, _num(value[kind], f"{where}.constant"))
    else:
        a, b = _pair(value[kind], f"{where}.{kind}")
        if kind == "uniform" and not a <= b:
            raise ConfigError(f"{where}.uniform: expected lo <= hi, got {[a, b]}")
        if kind == "normal" and not b >= 0:
            raise ConfigError(f"{where}.normal: the std must be >= 0, got {b}")
        dist = Distribution(kind, a, b, clip)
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
    return dist


def parse_spec(data, where: str = "distribution") -> SweepSpec:
    """A SweepSpec from the mapping of a distribution file; every error names its field."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping with {', '.join(SPEC_KEYS)}")
    unknown = sorted(set(data) - set(SPEC_KEYS), key=str)
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown key (expected: {', '.join(SPEC_KEYS)})")
    for key in ("count", "seed", "vary"):
        if key not in data:
            raise ConfigError(f"{key}: missing")
    vary = data["vary"]
    if not isinstance(vary, dict) or not vary:
        raise ConfigError("vary: expected a mapping {quantity: distribution} (at least one)")
    for name in vary:
        if name not in QUANTITIES:
            raise ConfigError(f"vary.{name}: unknown quantity (expected: {', '.join(QUANTITIES)})")
    scenarios = data.get("scenarios", [])
    if not isinstance(scenarios, list) or not all(isinstance(s, str) for s in scenarios):
        raise ConfigError("scenarios: expected a list of scenario files")
    bound = data.get("error_bound")
    rank_by = data.get("rank_by", "max_position")
    if rank_by not in RANK_METRICS:
        expected = ", ".join(RANK_METRICS)
        raise ConfigError(f"rank_by: unknown {rank_by!r} (expected one of: {expected})")
    count = _num(data["count"], "count", integer=True, minimum=1)
    if count > MAX_COUNT:
        raise ConfigError(f"count: at most {MAX_COUNT}, got {count}")
    seed = _num(data["seed"], "seed", integer=True, minimum=0)
    if seed >= 2**63:
        raise ConfigError(f"seed: must be < 2^63, got {seed}")
    spec = SweepSpec(
        count=count,
        seed=seed,
        vary={n: parse_distribution(n, vary[n]) for n in QUANTITIES if n in vary},
        scenarios=tuple(scenarios),
        integration_step=_num(
            data.get("integration_step", 0.01), "integration_step", minimum=0.0, exclusive=True
        ),
        chunk_size=_num(data.get("chunk_size", 1024), "chunk_size", integer=True, minimum=1),
        error_bound=None
        if bound is None
        else _num(bound, "error_bound", minimum=0.0, exclusive=True),
        worst_cases=_num(data.get("worst_cases", 3), "worst_cases", integer=True, minimum=0),
        rank_by=rank_by,
    )
    h = spec.integration_step
    for name in ("latency", "sample_jitter"):
        if name in spec.vary and 0.0 < spec.vary[name].support()[1] < 0.5 * h:
            raise ConfigError(
                f"vary.{name}: every value rounds to 0 integration steps of {h:g} s; "
                "set a smaller integration_step"
            )
    return spec


def load_spec(path) -> SweepSpec:
    return parse_spec(load_yaml(path, "distribution"))


def with_overrides(spec: SweepSpec, **changes) -> SweepSpec:
    """The spec with command-line values (None: keep); re-validated."""
    data = spec.as_dict()
    data.update({k: v for k, v in changes.items() if v is not None})
    return parse_spec(data)


# ---- the draws -----------------------------------------------------------------------------
def variation_rng(seed: int, i: int):
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,)))


def draw(spec: SweepSpec, i0: int, i1: int) -> dict:
    """{quantity: (n,) u} for the declared quantities (0 for the others), and (n,) uint64
    ``noise_seed``, ``delay_seed``, for variations i0 .. i1 - 1."""
    n = i1 - i0
    out = {name: np.zeros(n) for name in QUANTITIES}
    out["noise_seed"] = np.zeros(n, dtype=np.uint64)
    out["delay_seed"] = np.zeros(n, dtype=np.uint64)
    for j, i in enumerate(range(i0, i1)):
        rng = variation_rng(spec.seed, i)
        for name, dist in spec.vary.items():
            out[name][j] = dist.draw(rng)
        out["noise_seed"][j], out["delay_seed"][j] = rng.integers(0, 2**63, 2, dtype=np.uint64)
    return out


def nominal_draws(n: int = 1) -> dict:
    out = {name: np.zeros(n) for name in QUANTITIES}
    out["noise_seed"] = np.zeros(n, dtype=np.uint64)
    out["delay_seed"] = np.zeros(n, dtype=np.uint64)
    return out


# ---- one scenario, ready to sweep ---------------------------------------------------------
@dataclass
class SweepCase:
    """What a chunk needs to know of one scenario (pickled to the workers)."""

    name: str
    source: str
    scenario: Scenario
    controller: dict  # make_law spec: type, gains, sample_period (T), integral_limit, ...
    controller_robot: RobotParameters
    period: float
    step: float
    error_bound: float
    start: np.ndarray = field(repr=False)  # (5,) x, y, theta, v, omega
    reference_cg_offset: float = 0.0

    def trajectory(self):
        """The reference of the nominal plant (the variations do not move it)."""
        return self.scenario.trajectory()


def controller_from_params(path) -> tuple[dict, RobotParameters]:
    """(make_law spec, controller model) from a ct_controller parameter file (tune's output)."""
    data = load_yaml(path, "--params")
    try:
        p = data["ct_controller"]["ros__parameters"]
    except (KeyError, TypeError):
        raise ConfigError(f"--params: {path} has no 'ct_controller: ros__parameters:'") from None
    if not isinstance(p, dict):
        raise ConfigError(f"--params: {path}: ros__parameters is not a mapping")
    flat = flatten({k: v for k, v in p.items() if k != "robot"})
    try:
        spec = law_mapping(flat)
        make_law(spec, DiffDriveModel(robot_from_parameter_file()))  # checked as ct_controller
    except ConfigError as exc:
        raise ConfigError(f"--params: {exc}") from None
    robot = p.get("robot")
    model = (
        RobotParameters.from_mapping(robot, "--params: robot") if robot is not None
        else robot_from_parameter_file()
    )  # fmt: skip
    return spec, model


def automatic_bound(trajectory, start, duration, period) -> float:
    """tune's: max(0.1, 2 x the largest error of a robot that stays at its start)."""
    n = round(duration / period)
    q, _, _ = trajectory.evaluate(step_times(n + 1, period))
    still = max(
        np.max(np.hypot(q[:, 0] - start[0], q[:, 1] - start[1])),
        np.max(np.abs(np.angle(np.exp(1j * (q[:, 2] - start[2]))))),
    )
    return max(0.1, 2.0 * float(still))


def prepare_case(scenario: Scenario, spec: SweepSpec, source: str, params=None) -> SweepCase:
    """Check that the scenario can be swept with this spec; ConfigError naming what is wrong."""
    if params is None:
        controller, robot = dict(scenario.controller), scenario.controller_robot
    else:
        controller, robot = params
    kind = controller.get("type")
    if batch_form(kind) is None:
        raise ConfigError(
            f"{source}: controller.type {kind!r} has no batch form and cannot be swept "
            f"(laws with one: {', '.join(k for k in LAW_TYPES if batch_form(k))})"
        )
    for key in ("measurement_noise", "actuation_delay"):
        if getattr(scenario, key) is not None:
            raise ConfigError(f"{source}: {key}: declare it in the distribution file instead")
    period = float(controller.get("sample_period") or DEFAULT_SAMPLE_PERIOD)
    controller["sample_period"] = period  # sampled, as ct_controller runs every law
    ratio = steps_per_sample(period, spec.integration_step)
    n_steps = round(scenario.duration / (period / ratio))
    if n_steps % ratio:
        raise ConfigError(
            f"{source}: duration {scenario.duration} is not whole samples of {period}"
        )
    n_rows = (n_steps // ratio + 1) * min(spec.chunk_size, spec.count)
    chunk_bytes = n_rows * (48 * any(k in spec.vary for k in NOISE) + 8)  # noise, delays
    if chunk_bytes > MAX_CHUNK_BYTES:
        raise ConfigError(
            f"chunk_size: {spec.chunk_size} variations of {source} hold "
            f"{chunk_bytes / 2**30:.1f} GiB of noise and delays per chunk (limit "
            f"{MAX_CHUNK_BYTES / 2**30:g} GiB): take a smaller chunk_size"
        )
    if "sample_jitter" in spec.vary:
        hi = spec.vary["sample_jitter"].support()[1]
        if round(hi / spec.integration_step) >= ratio:
            raise ConfigError(
                f"vary.sample_jitter: up to {hi:g} s must stay below {source}'s sample period "
                f"{period:g} s (at the integration step {spec.integration_step:g} s)"
            )
    LAW_TYPES[kind].from_spec(controller, DiffDriveModel(robot))  # refuse bad gains now
    trajectory = scenario.trajectory()
    start = np.array(scenario.start_state(trajectory).as_tuple()[:5])
    bound = spec.error_bound or automatic_bound(trajectory, start, scenario.duration, period)
    return SweepCase(
        scenario.name, source, scenario, controller, robot, period, spec.integration_step,
        bound, start, scenario.plant.cg_offset,
    )  # fmt: skip


# ---- a variation applied to a case ---------------------------------------------------------
def varied_plant(base: RobotParameters, u: dict, j: int) -> RobotParameters:
    values = {}
    for name in ROBOT_FIELDS:
        how = QUANTITIES[name][0]
        nominal = getattr(base, name)
        values[name] = nominal * (1.0 + u[name][j]) if how == "relative" else nominal + u[name][j]
    return RobotParameters(**values)


def noise_std(u: dict, j: int) -> list:
    return [float(u[name][j]) for name in NOISE]


def _gains(controller, key, n):
    return np.tile(per_axis(controller.get(key, 0.0), f"controller.{key}"), (n, 1))


def simulate_variations(case: SweepCase, spec: SweepSpec, u: dict, record: bool = False):
    """One batched run of the variations ``u`` (draw()) on the case."""
    n = len(u["mass"])
    scenario, period, h = case.scenario, case.period, case.step
    ratio = steps_per_sample(period, h)
    n_s = round(scenario.duration / period)
    plants = batch_model([varied_plant(scenario.plant, u, j) for j in range(n)])
    start = case.start + np.stack([u[k] for k in INITIAL], axis=1)
    dist = np.asarray(scenario.disturbance) + np.stack([u[k] for k in DISTURBANCE], axis=1)
    noise = delays = None
    if any(k in spec.vary for k in NOISE):
        noise = np.zeros((n_s + 1, n, 6))
        for j in range(n):
            std = noise_std(u, j)
            if any(std):
                noise[:, j] = noise_sequence(std, int(u["noise_seed"][j]), n_s + 1)
    if "latency" in spec.vary or "sample_jitter" in spec.vary:
        delays = np.stack(
            [
                delay_steps(
                    u["latency"][j],
                    u["sample_jitter"][j],
                    int(u["delay_seed"][j]),
                    n_s + 1,
                    h,
                    ratio,
                    "vary.sample_jitter",
                )  # fmt: skip
                for j in range(n)
            ],
            axis=1,
        )
    c = case.controller
    law = make_batch_law(
        c["type"], DiffDriveModel(case.controller_robot), _gains(c, "kp", n), _gains(c, "kv", n),
        _gains(c, "ki", n) if batch_form(c["type"]).uses_ki else None, period,
        c.get("integral_limit"),
    )  # fmt: skip
    return simulate_batch(
        plants, law, case.trajectory(), scenario.duration, h, start, control_period=period,
        disturbance=dist, measurement_noise=noise, metrics_from=scenario.metrics_from,
        error_bound=case.error_bound, record=record, actuation_delay=delays,
    )  # fmt: skip


def run_metrics(run) -> dict:
    """Per variation: {metric: (n,)} of a BatchRun (failed_at NaN when it did not fail)."""
    out = {"max_position": run.max_position, "effort": run.effort}
    out["saturated_fraction"] = run.saturated_fraction
    out["failed_at"] = run.failed_at
    for i, a in enumerate(AXES):
        out[f"max_abs_{a}"] = run.max_abs[:, i]
        out[f"rms_{a}"] = run.rms[:, i]
        out[f"ise_{a}"] = run.ise[:, i]
        out[f"min_{a}"] = run.error_min[:, i]
        out[f"max_{a}"] = run.error_max[:, i]
    return {k: np.asarray(v, dtype=float).copy() for k, v in out.items()}


def evaluate_chunk(task) -> dict:
    """The unit of work: (case, spec, i0, i1) -> per-variation metrics of i0 .. i1 - 1."""
    case, spec, i0, i1 = task
    return run_metrics(simulate_variations(case, spec, draw(spec, i0, i1)))


def chunk_tasks(cases, spec: SweepSpec) -> list:
    """Every (case, spec, i0, i1) of the sweep: each case's count cut into chunk_size pieces."""
    size = spec.chunk_size
    return [
        (case, spec, i0, min(i0 + size, spec.count))
        for case in cases
        for i0 in range(0, spec.count, size)
    ]


# ---- aggregation ---------------------------------------------------------------------------
Z_95 = 1.6448536269514722  # one-sided 95 % normal quantile


def wilson_upper(failures: int, n: int, z: float = Z_95) -> float:
    """One-sided upper confidence bound of a failure rate (Wilson score interval)."""
    p = failures / n
    centre = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return min(1.0, (centre + half) / (1 + z * z / n))


def _stats(values) -> dict | None:
    if len(values) == 0:
        return None
    qs = np.quantile(values, QUANTILES)
    out = {f"q{q:g}": float(v) for q, v in zip(QUANTILES, qs, strict=True)}
    out.update(mean=float(np.mean(values)), max=float(np.max(values)))
    return out


def concat(chunks: list) -> dict:
    return {k: np.concatenate([c[k] for c in chunks]) for k in chunks[0]}


def axis_metrics(m: dict, j: int) -> dict:
    """experiment's metrics layout {axis: {max_abs, rms, ise, min, max}} of variation j."""
    return {
        a: {k: float(m[f"{k}_{a}"][j]) for k in ("max_abs", "rms", "ise", "min", "max")}
        for a in AXES
    }


def worst_order(m: dict, rank_by: str) -> np.ndarray:
    """Variation indices, worst first: failed ones by failure time, then by ``rank_by``."""
    failed = np.isfinite(m["failed_at"])
    key = np.where(failed, -np.inf, -m[rank_by])
    when = np.where(failed, m["failed_at"], np.inf)
    return np.lexsort((np.arange(len(key)), key, when))


def drawn_values(case: SweepCase, spec: SweepSpec, i: int) -> dict:
    """The quantities of variation i, as values (not offsets): for the report."""
    u = draw(spec, i, i + 1)
    plant = varied_plant(case.scenario.plant, u, 0)
    out = {}
    for name in spec.vary:
        if name in ROBOT_FIELDS:
            out[name] = getattr(plant, name)
        elif name in INITIAL:
            out[name] = float(case.start[INITIAL.index(name)] + u[name][0])
        elif name in DISTURBANCE:
            out[name] = float(case.scenario.disturbance[DISTURBANCE.index(name)] + u[name][0])
        else:
            out[name] = float(u[name][0])
    return out


def summarize(case: SweepCase, spec: SweepSpec, m: dict, nominal: dict) -> dict:
    """The report of one scenario from its per-variation metrics (concat of the chunks)."""
    n = len(m["failed_at"])
    failed = np.isfinite(m["failed_at"])
    k = int(failed.sum())
    ok = ~failed
    stats = {
        name: _stats(m[name][ok])
        for name in (*RANK_METRICS, "effort", "saturated_fraction")
    }  # fmt: skip
    worst = []
    for rank, j in enumerate(worst_order(m, spec.rank_by)[: spec.worst_cases], start=1):
        j = int(j)
        worst.append(
            {
                "rank": rank,
                "variation": j,
                "failed_at": None if not failed[j] else float(m["failed_at"][j]),
                spec.rank_by: float(m[spec.rank_by][j]),
                "max_position": float(m["max_position"][j]),
                "metrics": axis_metrics(m, j),
                "values": drawn_values(case, spec, j),
            }
        )
    return {
        "name": case.name,
        "source": case.source,
        "law": case.controller["type"],
        "sample_period": case.period,
        "error_bound": case.error_bound,
        "variations": n,
        "failures": k,
        "failure_rate": k / n,
        "failure_rate_upper_95": wilson_upper(k, n),
        "first_failure_at": None if not k else float(np.min(m["failed_at"][failed])),
        "nominal": {
            "failed_at": None
            if not np.isfinite(nominal["failed_at"][0])
            else float(nominal["failed_at"][0]),
            "max_position": float(nominal["max_position"][0]),
            "metrics": axis_metrics(nominal, 0),
        },
        "quantiles_over": "the variations that did not fail",
        "stats": stats,
        "worst": worst,
    }


def evaluate_nominal(case: SweepCase, spec: SweepSpec) -> dict:
    """The scenario as written (u = 0, exact odometry, no delay), with the sweep's T and h."""
    return run_metrics(simulate_variations(case, spec, nominal_draws(1)))


def suite_summary(reports: list) -> dict:
    n = sum(r["variations"] for r in reports)
    k = sum(r["failures"] for r in reports)
    return {
        "scenarios": len(reports),
        "variations": n,
        "failures": k,
        "failure_rate": k / n,
        "failure_rate_upper_95": wilson_upper(k, n),
    }


# ---- worst cases as scenario files ---------------------------------------------------------
def _floats(values):
    return [float(v) for v in values]


def worst_case_scenario(case: SweepCase, spec: SweepSpec, i: int | None, rank: int) -> dict:
    """A scenario mapping that makes ``experiment`` run variation i of the case exactly
    (i None: the nominal run of the sweep, u = 0)."""
    u = nominal_draws(1) if i is None else draw(spec, i, i + 1)
    sc = case.scenario
    plant = varied_plant(sc.plant, u, 0)
    start = case.start + np.array([u[k][0] for k in INITIAL])
    controller = {k: v for k, v in case.controller.items() if k != "robot"}
    for key in ("kp", "kv", "ki"):
        if key in controller:
            controller[key] = list(per_axis(controller[key], f"controller.{key}"))
    controller["robot"] = dataclasses.asdict(case.controller_robot)
    what = f"worst case {rank} of {case.name}: variation {i} of seed {spec.seed}"
    data = {
        "name": f"{case.name}_nominal" if i is None else f"{case.name}_worst{rank}_v{i}",
        "description": f"sweep {f'nominal run of {case.name}' if i is None else what}",
        "robot": dataclasses.asdict(plant),
        "controller": controller,
        "trajectory": sc.trajectory_spec,
        "reference_cg_offset": float(case.reference_cg_offset),
        "duration": float(sc.duration),
        "integration_step": float(case.step),
        "initial_state": dict(zip(("x", "y", "theta", "v", "omega"), _floats(start), strict=True)),
        "disturbance": _floats(
            np.asarray(sc.disturbance) + np.array([u[k][0] for k in DISTURBANCE])
        ),
        "metrics_from": float(sc.metrics_from),
    }
    std = noise_std(u, 0)
    if any(std):
        data["measurement_noise"] = {"std": std, "seed": int(u["noise_seed"][0])}
    latency, jitter = float(u["latency"][0]), float(u["sample_jitter"][0])
    if latency or jitter:
        seed = int(u["delay_seed"][0])
        data["actuation_delay"] = {"latency": latency, "jitter": jitter, "seed": seed}
    return data
