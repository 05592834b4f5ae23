"""run_report's verdict: the node that ended the run, its reason and the robot time, and the
nodes the script found stopped (SIGSTOP) as the run ended, from the exit-code items."""

import json

from wmr_controller.runtime.tick_stats import COMMAND_AGE_LOG, ROUND_TRIP_LOG, LatencyStats
from wmr_controller.tools.run_report import (
    bag_holds_every_error,
    controller_metrics,
    parse_codes,
    plant_latency,
    verdict,
)

PLANT_ERROR = (
    "[ERROR] [1.0] [plant_sim]: lockstep: no answer from path_publisher for 3.0 s at t = 2.200 s"
)


def run_folder(tmp_path, logs: dict[str, str]):
    (tmp_path / "logs").mkdir()
    for name, text in logs.items():
        (tmp_path / "logs" / f"{name}.log").write_text(text + "\n")
    return tmp_path


def test_exit_code_items_keep_their_order_and_say_who_was_stopped():
    codes, stopped = parse_codes(
        ["plant_sim=3", "recorder=143:stopped", "ct_controller=0", "path_publisher=x"]
    )
    assert list(codes.items()) == [
        ("plant_sim", 3),
        ("recorder", 143),
        ("ct_controller", 0),
        ("path_publisher", 1),
    ]
    assert stopped == ["recorder"]


def test_the_verdict_names_a_stopped_node_beside_the_one_the_plant_waited_for(tmp_path):
    run = run_folder(tmp_path, {"plant_sim": PLANT_ERROR, "recorder": "[INFO] recording"})
    codes, stopped = parse_codes(["plant_sim=3", "recorder=143:stopped", "path_publisher=0"])
    rc, lines = verdict(run, "failed", codes, stopped)
    assert rc == 1
    assert lines[0] == (
        "run_closed_loop: plant_sim exited with 3: lockstep: no answer from path_publisher "
        "for 3.0 s at t = 2.200 s (recorder was stopped: SIGSTOP or a debugger)"
    )
    # the tails of the one named by the plant and of the stopped one follow
    tails = [line.split()[0] for line in lines[1:] if not line.startswith("    ")]
    assert tails == ["path_publisher", "recorder"]


def test_no_stopped_node_no_note(tmp_path):
    run = run_folder(tmp_path, {"plant_sim": PLANT_ERROR})
    codes, stopped = parse_codes(["plant_sim=3", "recorder=143", "path_publisher=0"])
    rc, lines = verdict(run, "failed", codes, stopped)
    assert rc == 1 and lines[0].endswith("at t = 2.200 s") and "stopped" not in lines[0]


def test_the_report_shows_the_plants_latency_lines_from_its_log(tmp_path):
    stats = LatencyStats()
    stats.add(0, 250_000)
    said = f"[INFO] [2.0] [plant_sim]: {ROUND_TRIP_LOG} {stats.text()}"
    run = run_folder(tmp_path, {"plant_sim": "[INFO] [1.0] [plant_sim]: finished\n" + said})
    assert plant_latency(run) == [
        "plant_sim: lockstep: /odom to the command answering it p50 250 us, p99 250 us, "
        "max 250 us over 1 samples"
    ]
    # a realtime run's plant logs its commands' age instead
    age = f"[INFO] [2.0] [plant_sim]: {COMMAND_AGE_LOG} {stats.text()}"
    (tmp_path / "rt").mkdir()
    realtime = run_folder(tmp_path / "rt", {"plant_sim": "[INFO] finished\n" + age})
    assert plant_latency(realtime) == [
        "plant_sim: realtime: a command's stamp to its taking p50 250 us, p99 250 us, "
        "max 250 us over 1 samples"
    ]
    # a plant that died first (or a fast run's) logs none: no line
    (tmp_path / "none").mkdir()
    assert plant_latency(run_folder(tmp_path / "none", {"plant_sim": "[INFO] finished"})) == []
    assert plant_latency(tmp_path / "nothing") == []


def test_a_bag_short_of_the_controllers_errors_is_said(tmp_path):
    """Each sample that ran the law publishes one /tracking_error: the bag's table counts the
    controller's samples less its zero-torque ones, or messages were lost on the way."""
    (tmp_path / "report").mkdir()
    controller = {"samples": 201, "zero_torque_samples": 3}
    (tmp_path / "controller_metrics.json").write_text(json.dumps(controller))
    for held, said in ((198, False), (105, True)):
        (tmp_path / "report" / "metrics.json").write_text(json.dumps({"samples": held}))
        lines = bag_holds_every_error(tmp_path)
        assert bool(lines) == said
    assert lines == [
        "run_closed_loop: the bag holds the tracking errors of 105 of the controller's 198 "
        "samples that ran the law: /tracking_error messages missing from the bag"
    ]
    (tmp_path / "controller_metrics.json").unlink()  # no controller table: nothing to compare
    assert bag_holds_every_error(tmp_path) == []


def test_zero_torque_samples_say_why_from_the_controllers_log(tmp_path):
    """A realtime run's controller gives zero torque until its first odometry and reference
    (the watchdog); the report names those causes, each once, as the controller logged them."""
    log = "\n".join(
        [
            "[INFO] [1.0] [ct_controller]: pd_digital every 20 ms",
            "[WARN] [1.1] [ct_controller]: zero torque: no odometry received yet [input: 1 so far]",
            "[WARN] [1.2] [ct_controller]: zero torque: no odometry received yet [input: 9 so far]",
            "[WARN] [1.3] [ct_controller]: waiting: no reference received yet [input: 12 so far]",
        ]
    )
    run = run_folder(tmp_path, {"ct_controller": log})
    metrics = {"samples": 279, "zero_torque_samples": 29, "metrics": {}}
    (run / "controller_metrics.json").write_text(json.dumps(metrics))
    assert controller_metrics(run)[0] == (
        "controller: 279 samples, 29 with zero torque (why, from its log: no odometry received "
        "yet; no reference received yet)"
    )
    metrics["zero_torque_samples"] = 0  # none: nothing to explain
    (run / "controller_metrics.json").write_text(json.dumps(metrics))
    assert controller_metrics(run)[0] == "controller: 279 samples, 0 with zero torque"
