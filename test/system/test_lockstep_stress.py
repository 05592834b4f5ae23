"""Three recorded lockstep runs through the separate processes: every /odom equals the offline
simulation bit for bit, and every run recorded the first run's bytes on every topic (the
reference windows, the commands, the diagnostics too). (bench/
stress_lockstep.py runs ten 60 s runs of it under a CPU hog on every core.)"""

import pytest

pytest.importorskip("rclpy")

import lockstep_check  # noqa: E402
from conftest import fresh_domain_id  # noqa: E402

DURATION = 10.0


@pytest.mark.timeout(400)
def test_three_lockstep_runs_are_the_offline_simulation_byte_for_byte(tmp_path):
    scenario = lockstep_check.REPO / "config" / "controllers" / "figure_eight_backstepping_ct.yaml"
    expected = lockstep_check.expected_odometry(scenario, DURATION)
    assert len(expected) == lockstep_check.samples(DURATION)
    runs = []
    for k in range(3):
        proc = lockstep_check.run_lockstep(
            scenario, DURATION, tmp_path / f"run{k}", fresh_domain_id()
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr
        runs.append(lockstep_check.recorded_topics(tmp_path / f"run{k}" / "bag"))
        odom = runs[-1]["/odom"]
        assert lockstep_check.compare(expected, lockstep_check.decoded(odom)) is None
        assert lockstep_check.compare_runs(runs[0], runs[-1]) is None
