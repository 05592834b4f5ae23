"""Tracking error against link delay and loss, with and without the controller's prediction,
printed as JSON: the realtime rig through the nodes (test/link_rig.py: plant, controller and
path publisher in-process, a ``lossy_link`` node each way, the true error from the plant's own
state) and the seeded virtual-time loop (wmr_sim/virtual_loop.py) on the same settings, in the
same run; the prediction's compute time per sample beside the law's.

    python bench/bench_latency.py [--runs 3] [--seeds 5] [--quick]

Each realtime case is two running loops, prediction on (actuation latency = the link's delay)
and off; each row sets both links, then measures over MEASURE s after SETTLE s. The table of
docs/controllers.md is this output (min-max over runs and seeds). Targets (realtime and
virtual): ideal <= 0.5 mm, delay 20 ms <= 1 mm, delay 100 ms <= 3 mm, drop 50 % <= 2 mm,
delay 50 ms with the model 20 % off <= 3 mm.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "test")]
os.environ.setdefault("WMR_TEST_DOMAINS", "201-232")

import rclpy  # noqa: E402
from conftest import fresh_domain_id  # noqa: E402
from link_rig import NEUTRAL, closed_loop, measure, set_link, set_params  # noqa: E402
from link_rig import spin_for as spin  # noqa: E402

from wmr_controller.runtime.link import LinkSettings  # noqa: E402
from wmr_controller.study import latency_rig as rig  # noqa: E402
from wmr_controller.study.latency_rig import COMPUTE, TRANSPORT, circle, figure_eight  # noqa: E402
from wmr_sim.virtual_loop import LoopTiming, run_virtual_loop  # noqa: E402

MIXED = {"delay": 0.02, "jitter": 0.02, "jitter_distribution": "gaussian", "drop_rate": 0.1}
MIXED |= {"duplicate_rate": 0.1, "reorder_rate": 0.1}
ROWS = {  # in the order a loop runs them: those that disturb the loop most come last
    "ideal link": {},
    "drop 20 %": {"drop_rate": 0.2},
    "drop 50 %": {"drop_rate": 0.5},
    "delay 20 ms": {"delay": 0.02},
    "delay 50 ms": {"delay": 0.05},
    "delay 20 ms + gaussian jitter 20 ms, drop/dup/reorder 10 %": MIXED,
    "drop 80 %": {"drop_rate": 0.8},  # the watchdog trips: the robot coasts for a while
    "delay 100 ms": {"delay": 0.1},  # without the prediction backstepping_ct diverges
}
MISMATCH_ROWS = ("ideal link", "delay 50 ms")
# s per segment; s before the first row: the rig's start leaves the robot behind the reference,
# and pd_digital's slow (sideways) mode takes ~4 s per factor e to forget it
SETTLE, MEASURE, START = 1.5, 3.0, 10.0
CASES = {  # case: (scenario, rows, virtual run duration, measured from)
    "pd_digital circle": (circle, tuple(ROWS), 6.0, 3.0),
    "pd_digital circle, model mass/inertia +20 %": (lambda: circle(True), MISMATCH_ROWS, 6.0, 3.0),
    "backstepping_ct figure-eight": (
        figure_eight,
        ("ideal link", "drop 50 %", "delay 20 ms", "delay 50 ms", "drop 80 %", "delay 100 ms"),
        12.0,
        5.0,
    ),
    "backstepping_ct figure-eight, model mass/inertia +20 %": (
        lambda: figure_eight(True),
        MISMATCH_ROWS,
        12.0,
        5.0,
    ),
}


def realtime_case(scenario, rows, mode):
    """One running loop with the prediction ``mode`` (on / off), the rows in turn."""
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=fresh_domain_id())
    try:
        controller = {"prediction.enabled": mode == "on"}
        nodes, obs, executor = closed_loop(context, scenario=scenario, controller=controller)
        ctrl = nodes["ct_controller"]
        links = (nodes["odom_link"], nodes["command_link"])
        spin(executor, START)
        out = {}
        for label in rows:
            settings = ROWS[label]
            for link in links:
                set_link(link, **(NEUTRAL | settings))
            set_params(ctrl, **{"prediction.actuation_latency": settings.get("delay", 0.0)})
            row = measure(nodes, obs, executor, SETTLE, MEASURE)
            keys = ("rms_mm", "max_mm", "zero_torque_samples", "controller_gap_max_ms")
            out[label] = {k: row[k] for k in (*keys, "plant_gap_max_ms")}
            out[label]["load_average"] = os.getloadavg()[0]
        executor.shutdown()
        return out
    finally:
        rclpy.shutdown(context=context)


def virtual_case(scenario, rows, duration, start, seeds):
    out = {}
    for label in rows:
        out[label] = {}
        for mode in ("on", "off"):
            rms, worst, zero = [], [], []
            for seed in range(seeds):
                r = rig.run(scenario, duration, ROWS[label], seed, predict=mode == "on")
                rms.append(1e3 * r.position_rms(start))
                worst.append(1e3 * r.position_max(start))
                zero.append(r.zero_fraction(start))
            out[label][mode] = {"rms_mm": rms, "max_mm": worst, "zero_torque_samples": zero}
    return out


def compute_times(repeats=300):
    """Mean wall time of one controller sample [us] at odometry ages 0-110 ms, prediction on and
    off (the core alone: pd_digital on the circle, as in the rig)."""
    out = {}
    for delay in (0.0, 0.02, 0.05, 0.1):
        for mode in ("on", "off"):
            link = LinkSettings(delay=delay)
            r = run_virtual_loop(
                circle(),
                1.0,
                link,
                link,
                LoopTiming(0.01, TRANSPORT, COMPUTE),
                prediction__enabled=mode == "on",
            )
            core = r.controller  # its inputs as the loop left them: re-sample the last instant
            now = r.samples[-1][0]
            t0 = time.perf_counter()
            for _ in range(repeats):
                core.sample(now, 0.02)
            age = (now - core.odometry.stamp_ns) / 1e6
            out[f"age {age:.0f} ms, prediction {mode}"] = 1e6 * (time.perf_counter() - t0) / repeats
    return out


def spread(values):
    return f"{min(values):.3g}-{max(values):.3g}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="realtime runs of every case")
    parser.add_argument("--seeds", type=int, default=5, help="virtual-loop seeds of every row")
    parser.add_argument("--quick", action="store_true", help="one run, the circle only")
    args = parser.parse_args()
    cases = {k: v for k, v in CASES.items() if not args.quick or k == "pd_digital circle"}
    runs = 1 if args.quick else args.runs
    realtime = {case: [] for case in cases}
    for _ in range(runs):
        for case, (make, rows, _, _) in cases.items():
            modes = {mode: realtime_case(make(), rows, mode) for mode in ("on", "off")}
            realtime[case].append({label: {m: modes[m][label] for m in modes} for label in rows})
    report = {"runs": runs, "seeds": args.seeds, "cases": {}}
    for case, (make, rows, duration, start) in cases.items():
        virtual = virtual_case(make(), rows, duration, start, args.seeds)
        table = {}
        for label in rows:
            table[label] = {}
            for mode in ("off", "on"):
                rt = [run[label][mode] for run in realtime[case]]
                table[label][mode] = {
                    "realtime_rms_mm": [r["rms_mm"] for r in rt],
                    "realtime_max_mm": [r["max_mm"] for r in rt],
                    "realtime_zero_torque": [r["zero_torque_samples"] for r in rt],
                    "realtime_controller_gap_max_ms": [r["controller_gap_max_ms"] for r in rt],
                    "realtime_plant_gap_max_ms": [r["plant_gap_max_ms"] for r in rt],
                    "load_average": [r["load_average"] for r in rt],
                    "virtual_rms_mm": virtual[label][mode]["rms_mm"],
                    "virtual_max_mm": virtual[label][mode]["max_mm"],
                }
        report["cases"][case] = table
    report["sample_compute_us"] = compute_times()
    print(json.dumps(report, indent=1))
    print(
        "\n| case | link | realtime off | realtime on | virtual off | virtual on |", file=sys.stderr
    )
    for case, table in report["cases"].items():
        for label, row in table.items():
            cells = [
                spread(row[m][f"{kind}_rms_mm"])
                for kind in ("realtime", "virtual")
                for m in ("off", "on")
            ]
            print(f"| {case} | {label} | " + " | ".join(cells) + " |", file=sys.stderr)


if __name__ == "__main__":
    main()
