"""The plant's command rules without ROS (wmr_sim/plant.py, ``PlantSimulator``): the latest
valid command is held until ``command_timeout`` after its arrival; a stamped one is refused
when it arrives older than that, or not newer than its source's last one taken."""

import math

import pytest

from wmr_controller.common.constants import NS
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_sim.plant import PlantSimulator

TIMEOUT_NS = NS // 2  # command_timeout 0.5 s
MS = 1_000_000
NOW = 10 * NS  # an arrival instant


def plant() -> PlantSimulator:
    model = DiffDriveModel(robot_from_parameter_file())
    return PlantSimulator(model, RobotState(), 1e-3, TIMEOUT_NS / NS)


@pytest.mark.parametrize(
    ("age_ns", "taken"), [(0, True), (TIMEOUT_NS, True), (TIMEOUT_NS + 1, False)]
)
def test_a_stamped_command_is_taken_up_to_command_timeout_old(age_ns, taken):
    p = plant()
    reason = p.set_command([1.0, 2.0], NOW, "ct_controller", NOW - age_ns)
    assert (reason is None) == taken
    assert p.stale == ({} if taken else {"ct_controller": 1})
    assert p.command_ns == (NOW if taken else None) and p.accepted == int(taken)
    if not taken:
        assert "0.500 s old on arrival (command_timeout 0.5 s)" in reason


def test_an_overtaken_or_duplicated_command_is_refused_per_source():
    p = plant()
    for stamp in (NOW - 300 * MS, NOW - 100 * MS):
        assert p.set_command([1.0, 1.0], NOW, "ct_controller", stamp) is None
    overtaken = p.set_command([2.0, 2.0], NOW, "ct_controller", NOW - 200 * MS)
    duplicate = p.set_command([2.0, 2.0], NOW, "ct_controller", NOW - 100 * MS)
    assert "older than the one it sent for t = 9.900 s" in overtaken
    assert "a duplicate of" in duplicate
    assert p.command == (1.0, 1.0) and p.stale == {"ct_controller": 2}
    # another source keeps its own order: its older stamp is no reordering of ct_controller's
    assert p.set_command([3.0, 3.0], NOW, "teleop", NOW - 250 * MS) is None
    assert p.command == (3.0, 3.0) and p.stale == {"ct_controller": 2}


def test_unstamped_commands_are_taken_and_malformed_ones_counted_apart():
    p = plant()
    for k in range(3):  # no stamp (any publisher, as ros2_control takes them): no order
        assert p.set_command([float(k), 0.0], NOW + k) is None
    assert p.set_command([math.nan, 0.0], NOW, "ct_controller", NOW) is not None
    assert p.refused == 1 and p.stale == {} and p.accepted == 3
    # a malformed command's stamp is not taken: the next one with that stamp is no duplicate
    assert p.set_command([1.0, 0.0], NOW, "ct_controller", NOW) is None


def test_a_refused_command_does_not_extend_the_hold():
    """Zero torque command_timeout after the last command taken, whatever arrives refused
    after it; one taken restarts the hold from its arrival."""
    p = plant()
    p.set_command([1.0, 1.0], NOW, "ct_controller", NOW)
    later = NOW + 400 * MS
    assert p.set_command([2.0, 2.0], later, "ct_controller", NOW) is not None  # duplicate
    assert p.set_command([2.0, 2.0], later, "ct_controller", later - TIMEOUT_NS - 1) is not None
    expiry = NOW + TIMEOUT_NS
    assert p.applied_command(expiry - 1) == p.model.saturate(1.0, 1.0)
    assert p.applied_command(expiry) == (0.0, 0.0)
    assert p.set_command([2.0, 2.0], later, "ct_controller", later - 100 * MS) is None
    assert p.applied_command(later + TIMEOUT_NS - 1) == p.model.saturate(2.0, 2.0)
    assert p.applied_command(later + TIMEOUT_NS) == (0.0, 0.0)
