"""Every command in the shell blocks of README.md and docs/*.md runs as written.

Each document's blocks run, in order, in a scratch copy of the repository (so every output
lands in a temporary folder) that was set up as a fresh clone is by the README's first
command (its .venv is the repository's, linked, so nothing is downloaded again). Each block
runs in a new bash from a bare environment (PATH=/usr/bin:/bin, as a new terminal), so it
must `source scripts/env.sh` itself; a failing command fails the test with its output.

Commands that cannot run here are listed in EXCLUDED with the reason; the slow ones in SLOW
run only with WMR_DOC_COMMANDS=all; long-running servers (SERVERS) must still be up after a
few seconds and then exit 0 on SIGTERM. A command listed nowhere runs, so a new command in
the docs is covered; an exclusion that matches no command any more fails the test.
"""

import contextlib
import fcntl
import os
import re
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

import pytest
from conftest import fresh_domain_id

pytestmark = pytest.mark.process("runs the documented commands in a scratch copy of the repository")
REPO = Path(__file__).resolve().parents[2]
DOCUMENTS = ["README.md"] + sorted(f"docs/{p.name}" for p in (REPO / "docs").glob("*.md"))
SHELL_LANGUAGES = {"bash", "sh", "shell", "console"}

EXCLUDED = [  # (pattern on a command, why it cannot run here)
    (r"^scripts/test\.sh\b", "the whole test suite, this test among them"),
    (r"^source /opt/ros/", "needs a system ROS 2 Jazzy, not on this machine (PyPI wheels)"),
    (
        r"^colcon build --packages-select wmr_controller && source install/setup\.bash",
        "the system-ROS block: needs /opt/ros/jazzy sourced first",
    ),  # fmt: skip
    (r"^pip install -r requirements\.txt", "the system-ROS block: pip of the system ROS"),
    (r"^ros2 ", "the ros2 CLI comes with a system ROS 2, not with the PyPI wheels"),
    (
        r"^scripts/run_closed_loop\.sh --clock realtime\s+# uses `ros2 run`",
        "the system-ROS block (it runs the same as scripts/run.sh's loop otherwise)",
    ),  # fmt: skip
    (
        r"^player ",
        "plays only once subscribers came (else exit 1, as documented); "
        "test/nodes/test_recording.py plays to real subscribers",
    ),  # fmt: skip
    (r"^dask (scheduler|worker)", "a Dask cluster on other hosts"),
    (r"--scheduler tcp://head:", "needs the Dask cluster on host 'head'"),
]
SLOW = [  # (pattern, why): run only with WMR_DOC_COMMANDS=all
    (r"^python bench/", "a benchmark: minutes of both cores"),
    (r"^tune --report", "tunes every config/paper scenario: many minutes"),
    (r"--count 100000\b", "10^5 variations: minutes"),
]
SERVERS = {  # (pattern, seconds it must stay up before SIGTERM; it must then exit 0)
    r"^(recorder|python -m wmr_controller\.nodes\.recorder_node) ": 4.0,
    r"^(\S*/)?foxglove_bridge( --ros-args|\s*(#|$))": 4.0,
}
FOXGLOVE_PORT = 8765
# Suites side by side on one machine keep their DDS domains apart (conftest), but the live
# bridge's TCP port is the machine's: a block that opens it holds this machine-wide lock
LIVE_PORT_LOCK = Path(tempfile.gettempdir()) / "wmr_controller_live_port.lock"


TERMINALS = re.compile(r"^\s*#.*\bin (two|three|four|five|six|\d+) terminals\b")
TOGETHER_S = 10.0  # how long the commands of an "in N terminals" block run side by side


def shell_blocks(path: Path):
    """[(line number, [commands])] of the document's shell code blocks; a command is a line
    with its backslash continuations, comments and blank lines left out. The commands after
    a comment "in N terminals" run side by side: they come as one list in the commands."""
    text = path.read_text()
    out = []
    for m in re.finditer(r"^```(\w*)\n(.*?)^```", text, re.S | re.M):
        if m.group(1) not in SHELL_LANGUAGES:
            continue
        commands, current, together = [], "", None
        for line in m.group(2).splitlines():
            if not current and TERMINALS.match(line):
                together = []
                commands.append(together)
                continue
            if not current and (not line.strip() or line.lstrip().startswith("#")):
                continue
            current += line
            if line.endswith("\\"):
                current = current[:-1] + "\n"  # bash joins it again
                continue
            (commands if together is None else together).append(current.strip())
            current = ""
        out.append((text[: m.start()].count("\n") + 1, commands))
    return out


def flat(commands):
    return [c for item in commands for c in (item if isinstance(item, list) else [item])]


def classify(command: str):
    """('run' | 'server' | 'excluded' | 'slow', reason or seconds)."""
    for pattern, reason in EXCLUDED:
        if re.search(pattern, command):
            return "excluded", reason
    if os.environ.get("WMR_DOC_COMMANDS") != "all":
        for pattern, reason in SLOW:
            if re.search(pattern, command):
                return "slow", reason
    for pattern, seconds in SERVERS.items():
        if re.search(pattern, command) and "--help" not in command:
            return "server", seconds
    return "run", None


def test_every_exclusion_still_matches_a_command():
    commands = [c for doc in DOCUMENTS for _, cs in shell_blocks(REPO / doc) for c in flat(cs)]
    for pattern, _ in EXCLUDED + SLOW + [(p, 0) for p in SERVERS]:
        assert any(re.search(pattern, c) for c in commands), f"stale exclusion {pattern!r}"


def bare_env(**extra) -> dict:
    """A new terminal's environment: no venv, no ROS, no PYTHONPATH."""
    keep = ("HOME", "LANG", "LC_ALL", "TMPDIR", "TERM", "USER")
    env = {k: v for k, v in os.environ.items() if k in keep or k.startswith("PIP_")}
    env.update(PATH="/usr/local/bin:/usr/bin:/bin", **extra)
    return env


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """A copy of the repository's files (tracked and new, not ignored), its .venv linked, set
    up by scripts/setup.sh."""
    root = tmp_path_factory.mktemp("docs") / "wmr_controller"
    files = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=REPO, capture_output=True, check=True,
    ).stdout.decode().split("\0")  # fmt: skip
    for name in filter(None, files):
        if (REPO / name).is_file():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, root / name)
    if not (REPO / ".venv" / "bin" / "python").exists():
        pytest.skip("no .venv: run bash scripts/setup.sh")
    (root / ".venv").symlink_to(REPO / ".venv")
    setup = subprocess.run(
        ["bash", "scripts/setup.sh"], cwd=root, env=bare_env(), capture_output=True,
        text=True, timeout=600,
    )  # fmt: skip
    assert setup.returncode == 0, setup.stdout + setup.stderr
    return root


def port_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def block_script(commands, root: Path, logs: Path, results: Path) -> tuple[str, list]:
    """The bash text that runs a block's commands in one shell, each one's exit code to
    ``results``; and the (index, command, kind, why) of each."""
    lines = [f"cd {q(root)}", f"exec 3>{q(results)}"]
    plan = []
    for i, command in enumerate(commands):
        if isinstance(command, list):  # "in N terminals": all up together, then all stopped
            first = len(plan)
            for k, part in enumerate(command):
                plan.append((first + k, part, "together", TOGETHER_S))
                log = q(logs / f"{first + k}.log")
                lines += ["{", f"exec {part}", f"}} >{log} 2>&1 </dev/null &", f"_pid{k}=$!"]
            lines.append(f"sleep {TOGETHER_S}")
            for k in range(len(command)):
                lines.append(
                    f'if kill -0 $_pid{k} 2>/dev/null; then kill -TERM $_pid{k}; wait $_pid{k}; '
                    f'echo "{first + k} $?" >&3; else wait $_pid{k}; '
                    f'echo "{first + k} exited-early-$?" >&3; fi'
                )  # fmt: skip
            continue
        i = len(plan)
        kind, why = classify(command)
        if kind == "server" and "foxglove_bridge" in command and not port_free(FOXGLOVE_PORT):
            kind, why = "excluded", f"port {FOXGLOVE_PORT} is in use on this machine right now"
        plan.append((i, command, kind, why))
        log = q(logs / f"{i}.log")
        if kind == "run":
            lines += ["{", command, f'}} >{log} 2>&1 </dev/null; echo "{i} $?" >&3']
        elif kind == "server":
            lines += [
                "{", f"exec {command}", f"}} >{log} 2>&1 </dev/null &",
                f"_pid=$!; sleep {why}",
                f'if kill -0 $_pid 2>/dev/null; then kill -TERM $_pid; wait $_pid; '
                f'echo "{i} $?" >&3; else wait $_pid; echo "{i} exited-early-$?" >&3; fi',
            ]  # fmt: skip
    return "\n".join(lines) + "\n", plan


@contextlib.contextmanager
def live_port_lock(commands):
    """Held (exclusively, across processes) while a block that opens the live port runs."""
    if not any("foxglove_bridge" in c or "--live" in c for c in commands):
        yield
        return
    with open(LIVE_PORT_LOCK, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def q(path) -> str:
    return "'" + str(path).replace("'", "'\\''") + "'"


@pytest.mark.timeout(1800)
@pytest.mark.parametrize("document", DOCUMENTS)
def test_documented_commands_run_as_written(document, scratch, tmp_path):
    blocks = shell_blocks(REPO / document)
    if not blocks:
        pytest.skip(f"{document} has no shell block")
    failures, skipped = [], []
    latest = scratch / "runs" / "closed_loop" / "latest"
    if not latest.exists() and any(
        "runs/closed_loop/latest" in c for _, cs in blocks for c in flat(cs)
    ):
        # a document that reads the last run assumes the README's main command ran: it runs
        # here too when this document is tested on its own (-k)
        run = subprocess.run(
            ["bash", "scripts/run.sh"], cwd=scratch, capture_output=True, text=True,
            env=bare_env(ROS_DOMAIN_ID=str(fresh_domain_id())), timeout=600,
        )  # fmt: skip
        assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    for line, commands in blocks:
        logs = tmp_path / f"block{line}"
        logs.mkdir()
        results = logs / "results"
        with live_port_lock(flat(commands)):
            text, plan = block_script(commands, scratch, logs, results)
            proc = subprocess.run(
                ["bash", "-c", text], env=bare_env(ROS_DOMAIN_ID=str(fresh_domain_id())),
                capture_output=True, text=True, timeout=1700,
            )  # fmt: skip
        codes = dict(r.split(" ", 1) for r in results.read_text().splitlines() if r)
        for i, command, kind, why in plan:
            where = f"{document}:{line}: {command.splitlines()[0]}"
            if kind in ("excluded", "slow"):
                skipped.append(f"{where}  [{kind}: {why}]")
            elif codes.get(str(i)) != "0":
                log = (logs / f"{i}.log").read_text(errors="replace") if (
                    logs / f"{i}.log").exists() else proc.stderr  # fmt: skip
                tail = "\n    ".join(log.strip().splitlines()[-8:])
                failures.append(f"{where}\n  exit {codes.get(str(i), 'none')}:\n    {tail}")
    print("\n".join(["not run here:", *skipped]) if skipped else "every command ran")
    assert not failures, "\n".join(failures)
