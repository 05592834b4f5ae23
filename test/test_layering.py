"""Package-wide rules: the floors of the README's layout table import one way, every module
has a floor, nothing the controller needs on a robot imports the simulator, and everything
below the node shells runs without ROS.
"""

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def readme_floors() -> list[tuple[int, str]]:
    """(floor, module prefix) of each row of the README's layout table."""
    rows = re.findall(r"^\| (\d+) \| `([\w/]+)/` \|", (REPO / "README.md").read_text(), re.M)
    assert rows, "README.md: no layout table (| floor | folder | ...)"
    return [(int(floor), folder.replace("/", ".")) for floor, folder in rows]


LAYERS = [(floor, [prefix]) for floor, prefix in readme_floors()]
NODES_FLOOR = dict((p, f) for f, p in readme_floors())["wmr_controller.nodes"]
# Modules that speak ROS: the node shells, and tools that decode messages or run a node.
ROS_MODULES = ("wmr_controller.nodes.", "wmr_sim.plant_node")
ROS_TOOLS = {
    "wmr_controller.tools.bag_report": "decodes the bag's messages with rclpy.serialization",
    "wmr_controller.tools.replay_check": "replays a bag into a ct_controller node",
}
ROS_PACKAGES = ("rclpy", "rcl_interfaces", "builtin_interfaces", "rosgraph_msgs", "std_msgs")
ROS_PACKAGES += ("nav_msgs", "sensor_msgs", "geometry_msgs", "trajectory_msgs")
ROS_PACKAGES += ("nav2_msgs", "lifecycle_msgs", "action_msgs")


def modules() -> list[str]:
    out = []
    for root in ("wmr_controller", "wmr_sim"):
        for path in sorted((REPO / root).rglob("*.py")):
            parts = path.relative_to(REPO).with_suffix("").parts
            out.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return out


def rank(module: str) -> int | None:
    best = None
    for r, prefixes in LAYERS:
        for prefix in prefixes:
            if module == prefix or module.startswith(prefix + "."):
                if best is None or len(prefix) > best[1]:
                    best = (r, len(prefix))
    return None if best is None else best[0]


def imports_of(module: str) -> set[str]:
    path = REPO / (module.replace(".", "/") + ".py")
    if not path.exists():
        path = REPO / module.replace(".", "/") / "__init__.py"
    tree = ast.parse(path.read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return {m for m in found if m.split(".")[0] in ("wmr_controller", "wmr_sim")}


def test_the_controller_does_not_import_the_simulator():
    """Only the tools and the study (above wmr_sim) may use the simulator."""
    users = sorted(
        m
        for m in modules()
        if m.startswith("wmr_controller")
        and not m.startswith(("wmr_controller.tools", "wmr_controller.study"))
        and any(i.split(".")[0] == "wmr_sim" for i in imports_of(m))
    )
    assert users == []


def test_every_module_has_a_layer():
    assert [
        m for m in modules() if rank(m) is None and m not in ("wmr_controller", "wmr_sim")
    ] == []


@pytest.mark.parametrize("module", modules())
def test_imports_flow_one_way(module):
    own = rank(module)
    if own is None:
        return
    upward = sorted(m for m in imports_of(module) if (rank(m) or 0) > own)
    assert not upward, f"{module} (layer {own}) imports from a higher layer: {upward}"


def test_everything_below_the_node_shells_imports_without_ros():
    pure = [
        m
        for m in modules()
        if not m.startswith(ROS_MODULES) and m != "wmr_sim.plant_node" and m not in ROS_TOOLS
    ]
    below_nodes = [m for m in modules() if (rank(m) or 0) < NODES_FLOOR]
    assert set(below_nodes) <= set(pure)  # the README's promise: all of them, at least
    script = f"""
import importlib, importlib.abc, sys
BLOCKED = {ROS_PACKAGES!r}
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"{{name}} is blocked: this module must not need ROS")
sys.meta_path.insert(0, Block())
failed = []
for name in {pure!r}:
    try:
        importlib.import_module(name)
    except ImportError as exc:
        failed.append(f"{{name}}: {{exc}}")
print("\\n".join(failed))
sys.exit(1 if failed else 0)
"""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert len(pure) > 40


# What each start-up path must not import (a process start is mostly imports: issue 15)
STARTUP_EXCLUDES = {
    "wmr_controller.tools.scenario_params": ("rclpy", "foxglove", "mcap", "matplotlib"),
    "wmr_controller.nodes.controller_node": ("foxglove", "mcap", "matplotlib"),
    "wmr_controller.nodes.path_publisher_node": ("foxglove", "mcap", "matplotlib"),
    "wmr_sim.plant_node": ("foxglove", "mcap", "matplotlib"),
    "wmr_controller.nodes.recorder_node": ("foxglove", "matplotlib"),
}


@pytest.mark.parametrize("module", sorted(STARTUP_EXCLUDES))
def test_start_up_paths_import_no_more_than_they_use(module):
    script = (
        f"import sys, {module}; print(' '.join(sorted({{m.split('.')[0] for m in sys.modules}})))"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    loaded = set(proc.stdout.split())
    assert "numpy" in loaded  # the check sees what the module loads
    assert not loaded & set(STARTUP_EXCLUDES[module]), sorted(
        loaded & set(STARTUP_EXCLUDES[module])
    )


NODE_SHELL_MAX_LINES = 250  # a shell declares, wires and calls its core: more is logic


@pytest.mark.parametrize(
    "path", sorted(p for p in (REPO / "wmr_controller").rglob("*_node.py")) + sorted(
        (REPO / "wmr_sim").rglob("*_node.py")
    ), ids=lambda p: p.name,
)  # fmt: skip
def test_node_shells_stay_thin(path):
    lines = len(path.read_text().splitlines())
    assert lines <= NODE_SHELL_MAX_LINES, f"{path.name}: {lines} lines: move its logic to a core"


def test_the_virtual_loop_runs_the_cores_and_no_physics_of_its_own():
    """wmr_sim/virtual_loop.py schedules the nodes' cores: the robot's model and the laws
    reach it only through them (PlantLoop, TrackingController)."""
    own = imports_of("wmr_sim.virtual_loop")
    assert not [m for m in own if m.startswith(("wmr_controller.model", "wmr_sim.model"))], own
    assert "wmr_sim.plant_loop" in own and "wmr_controller.runtime.controller" in own, own
