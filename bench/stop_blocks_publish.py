"""Does a stopped (SIGSTOP) participant hold up the others? Three processes on one machine:
``c`` publishes to the ``sink`` as fast as it can, ``b`` publishes to the sink every 5 ms;
``c`` is stopped N times for ``--hold`` s. Per transport (Fast DDS's default, shared memory
on one machine, and UDP alone), how many stops held up b's publish to the sink over 0.5 s,
and what the sink went without. docs/reliability.md: "A stopped process can hold up
another's publish".

    python bench/stop_blocks_publish.py --stops 30 --domain 220
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import time

SLOW_S = 0.05  # a publish that took longer is reported by b
GAP_S = 0.1  # a silence of b longer than this is reported by the sink
BLOCKED_S = 0.5  # what counts as held up
TRANSPORTS = {"shared_memory": None, "udp": "UDPv4"}  # FASTDDS_BUILTIN_TRANSPORTS


def role(name: str) -> None:
    """One process of the experiment; prints ``event <start monotonic s> <duration s>``."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    rclpy.init()
    signal.signal(signal.SIGTERM, lambda *_: os._exit(0))  # the driver's end: nothing to tidy
    node = rclpy.create_node(f"stop_blocks_publish_{name}")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    msg = Float64()
    if name == "sink":
        last = [None]

        def from_b(_):
            now = time.monotonic()
            if last[0] is not None and now - last[0] > GAP_S:
                print(f"gap {last[0]:.6f} {now - last[0]:.6f}", flush=True)
            elif last[0] is None:
                print("ready", flush=True)
            last[0] = now

        node.create_subscription(Float64, "/stop_blocks_publish/b", from_b, qos)
        node.create_subscription(Float64, "/stop_blocks_publish/c", lambda _: None, qos)
        while True:  # in slices: the SIGTERM handler runs between them
            rclpy.spin_once(node, timeout_sec=0.1)
    publisher = node.create_publisher(Float64, f"/stop_blocks_publish/{name}", qos)
    while True:
        start = time.monotonic()
        publisher.publish(msg)
        took = time.monotonic() - start
        if name == "b":
            if took > SLOW_S:
                print(f"slow {start:.6f} {took:.6f}", flush=True)
            time.sleep(0.005)


def events(text: str, kind: str) -> list[tuple[float, float]]:
    return [
        (float(f[1]), float(f[2]))
        for f in (line.split() for line in text.splitlines())
        if len(f) == 3 and f[0] == kind
    ]


def finish(process: subprocess.Popen) -> str:
    """What a terminated role printed (killed if it has not ended within 5 s)."""
    try:
        return process.communicate(timeout=5)[0]
    except subprocess.TimeoutExpired:
        process.kill()
        return process.communicate()[0]


def trial(transport: str | None, stops: int, hold: float, domain: int, seed: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    env.pop("FASTDDS_BUILTIN_TRANSPORTS", None)
    if transport:
        env["FASTDDS_BUILTIN_TRANSPORTS"] = transport
    procs = {
        name: subprocess.Popen(
            [sys.executable, __file__, "--role", name], env=env, stdout=subprocess.PIPE, text=True
        )
        for name in ("sink", "b", "c")
    }
    try:
        if procs["sink"].stdout.readline().strip() != "ready":
            raise SystemExit("stop_blocks_publish: the sink never heard from b")
        time.sleep(1.0)  # c matched too, in its stride
        rng, windows = random.Random(seed), []
        for _ in range(stops):
            time.sleep(rng.uniform(0.1, 0.9))
            stopped = time.monotonic()
            procs["c"].send_signal(signal.SIGSTOP)
            time.sleep(hold)
            procs["c"].send_signal(signal.SIGCONT)
            windows.append((stopped, time.monotonic()))
        time.sleep(0.5)
    finally:
        for p in procs.values():
            p.send_signal(signal.SIGCONT)
            p.terminate()
        outputs = {name: finish(p) for name, p in procs.items()}

    def overlaps(start, took, a, b):  # the event [start, start + took] meets [a, b]
        return start <= b and start + took >= a

    slow = [e for e in events(outputs["b"], "slow") if e[1] > BLOCKED_S]
    gaps = [e for e in events(outputs["sink"], "gap") if e[1] > BLOCKED_S]
    return {
        "stops": stops,
        "stops_that_held_up_b": sum(any(overlaps(*e, a, b) for e in slow) for a, b in windows),
        "b_publishes_over_0.5_s": [round(d, 3) for _, d in slow],
        "their_start_after_the_stop_s": [
            round(start - min((a for a, _ in windows), key=lambda a: abs(start - a)), 3)
            for start, _ in slow
        ],
        "of_them_outside_any_stop": sum(not any(overlaps(*e, *w) for w in windows) for e in slow),
        "sink_silences_over_0.5_s": [round(d, 3) for _, d in gaps],
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stops", type=int, default=30, help="SIGSTOPs of c per transport")
    parser.add_argument("--hold", type=float, default=1.5, help="s each stop lasts")
    parser.add_argument("--domain", type=int, default=220, help="ROS_DOMAIN_ID (keep it free)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--role", choices=("sink", "b", "c"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role:
        role(args.role)
        return 0
    report = {"command": " ".join(["python bench/stop_blocks_publish.py", *(argv or sys.argv[1:])])}
    report["load_average_start"] = os.getloadavg()[0]
    for name, transport in TRANSPORTS.items():
        report[name] = trial(transport, args.stops, args.hold, args.domain, args.seed)
        print(name, json.dumps(report[name]), file=sys.stderr)
    report["load_average_end"] = os.getloadavg()[0]
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
