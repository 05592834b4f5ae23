"""Core speed figures, printed as JSON. Not a test: compare the numbers side by side.

    python bench/bench_core.py [--quick]

- law evaluation time per call (PD, PID CT), and the same law written with the matrices of
  eq. 1 and a linear solve (the straightforward numpy way) as baseline;
- plant RK4 steps/s;
- a 20 s closed loop at 1 ms steps with the continuous law at every step, and the same
  scenario the way a user otherwise would write it: scipy solve_ivp restarted at each step;
- the batched plant in robot-steps/s.
Targets (2-core machine): law <= 20 us, the 20 s run <= 1 s, batched >= 5e6 robot-steps/s.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "test", "model"))

from rk4_reference import BatchPlant, rk4_step  # noqa: E402

from wmr_controller.laws.base import Gains  # noqa: E402
from wmr_controller.laws.paper import PdComputedTorque, PidComputedTorque  # noqa: E402
from wmr_controller.model.dynamics import DiffDriveModel, batch_model  # noqa: E402
from wmr_controller.model.integrator import RobotState, rk4_step_scalar  # noqa: E402
from wmr_controller.model.robot_file import robot_from_parameter_file  # noqa: E402
from wmr_controller.reference.flat import FigureEight  # noqa: E402
from wmr_controller.sim.closed_loop import simulate  # noqa: E402

PARAMS = robot_from_parameter_file()
MODEL = DiffDriveModel(PARAMS)
GAINS = Gains.create(kp=4.0, kv=4.0, ki=1.0)


def best_of(fn, repeats=5):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def matrix_law(q, dq, q_d, dq_d, d2q_d):
    """Baseline: eq. 5 with M, N, S, B as numpy matrices and a solve for the wheels."""
    q, dq = np.asarray(q), np.asarray(dq)
    e, de = np.asarray(q_d) - q, np.asarray(dq_d) - dq
    u = np.asarray(d2q_d) + 4.0 * de + 4.0 * e
    tau3 = MODEL.mass_matrix(q) @ u + MODEL.nonlinear_terms(q, dq)
    S, B = MODEL.admissible_basis(q), MODEL.input_matrix(q)
    return np.clip(np.linalg.solve(S.T @ B, S.T @ tau3), -60.0, 60.0)


def bench_laws(n):
    q, dq, r = (0.1, 0.2, 0.3), (0.3, 0.1, 0.2), (0.15, 0.1, 0.25)
    out = {}
    for name, law in (
        ("pd_ct", PdComputedTorque(MODEL, GAINS)),
        ("pid_ct", PidComputedTorque(MODEL, GAINS)),
    ):
        t = best_of(lambda law=law: [law.compute(q, dq, r, dq, r, 0.001) for _ in range(n)])
        out[f"{name}_us_per_call"] = 1e6 * t / n
    t = best_of(lambda: [matrix_law(q, dq, r, dq, r) for _ in range(n // 10)])
    out["baseline_matrix_law_us_per_call"] = 1e6 * t / (n // 10)
    return out


def bench_rk4(n):
    """The plant's unrolled scalar RK4, and the generic (float/array) one it is tested against."""
    s = (0.0, 0.0, 0.1, 0.5, 0.2, 0.0, 0.0)
    out = {}
    for name, step in (("rk4_steps_per_s", rk4_step_scalar), ("rk4_generic_steps_per_s", rk4_step)):

        def run(step=step):
            x = s
            for _ in range(n):
                x = step(MODEL, x, 10.0, 12.0, 0.001)

        out[name] = n / best_of(run)
    return out


def closed_loop_20s():
    traj = FigureEight(size=2.0, peak_speed=0.5, cg_offset=PARAMS.cg_offset)
    q, dq, _ = traj.evaluate(0.0)
    v, w = MODEL.twist_from_velocity(q[2], dq)
    start = RobotState(q[0] + 0.05, q[1] - 0.05, q[2], v, w)
    law = PdComputedTorque(MODEL, GAINS)
    t = best_of(lambda: simulate(MODEL, law, traj, 20.0, 0.001, start), repeats=3)
    res = simulate(MODEL, law, traj, 20.0, 0.001, start)
    return t, res, traj, start


def scipy_baseline(traj, start, duration, step):
    """The way a user otherwise writes it: solve_ivp restarted at each step, law in between."""
    from scipy.integrate import solve_ivp  # noqa: PLC0415

    law = PdComputedTorque(MODEL, GAINS)
    y = np.array([start.x, start.y, start.theta, start.v, start.omega])
    n = round(duration / step)
    out = [y]
    for k in range(n):
        t0 = k * step
        q_d, dq_d, d2q_d = (a.tolist() for a in traj.evaluate(t0))
        dq = MODEL.velocity_from_twist(y[2], y[3], y[4])
        tau = law.compute(tuple(y[:3]), dq, q_d, dq_d, d2q_d, step).tau_wheels

        def f(_t, s, tau=tau):
            c, sn = math.cos(s[2]), math.sin(s[2])
            dv, dw = MODEL.reduced_acceleration(s[3], s[4], tau[0], tau[1])
            return [s[3] * c - MODEL.d * s[4] * sn, s[3] * sn + MODEL.d * s[4] * c, s[4], dv, dw]

        y = solve_ivp(f, (t0, t0 + step), y, rtol=1e-9, atol=1e-12).y[:, -1]
        out.append(y)
    return np.array(out)


def bench_batch(n_robots, steps):
    model = batch_model([PARAMS] * n_robots)
    states = np.tile([0.0, 0.0, 0.1, 0.5, 0.2, 0.0, 0.0], (n_robots, 1))
    plant = BatchPlant(model, states, 0.001)
    tl, tr = np.full(n_robots, 10.0), np.full(n_robots, 12.0)

    def run():
        for _ in range(steps):
            plant.step(tl, tr)

    return {
        "batch_robots": n_robots,
        "batch_robot_steps_per_s": n_robots * steps / best_of(run, repeats=3),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller counts (CI smoke run)")
    args = parser.parse_args(argv)
    quick = args.quick
    result = {"machine_cpus": os.cpu_count()}
    result.update(bench_laws(2000 if quick else 20000))
    result.update(bench_rk4(2000 if quick else 20000))
    t_run, res, traj, start = closed_loop_20s()
    result["closed_loop_20s_at_1ms_s"] = t_run
    scipy_duration = 1.0 if quick else 20.0
    t0 = time.perf_counter()
    ref = scipy_baseline(traj, start, scipy_duration, 0.001)
    t_scipy = time.perf_counter() - t0
    result["scipy_solve_ivp_20s_s"] = t_scipy * 20.0 / scipy_duration
    result["speedup_vs_scipy"] = result["scipy_solve_ivp_20s_s"] / t_run
    n = len(ref)
    result["max_state_difference_vs_scipy_m"] = float(np.max(np.abs(ref[:, :2] - res.q[:n, :2])))
    result.update(bench_batch(20000 if not quick else 2000, 50 if not quick else 10))
    result["targets"] = {
        "law_us_per_call": 20.0,
        "closed_loop_20s_s": 1.0,
        "batch_robot_steps_per_s": 5e6,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
