"""The realtime loop of the nodes in virtual time: deterministic, seeded, exact.

The cores the nodes call, on a simulated integer-nanosecond clock (this module only schedules
their events and carries their messages):

- plant_sim (``PlantLoop`` in realtime mode, from plant_sim's own parameter values): ticks
  every T from t = 0, each advancing the robot to the tick and publishing the odometry of that
  instant; a command is taken as the node takes it (held from its arrival, refused when late,
  out of order or off the sample grid; zero torque ``command_timeout`` after the last one);
- the odometry link and the command link (``LinkCore``, seeded): each message is offered when
  it reaches the link and delivered when released;
- ct_controller (``TrackingController`` with its ``StatePredictor``, built from ct_controller's
  own parameter values): accepts each odometry when it arrives; its timer fires at
  ``controller_phase`` + k T (+ a seeded lateness), samples at that instant and publishes the
  command, labelled as the node labels it, ``compute`` later;
- path_publisher (``PathPublisherCore``): a window every ``path_period``, from t = 0;
- DDS: every message takes ``transport`` from publisher to subscriber (so an ideal link costs
  2 transports each way, as the link relay in test/system/test_faults_links.py does).

Events at the same instant run deliveries first, then the plant's tick, the path's, the
controller's, in that order. With zero phase, transport and compute, and ideal links, the loop
is the offline simulator (``sim.closed_loop.simulate``) sample for sample: the odometry of t_k
is answered at t_k and held from t_k. Otherwise every latency is known exactly: the age of the
odometry each sample used is logged, and a run is a function of its arguments and seed only.
"""

from __future__ import annotations

import heapq
import math
import random
from dataclasses import dataclass, field

import numpy as np

from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.topics import command_label
from wmr_controller.laws.parameters import parameters_of_law
from wmr_controller.reference.sampled import SampledTrajectory
from wmr_controller.runtime.controller import Reference, TrackingController
from wmr_controller.runtime.controller_params import build_law, build_predictor, controller_spec
from wmr_controller.runtime.link import LinkCore, LinkSettings
from wmr_controller.runtime.path import ReferencePublisher
from wmr_controller.runtime.path_publisher import PathPublisherCore
from wmr_sim.plant_loop import PlantLoop
from wmr_sim.plant_params import STATE_UNITS, plant_spec

_DELIVERY, _PLANT, _PATH, _CONTROLLER = range(4)  # order of events at the same instant
CONTROLLER = "ct_controller"  # the one source of commands, as it labels them
MAX_VIRTUAL_SAMPLES = 1_000_000


@dataclass(frozen=True)
class LoopTiming:
    """When the nodes act, in seconds (all >= 0)."""

    controller_phase: float = 0.0  # the controller's ticks after the plant's, in [0, T)
    transport: float = 0.0  # publisher to subscriber, every message
    compute: float = 0.0  # controller: its tick to its command's publication
    timer_jitter: float = 0.0  # each tick (plant, controller) late by U(0, timer_jitter)
    path_period: float = 0.5  # path_publisher's window period
    horizon: float = 2.0  # look-ahead of each window

    def __post_init__(self):
        for name in ("controller_phase", "transport", "compute", "timer_jitter"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= 10.0):
                raise ConfigError(f"timing.{name}: must be in [0, 10] s, got {value!r}")
        for name in ("path_period", "horizon"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= 3600.0):
                raise ConfigError(f"timing.{name}: must be in (0, 3600] s, got {value!r}")


@dataclass
class VirtualRun:
    """What the loop did. Times are ns of virtual time."""

    t_ns: np.ndarray  # (n,) the plant's ticks
    state: np.ndarray  # (n, 5) x, y, theta, v, omega of the CG at each tick
    q_d: np.ndarray  # (n, 3) the analytic reference at each tick
    samples: list = field(default_factory=list)  # (t_k, odometry stamp used, fault kind, tau)
    controller: TrackingController | None = None
    odom_link: LinkCore | None = None
    command_link: LinkCore | None = None
    commands_applied: int = 0
    commands_stale: int = 0  # refused by their stamps: late, duplicated or overtaken
    speed: float = 0.0  # the reference's CG speed at each tick, mean [m/s]

    def window(self, start: float, end: float | None = None) -> np.ndarray:
        """Boolean mask of the plant ticks in [start, end) s."""
        t = self.t_ns / NS
        return (t >= start) & (t < (np.inf if end is None else end))

    def position_error(self) -> np.ndarray:
        """|q_d - q| of the CG in the plane at each tick [m] (the true error)."""
        return np.hypot(*(self.q_d[:, :2] - self.state[:, :2]).T)

    def position_rms(self, start: float, end: float | None = None) -> float:
        e = self.position_error()[self.window(start, end)]
        return float(np.sqrt(np.mean(e * e)))

    def position_max(self, start: float, end: float | None = None) -> float:
        return float(self.position_error()[self.window(start, end)].max())

    def odometry_ages(self, start: float, end: float | None = None) -> np.ndarray:
        """Age [s] of the odometry each sample in [start, end) s ran the law on."""
        lo, hi = start * NS, np.inf if end is None else end * NS
        return np.array(
            [(t - s) / NS for t, s, fault, _ in self.samples if fault is None and lo <= t < hi]
        )

    def zero_fraction(self, start: float, end: float | None = None) -> float:
        """Fraction of the controller's samples in [start, end) s at zero torque (watchdog)."""
        lo, hi = start * NS, np.inf if end is None else end * NS
        faults = [f for t, _, f, _ in self.samples if lo <= t < hi]
        return sum(f is not None for f in faults) / max(1, len(faults))


def _robot(robot) -> dict:
    return {f"robot.{k}": float(getattr(robot, k)) for k in robot.__dataclass_fields__}


def controller_values(scenario, **overrides) -> dict:
    """ct_controller's parameter values for the scenario's law and the controller's model
    (as tools/scenario_params writes them), ``overrides`` by parameter name, validated by
    ct_controller's own spec."""
    values = controller_spec().defaults()
    values.update(parameters_of_law(scenario.controller))
    values.update(_robot(scenario.controller_robot))
    values["trigger"] = "timer"
    values.update(overrides)
    return controller_spec().validate(values)


def plant_values(scenario, sample_period: float, command_timeout: float) -> dict:
    """plant_sim's parameter values in realtime for the scenario's robot and start (as
    tools/scenario_params writes them), validated by plant_sim's own spec."""
    state = scenario.start_state(scenario.trajectory())
    values = plant_spec().defaults()
    values.update(_robot(scenario.plant))
    values.update({f"initial_state.{n}": float(getattr(state, n)) for n in STATE_UNITS})
    values.update(
        clock_mode="realtime",
        integration_step=scenario.integration_step,
        sample_period=sample_period,
        command_timeout=command_timeout,
    )
    return plant_spec().validate(values)


class _Clock:
    """Events on integer ns: (time, kind, seq) order."""

    def __init__(self):
        self._heap = []
        self._seq = 0
        self.now = 0

    def at(self, t_ns: int, kind: int, action) -> None:
        heapq.heappush(self._heap, (int(t_ns), kind, self._seq, action))
        self._seq += 1

    def run_until(self, end_ns: int) -> None:
        heap = self._heap
        while heap and heap[0][0] <= end_ns:
            t, _, _, action = heapq.heappop(heap)
            self.now = t
            action()


def run_virtual_loop(
    scenario,
    duration: float,
    odom_link: LinkSettings | None = None,
    command_link: LinkSettings | None = None,
    timing: LoopTiming | None = None,
    seed: int = 0,
    command_timeout: float = 0.5,
    **controller_overrides,
) -> VirtualRun:
    """The scenario's loop through the node cores for ``duration`` s of virtual time (see the
    module docstring). ``controller_overrides``: ct_controller parameters by name, with the
    dots as ``__`` (``prediction__enabled=False``, ``input_timeout=0.2``)."""
    timing = timing or LoopTiming()
    overrides = {k.replace("__", "."): v for k, v in controller_overrides.items()}
    values = controller_values(scenario, **overrides)
    period = values["sample_period"]
    period_ns = int(round(period * NS))
    if not timing.controller_phase < period:
        raise ConfigError(f"timing.controller_phase: must be < T = {period:g} s")
    if not (math.isfinite(duration) and duration > 0.0):
        raise ConfigError(f"duration: must be > 0, got {duration!r}")
    if duration / period > MAX_VIRTUAL_SAMPLES:
        raise ConfigError(f"duration: more than {MAX_VIRTUAL_SAMPLES} samples")
    end_ns = int(round(duration * NS))
    transport = int(round(timing.transport * NS))
    compute = int(round(timing.compute * NS))
    jitter = timing.timer_jitter
    rng = random.Random(seed)  # the ticks' lateness; the links have their own seeds

    trajectory = scenario.trajectory()
    clock = _Clock()
    virtual_ns = lambda: clock.now  # noqa: E731 - the plant's clock and wall clock
    plant = PlantLoop(plant_values(scenario, period, command_timeout), virtual_ns, virtual_ns)
    core = TrackingController(build_law(values), values["input_timeout"], "timer")
    core.set_predictor(build_predictor(values))
    reference = ReferencePublisher(trajectory, 0, period_ns, int(round(timing.horizon * NS)))
    path = PathPublisherCore(reference, int(round(timing.path_period * NS)))
    links = {
        "odom": LinkCore(odom_link or LinkSettings(), seed=2 * seed + 1),
        "command": LinkCore(command_link or LinkSettings(), seed=2 * seed + 2),
    }
    ticks, states, samples = [], [], []

    def late() -> int:
        return int(round(rng.random() * jitter * NS)) if jitter > 0.0 else 0

    # ---- links: offered on arrival, released when due (at once when due on arrival) -----------
    def offer(name, message, deliver):
        link = links[name]
        link.offer(message, clock.now)
        release(name, deliver)

    release_at = {"odom": None, "command": None}  # the one release event each link awaits

    def release(name, deliver, woken=False):
        link = links[name]
        if woken and release_at[name] == clock.now:
            release_at[name] = None
        for message in link.release(clock.now):
            clock.at(clock.now + transport, _DELIVERY, lambda m=message: deliver(m))
        due = link.next_release_ns()
        if due is not None and (release_at[name] is None or due < release_at[name]):
            release_at[name] = due
            clock.at(due, _DELIVERY, lambda: release(name, deliver, True))

    # ---- plant_sim: its timer (robot time starts at t = 0), its odometry, its commands --------
    def plant_tick(k):
        (sample,) = plant.tick() if k else plant.start()  # no duration: no End
        ticks.append(sample.t_ns)
        states.append(sample.state[:5])  # x, y, theta, v, omega
        clock.at(
            clock.now + transport, _DELIVERY, lambda: offer("odom", sample, controller_odometry)
        )
        clock.at((k + 1) * period_ns + late(), _PLANT, lambda: plant_tick(k + 1))

    def plant_command(command):
        plant.command(*command)  # (label, efforts); refusals are counted by the core

    # ---- ct_controller -------------------------------------------------------------------------
    def controller_odometry(sample):
        (x, y, *_), (vx, vy, wz) = sample.state, sample.twist
        core.accept_odometry(sample.t_ns, x, y, sample.orientation, vx, vy, wz, clock.now)

    def controller_tick(k):
        now = clock.now
        result = core.sample(now, period)
        used = core.odometry.stamp_ns if core.odometry is not None else None
        fault = result.fault.kind if result.fault is not None else None
        samples.append((now, used, fault, result.tau_wheels))
        tau = tuple(float(v) for v in result.tau_wheels)
        command = (command_label(CONTROLLER, now, period_ns), tau)  # as the node labels it
        publish = now + compute + transport
        clock.at(publish, _DELIVERY, lambda: offer("command", command, plant_command))
        next_ns = timing_phase_ns + (k + 1) * period_ns + late()
        clock.at(next_ns, _CONTROLLER, lambda: controller_tick(k + 1))

    # ---- path_publisher: its timer ------------------------------------------------------------
    def path_tick(k):
        (window,) = path.window(clock.now)
        grid = window.grid
        traj = SampledTrajectory((grid - grid[0]) / NS, window.q, window.dq, window.d2q)
        reference = Reference(int(grid[0]), traj)  # what the controller reads of the window
        clock.at(clock.now + transport, _DELIVERY, lambda: core.accept_reference(reference))
        next_ns = (k + 1) * int(round(timing.path_period * NS))
        clock.at(next_ns, _PATH, lambda: path_tick(k + 1))

    timing_phase_ns = int(round(timing.controller_phase * NS))
    clock.at(0, _PLANT, lambda: plant_tick(0))
    clock.at(0, _PATH, lambda: path_tick(0))
    clock.at(timing_phase_ns + late(), _CONTROLLER, lambda: controller_tick(0))
    clock.run_until(end_ns)

    t_ns = np.array(ticks, dtype=np.int64)
    q_d, dq_d, _ = trajectory.evaluate(t_ns / NS)
    return VirtualRun(
        t_ns,
        np.array(states),
        q_d,
        samples,
        core,
        links["odom"],
        links["command"],
        plant.sim.accepted,
        sum(plant.sim.stale.values()),
        float(np.mean(np.hypot(dq_d[:, 0], dq_d[:, 1]))),
    )
