"""Every executable (setup.py's console scripts, run as installed, and every tool module)
answers -h/--help with what it does, its options or parameters and an example, exits 0 and
starts nothing; started without the environment, an executable says in one line what to
source."""

import ast
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import fresh_domain_id

pytestmark = pytest.mark.process("runs every executable and tool for its --help")
REPO = Path(__file__).resolve().parents[2]
PREFIX = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller"
TOOLS = REPO / "wmr_controller" / "tools"


def console_scripts() -> dict[str, str]:
    """{executable: module} from setup.py's entry points (read, not imported)."""
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values, strict=True):
                if isinstance(key, ast.Constant) and key.value == "console_scripts":
                    lines = ast.literal_eval(value)
                    pairs = (line.split("=") for line in lines)
                    return {n.strip(): t.strip().split(":")[0] for n, t in pairs}
    raise AssertionError("no console_scripts in setup.py")


def tool_modules() -> list[str]:
    """wmr_controller.tools.* modules with a main() (python -m ... is how some are run)."""
    out = []
    for path in sorted(TOOLS.glob("*.py")):
        if "def main(" in path.read_text():
            out.append(f"wmr_controller.tools.{path.stem}")
    return out


def quiet_env(**extra) -> dict:
    """The environment on a DDS domain of this test run (a node that started by mistake
    would be on no one else's)."""
    return dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()), **extra)


def run_help(command: list[str], cwd: Path, flag: str):
    before = set(cwd.rglob("*"))
    proc = subprocess.run(
        [*command, flag], cwd=cwd, env=quiet_env(), capture_output=True, text=True, timeout=120
    )
    created = set(cwd.rglob("*")) - before
    return proc, created


def check_help(proc, created, name):
    assert proc.returncode == 0, f"{name} --help: rc {proc.returncode}\n{proc.stderr}"
    text = proc.stdout
    assert text.startswith("usage:"), text[:200]
    assert not created, f"{name} --help wrote {sorted(map(str, created))}"
    # nothing started: a node logs its start, a tool its work; --help prints only the help
    assert proc.stderr == "", f"{name} --help: {proc.stderr}"
    assert re.search(r"^examples?:\n  \S", text, re.M), f"{name} --help has no example"
    body = text.split("\n\n", 2)
    assert len(body) == 3 and len(body[1].split()) >= 8, f"{name}: no description of what it does"
    return text


@pytest.mark.parametrize("name", sorted(console_scripts()))
@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_every_installed_executable_answers_help_and_starts_nothing(name, flag, tmp_path):
    exe = PREFIX / name
    if not exe.exists():
        pytest.skip(f"{exe} missing: run bash scripts/setup.sh")
    proc, created = run_help([str(exe)], tmp_path, flag)
    text = check_help(proc, created, name)
    if "--ros-args" in text.splitlines()[0]:  # a node: its parameters from its spec
        assert "parameters (name, type, default, range, description [unit]):" in text


@pytest.mark.parametrize("module", tool_modules())
def test_every_tool_module_answers_help_and_describes_each_option(module, tmp_path):
    proc, created = run_help([sys.executable, "-m", module], tmp_path, "--help")
    text = check_help(proc, created, module)
    # each option is described: its help says what it is, and its default when it has one
    mod = __import__(module, fromlist=["build_parser"])
    parser = mod.build_parser() if hasattr(mod, "build_parser") else mod._parser()
    for action in parser._actions:
        if action.dest == "help":
            continue
        assert action.help and len(action.help.split()) >= 2, f"{module}: {action.dest} undescribed"
        assert action.help in " ".join(text.split()) or action.help.split()[0] in text
        if action.option_strings and action.default not in (None, False, [], "==SUPPRESS=="):
            assert "(default " in action.help, f"{module}: {action.dest}: default not said"
        if action.type in (int, float) and action.option_strings:
            assert re.search(r"\b(integers?|numbers?)\b", action.help), (module, action.dest)


def test_scripts_answer_help_without_setting_up(tmp_path):
    for script in ("setup.sh", "test.sh"):
        proc = subprocess.run(
            ["bash", str(REPO / "scripts" / script), "--help"],
            capture_output=True,
            text=True,
            timeout=30,
            env=quiet_env(PYTHON="/nonexistent/python"),  # setting up would fail on this
        )
        assert proc.returncode == 0 and proc.stdout.startswith("Usage:"), proc.stderr
        assert "xample" in proc.stdout


@pytest.mark.parametrize("name", ["experiment", "ct_controller", "bag_report"])
def test_an_executable_without_the_environment_says_what_to_source(name, tmp_path):
    exe = PREFIX / name
    if not exe.exists():
        pytest.skip(f"{exe} missing: run bash scripts/setup.sh")
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}  # as in a new terminal
    proc = subprocess.run([str(exe), "--help"], env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith(f"{name}: the environment is not set")
    assert f"source {shlex.quote(str(REPO / 'scripts' / 'env.sh'))}" in lines[0]
    # and what it says to source does make it work
    sourced = subprocess.run(
        ["bash", "-c", f'source "{REPO}/scripts/env.sh" && {name} --help'],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert sourced.returncode == 0 and sourced.stdout.startswith("usage:"), sourced.stderr
