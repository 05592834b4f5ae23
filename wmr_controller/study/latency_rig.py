"""The latency rig in virtual time (docs/reliability.md, docs/controllers.md): the circle
(radius 1 m, 0.3 m/s, ``pd_digital`` kp 9 kv 6, T = 20 ms) and the figure-eight, with the
controller's model optionally 20 % off, run through wmr_sim/virtual_loop.py with the realtime
rig's timeouts and a seeded controller phase. Used by study/latency_figures.py,
bench/bench_latency.py and test/plant/test_virtual_loop.py."""

from __future__ import annotations

import numpy as np

from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.laws.parameters import axis_gains
from wmr_controller.runtime.link import LinkSettings
from wmr_controller.sim.scenario import load_scenario, parse_scenario
from wmr_sim.virtual_loop import LoopTiming, run_virtual_loop

T = 0.02  # sample period [s]
TRANSPORT, COMPUTE, JITTER = 0.0005, 0.0005, 0.001  # s: DDS hop, controller compute, tick lateness
SPEED, RADIUS = 0.3, 1.0  # the circle [m/s, m]
CIRCLE = {
    "trajectory": {"type": "circle", "radius": RADIUS, "speed": SPEED},
    "controller": {"type": "pd_digital", "gains": axis_gains(kp=9.0, kv=6.0), "sample_period": T},
    "duration": 60.0,
}
MISMATCH = {"robot": {"scale": {"mass": 1.2, "inertia_z": 1.2}}}  # the controller's model
TIMEOUT = 0.2  # input_timeout and command_timeout [s], as the realtime rig


def circle(mismatch: bool = False):
    spec = dict(CIRCLE)
    if mismatch:
        spec["controller"] = {**CIRCLE["controller"], **MISMATCH}
    return parse_scenario(spec)


def figure_eight(mismatch: bool = False):
    suffix = "_mismatch" if mismatch else ""
    return load_scenario(CONFIG_DIR / "controllers" / f"figure_eight_backstepping_ct{suffix}.yaml")


def phase(seed: int) -> float:
    """The controller's timer phase of a run: a seeded draw in [0, T)."""
    return float(np.random.default_rng(1000 + seed).uniform(0.0, T))


def run(scenario, duration, link=None, seed=0, predict=True, latency=None, jitter=JITTER):
    """Both links with the settings ``link`` (a mapping); the actuation latency by default the
    one the loop has: the link's delay, two transports and the compute time."""
    link = LinkSettings(**(link or {}))
    if latency is None:
        latency = link.delay + 2 * TRANSPORT + COMPUTE
    return run_virtual_loop(
        scenario,
        duration,
        link,
        link,
        LoopTiming(phase(seed), TRANSPORT, COMPUTE, jitter),
        seed,
        TIMEOUT,
        input_timeout=TIMEOUT,
        prediction__enabled=predict,
        prediction__actuation_latency=latency if predict else 0.0,
    )
