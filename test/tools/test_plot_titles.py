"""A closed-loop run's plots are titled with its scenario and its run, not with the name of
the bag's folder ("Tracking errors bag"), from what the recorder kept in the bag."""

import numpy as np
import pytest

pytest.importorskip("rclpy")

from wmr_controller.recording.bag_writer import BagWriter  # noqa: E402
from wmr_controller.tools.bag_report import run_title  # noqa: E402
from wmr_controller.tools.plots import make_figures  # noqa: E402


def test_the_title_names_the_scenario_and_the_run(tmp_path):
    bag = tmp_path / "20250101-120000" / "bag"  # as run_closed_loop lays a run out
    BagWriter(bag, custom_data={"scenario": "paper/pd_digital_case1.yaml"}).close()
    assert run_title(bag) == "pd_digital_case1 (run 20250101-120000)"
    other = tmp_path / "field_test"  # a bag of another recorder: its folder names the run
    BagWriter(other).close()
    assert run_title(other) == "(run field_test)"
    t = np.linspace(0.0, 1.0, 5)
    q = np.zeros((5, 3))
    figures = make_figures(t, q, q, q, run_title(bag))
    titles = [ax.get_title() for _, fig in figures for ax in fig.axes if ax.get_title()]
    assert titles == [
        "Tracking errors pd_digital_case1 (run 20250101-120000)",
        "Desired vs actual pd_digital_case1 (run 20250101-120000)",
        "Path of the CG pd_digital_case1 (run 20250101-120000)",
    ]
