"""Plan reference speed, printed as JSON. Not a test.

    python bench/bench_plan.py [--quick]

Time to turn a plan into a reference (PlanReference.plan: validation, geometry, timing and
the torque check) for a dense noisy polyline of 1 000, 10 000 and 100 000 poses (1 cm apart),
and, as the baseline in the same run, the WaypointTrajectory path_publisher used to build
from /plan on the same poses where it can run (it refuses near-reversals in noise and takes
~1 s for 10 000 points; measured up to 10 000). Target: 100 000 poses well under 1 s.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from wmr_controller.common.errors import ConfigError  # noqa: E402
from wmr_controller.model.dynamics import DiffDriveModel  # noqa: E402
from wmr_controller.model.robot_file import robot_from_parameter_file  # noqa: E402
from wmr_controller.reference.paper import Hold  # noqa: E402
from wmr_controller.reference.planned import PlanReference  # noqa: E402
from wmr_controller.reference.waypoint_trajectory import WaypointTrajectory  # noqa: E402

MODEL = DiffDriveModel(robot_from_parameter_file())


def dense_plan(n, seed=1, noise=0.001):
    """n poses 1 cm apart on a gently winding route, Gaussian noise (m)."""
    s = np.arange(n) * 0.01
    x = s
    y = 2.0 * np.sin(s / 7.0)
    rng = np.random.default_rng(seed)
    xy = np.column_stack([x, y]) + rng.normal(0.0, noise, (n, 2))
    xy[0] = [0.0, 0.0]
    return np.column_stack([xy, np.zeros(n)])


def best(f, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one repeat, skip 100 000")
    args = ap.parse_args(argv)
    repeat = 1 if args.quick else 3
    sizes = (1_000, 10_000) if args.quick else (1_000, 10_000, 100_000)
    out = {"unit": f"s (best of {repeat})", "plan_reference": {}, "waypoint_trajectory": {}}
    for n in sizes:
        poses = dense_plan(n)

        def build(poses=poses):
            ref = PlanReference(MODEL)
            ref.set_reference(Hold([MODEL.d, 0.0, 0.0]), 0.0)
            result = ref.plan(poses, 0.0)
            assert result.status == "accepted", result.reason
            return result

        out["plan_reference"][str(n)] = round(best(build, repeat), 4)
        if n <= 10_000:
            try:
                t = best(lambda p=poses: WaypointTrajectory(p[:, :2], 0.5, 0.5, MODEL.d), 1)
                out["waypoint_trajectory"][str(n)] = round(t, 4)
            except ConfigError as exc:
                out["waypoint_trajectory"][str(n)] = f"refused: {exc}"
        else:
            out["waypoint_trajectory"][str(n)] = "not run (about 10 s and more)"
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
