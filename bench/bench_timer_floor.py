"""The shortest timer period rclpy's EventsExecutor keeps on this machine, printed as JSON,
beside the 20 ms default measured in the same run.

    python bench/bench_timer_floor.py [--seconds S]

``executor``: one node, one timer whose callback publishes a zero wheel command as CDR bytes
(ct_controller's cost of a sample without inputs), spun in run_node's 50 ms slices for S s at
each period: ``kept`` is the ticks run over the ticks asked, ``slice_max_s`` the longest a
50 ms slice took to return (a slice that has not returned after 2 s is ended by completing
its future from another thread: ``returned`` false). ``ct_controller``: the node as a process
at each period, S s from its start-up line, then SIGINT (again with SIGTERM, SIGHUP):
``stop_s`` from the signal to its exit, ``kept`` its samples (metrics file) over those asked
(from the start-up line: an upper bound); a period it refuses: its one line and exit code.
The floor (laws/base.py MIN_SAMPLE_PERIOD) is the shortest period the executor keeps
(kept >= 0.5) with every slice returning on time here, rounded down to a power of ten.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXECUTOR_PERIODS = (1e-6, 1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 0.02)
NODE_PERIODS = (1e-6, 1e-5, 5e-5, 1e-4, 2e-4, 1e-3, 0.02)


def executor_figures(seconds: float, domain: int) -> dict:
    import rclpy  # noqa: PLC0415
    from rclpy.task import Future  # noqa: PLC0415
    from std_msgs.msg import Float64MultiArray  # noqa: PLC0415

    from wmr_controller.nodes.main import STOP_POLL_S, make_executor  # noqa: PLC0415
    from wmr_controller.wire.cdr import command_cdr  # noqa: PLC0415

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    out = {}
    for period in EXECUTOR_PERIODS:
        node = rclpy.create_node("timer_floor", context=context)
        pub = node.create_publisher(Float64MultiArray, "/wheel_effort_controller/commands", 10)
        ticks = [0]

        def tick(pub=pub, ticks=ticks):
            ticks[0] += 1
            pub.publish(command_cdr("timer_floor@0", (0.0, 0.0)))

        timer = node.create_timer(period, tick)
        executor = make_executor("events", context)
        executor.add_node(node)
        done, worst, returned = Future(), 0.0, True
        start = time.monotonic()
        while time.monotonic() - start < seconds and returned:
            rescue = threading.Timer(2.0, lambda f=done: f.done() or f.set_result(None))
            rescue.start()
            t0 = time.monotonic()
            executor.spin_until_future_complete(done, timeout_sec=STOP_POLL_S)
            worst = max(worst, time.monotonic() - t0)
            rescue.cancel()
            returned = not done.done()
        elapsed = time.monotonic() - start
        timer.cancel()
        out[f"{period:g}"] = {
            "asked_hz": round(1 / period),
            "ticks_hz": round(ticks[0] / elapsed),
            "kept": round(ticks[0] * period / elapsed, 3),
            "slice_max_s": round(worst, 3),
            "returned": returned,
        }
        executor.shutdown()
        node.destroy_node()
    rclpy.shutdown(context=context)
    return out


def node_figures(seconds: float, domain: int) -> dict:
    """ct_controller at each period: from its start-up line, ``seconds`` running, then the
    signal; a period it refuses is its one-line refusal and exit code."""
    exe = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller" / "ct_controller"
    out = {}
    for period in NODE_PERIODS:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            with tempfile.TemporaryDirectory() as tmp:
                metrics, log = Path(tmp) / "metrics.json", Path(tmp) / "log"
                args = [str(exe), "--ros-args", "-p", f"sample_period:={period}"]
                args += ["-p", f"metrics_file:={metrics}"]
                env = dict(
                    os.environ, ROS_DOMAIN_ID=str(domain), RCUTILS_LOGGING_BUFFERED_STREAM="0"
                )
                with open(log, "wb") as sink:
                    proc = subprocess.Popen(args, env=env, stdout=sink, stderr=subprocess.STDOUT)
                deadline = time.monotonic() + 60
                while proc.poll() is None and b"trigger timer" not in log.read_bytes():
                    if time.monotonic() > deadline:
                        break
                    time.sleep(0.02)
                if proc.poll() is not None:  # refused
                    text = log.read_text(errors="replace").strip().splitlines()
                    out[f"{period:g}"] = {"exit": proc.returncode, "said": text[-1] if text else ""}
                    break
                time.sleep(seconds)
                t0 = time.monotonic()
                proc.send_signal(sig)
                try:
                    code = proc.wait(timeout=10)
                    stop_s = round(time.monotonic() - t0, 3)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    code, stop_s = proc.wait(), None  # not stopped in 10 s
                done = json.loads(metrics.read_text())["samples"] if metrics.exists() else None
            out[f"{period:g} {signal.Signals(sig).name}"] = {
                "stop_s": stop_s,
                "exit": code,
                "kept": None if done is None else round(done * period / seconds, 3),
            }
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    args = parser.parse_args(argv)
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    figures = {
        "executor": executor_figures(args.seconds, domain),
        "ct_controller": node_figures(args.seconds, domain),
        "cpus": os.cpu_count(),
        "load_1min": os.getloadavg()[0],
    }
    print(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
