"""Metric tables carry units and say what they are; plots have no overlapping tick labels."""

import numpy as np
import pytest

from wmr_controller.common.constants import AXES
from wmr_controller.sim.closed_loop import run_scenario
from wmr_controller.sim.metrics import tracking_metrics
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.tools import plots
from wmr_controller.tools.report import metrics_table


def test_metrics_table_has_units_per_axis_and_its_title():
    t = np.linspace(0.0, 2.0, 101)
    error = np.column_stack([0.01 * np.sin(t), -0.02 * t, 0.003 * np.cos(t)])
    metrics = tracking_metrics(t, error)
    lines = metrics_table(metrics, "what these are:").splitlines()
    assert lines[0] == "what these are:"
    assert lines[1].split() == ["axis", "max|e|", "rms", "min", "max", "unit", "ise", "unit"]
    for axis, line, unit in zip(AXES, lines[2:], ("m", "m", "rad"), strict=True):
        cells = line.split()
        assert cells[0] == axis and cells[5] == unit and cells[7:] == [f"{unit}^2", "s"]
        m = metrics[axis]
        assert [float(c) for c in cells[1:5]] == pytest.approx(
            [m["max_abs"], m["rms"], m["min"], m["max"]], rel=1e-3
        )
        assert float(cells[6]) == pytest.approx(m["ise"], rel=1e-3)


def synthetic(scale, offset=0.0, n=400):
    t = np.linspace(0.0, 10.0, n)
    q_d = np.column_stack([offset + scale * np.sin(t), offset + scale * np.cos(t), np.sin(t)])
    q = q_d + scale * 0.1 * np.column_stack([np.cos(3 * t), np.sin(2 * t), 0.1 * np.sin(t)])
    return t, q, q_d, q_d - q


CASES = {
    "case1 (1 cm)": "pd_digital_case1",
    "figure eight (2 m)": "figure_eight_pd_digital",
}


@pytest.mark.parametrize("data", ["case1 (1 cm)", "figure eight (2 m)", 1e-5, 1e3, "offset"])
def test_no_tick_labels_overlap_at_the_default_size(data):
    if isinstance(data, str) and data in CASES:
        r = run_scenario(load_scenario(CASES[data]), 4.0)
        args = (r.t, r.q, r.q_d, r.error)
    elif data == "offset":
        args = synthetic(0.002, offset=1234.5)
    else:
        args = synthetic(data)
    for name, fig in plots.make_figures(*args, "a title"):
        assert plots.overlapping_ticks(fig) == [], name
        plots._pyplot().close(fig)


def test_the_overlap_check_sees_the_crowded_axis_it_fixes(monkeypatch):
    """Without thinning, the 1 cm circle's x axis labels touch (issue 13): the check is real."""
    monkeypatch.setattr(plots, "thin_ticks", lambda fig, max_rounds=8: None)
    r = run_scenario(load_scenario("pd_digital_case1"), 10.0)
    figures = dict(plots.make_figures(r.t, r.q, r.q_d, r.error, "pd_digital_case1"))
    assert any(o.startswith("x [m]") for o in plots.overlapping_ticks(figures["xy_path.png"]))
    for fig in figures.values():
        plots._pyplot().close(fig)


def _run_in_a_fresh_process(code: str):
    """Plots forked from this pytest process would inherit its threads' state: the forked
    rendering is tried where it runs, in a process of its own (no rclpy, one thread)."""
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
def test_plots_rendered_in_forked_processes_equal_those_rendered_in_one(tmp_path):
    out = _run_in_a_fresh_process(f"""
import os
import numpy as np
from wmr_controller.tools import plots
t = np.linspace(0.0, 10.0, 300)
q_d = np.column_stack([np.sin(t), np.cos(t), np.sin(t)])
q = q_d + 0.01 * np.column_stack([np.cos(3 * t), np.sin(2 * t), np.sin(t)])
for k in (1, 2, 3):
    plots.write_plots(t, q, q_d, q_d - q, {str(tmp_path)!r} + f"/p{{k}}", "x", processes=k)
parent = os.getpid()
build = plots.FIGURES["desired_vs_actual.png"]
def failing_in_a_copy(*args):
    if os.getpid() != parent:
        open({str(tmp_path)!r} + "/a_copy_ran", "w").close()
        raise RuntimeError("a copy failed")
    return build(*args)
plots.FIGURES["desired_vs_actual.png"] = failing_in_a_copy
plots.write_plots(t, q, q_d, q_d - q, {str(tmp_path)!r} + "/failed", "x", processes=2)
print("ok")
""")
    assert out.strip() == "ok"
    assert (tmp_path / "a_copy_ran").exists()  # the share went to a forked copy
    for name in plots.FIGURES:
        one = (tmp_path / "p1" / name).read_bytes()
        assert (tmp_path / "p2" / name).read_bytes() == one, name
        assert (tmp_path / "p3" / name).read_bytes() == one, name
        assert (tmp_path / "failed" / name).read_bytes() == one, name  # written again here
