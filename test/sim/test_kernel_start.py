"""What a process imports and loads for the compiled loop (sim/batch_kernel.py), each in a fresh
interpreter: numba only for a run the kernel takes, never for --help; the kernel's first call
leaves scipy.linalg unimported and numba's own linear algebra and a later scipy.linalg working;
an engine's workers load the kernel as they come up. No timing here: bench/bench_core.py
--start measures the starts."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from wmr_controller.sim import batch_kernel
from wmr_controller.sim.batch import compiled_law

pytestmark = pytest.mark.process("starts fresh Python processes to see what they import")
REPO = Path(__file__).resolve().parents[2]
HEAVY = ("numba", "llvmlite", "dask", "distributed")
needs_numba = pytest.mark.skipif(not batch_kernel.numba, reason="numba is not installed")


def fresh(code: str, drop=("WMR_BATCH_KERNEL",), **env) -> dict:
    """The JSON that ``code`` prints last, run in a new interpreter from the repository, with
    ``env`` set and ``drop`` unset."""
    environ = {k: v for k, v in os.environ.items() if k not in drop}
    environ.update(env)
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=environ, text=True,
                          capture_output=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


LOADED = f"sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r}))"


@pytest.mark.parametrize("tool", ["tune", "sweep", "experiment", "identify", "bag_report"])
def test_help_imports_neither_numba_nor_dask(tool):
    out = fresh(f"""
import json, sys
from wmr_controller.tools import {tool}
try:
    {tool}.main(["--help"])
except SystemExit:
    pass
print(json.dumps({LOADED}))
""")
    assert out == []


RUN = """
import json, sys
import numpy as np
from wmr_controller.laws.batch_forms import batch_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.paper import Sinusoid
from wmr_controller.sim.batch import simulate_batch
model = DiffDriveModel(robot_from_parameter_file())
law = batch_law({"type": %r, "sample_period": 0.02, "kp": [2.0] * 3, "kv": [1.0] * 3}, model, 3)
run = simulate_batch(model, law, Sinusoid(0.01), 0.2, 0.01, np.zeros(5), record=%r)
print(json.dumps(%s))
"""


@pytest.mark.parametrize(
    ("kind", "record", "loads"),
    [("backstepping_ct", False, False), ("adaptive_ct", False, False),
     ("pd_digital", True, False), ("pd_digital", False, True), ("pid_ct", False, True)],
)  # fmt: skip
def test_numba_is_imported_only_for_a_run_the_kernel_takes(kind, record, loads):
    assert compiled_law(kind) == (kind in ("pd_ct", "pid_ct", "pd_digital"))
    out = fresh(RUN % (kind, record, LOADED))
    assert ("numba" in out) == (loads and batch_kernel.numba is not None)
    out = fresh(RUN % (kind, record, LOADED), WMR_BATCH_KERNEL="numpy")
    assert out == []


@needs_numba
def test_the_first_call_leaves_scipy_linalg_to_whoever_imports_it():
    """The kernel's first call hides scipy.linalg from numba's BLAS probe only: afterwards it is
    not imported, nothing of the hiding is left on sys.meta_path, numba compiles np.dot and
    np.linalg.solve (which import scipy.linalg), and scipy.linalg imports and solves."""
    out = fresh("""
import json, sys
import numpy as np
from wmr_controller.sim import batch_kernel
finders = len(sys.meta_path)
batch_kernel.load(3)
after_load = "scipy.linalg" in sys.modules
import numba
dot = numba.njit(lambda a, b: np.dot(a, b))(np.arange(3.0), np.arange(3.0))
solve = numba.njit(lambda a, b: np.linalg.solve(a, b))(2.0 * np.eye(2), np.ones(2)).tolist()
import scipy.linalg
print(json.dumps({"after_load": after_load, "finders": len(sys.meta_path) - finders,
                  "dot": dot, "solve": solve,
                  "scipy": scipy.linalg.solve(np.eye(2), np.ones(2)).tolist()}))
""")
    assert out == {"after_load": False, "finders": 0, "dot": 5.0, "solve": [0.5, 0.5],
                   "scipy": [1.0, 1.0]}  # fmt: skip


@needs_numba
def test_load_takes_the_dispatcher_a_full_run_takes_and_only_that_one():
    """load(): one thread (a Dask worker's OMP_NUM_THREADS=1) loads the one-block function and
    not the thread pool's, more threads the thread pool's; a run afterwards finds it loaded
    (no second signature)."""
    code = """
import json
from wmr_controller.sim import batch_kernel
batch_kernel.load()
loaded = {"block": len(batch_kernel._block.signatures), "loop": len(batch_kernel._loop.signatures)}
batch_kernel.load(1)
loaded["block_after_one_robot"] = len(batch_kernel._block.signatures)
print(json.dumps(loaded))
"""
    one = fresh(code, OMP_NUM_THREADS="1")
    assert one == {"block": 1, "loop": 0, "block_after_one_robot": 1}
    if batch_kernel.numba.config.NUMBA_NUM_THREADS > 1:
        many = fresh(code, drop=("WMR_BATCH_KERNEL", "OMP_NUM_THREADS"))
        assert many["loop"] == 1  # (compiling _loop compiles _block as its callee)


ENGINES = """
import json, time
from wmr_controller.tuning.engine import KERNEL_PRELOAD, Engine

def loaded(_):
    import os, sys
    kernel = sys.modules.get("wmr_controller.sim.batch_kernel")  # not imported here
    return os.getpid(), int(kernel is not None and len(kernel._block.signatures))

out = []
for preload in %r:
    with Engine(workers=2, preload=KERNEL_PRELOAD if preload else None) as engine:
        seen, deadline = {}, time.monotonic() + 300
        while len(seen) < 2 and time.monotonic() < deadline:  # every worker asked
            seen.update(engine.map(loaded, list(range(8))))
            time.sleep(0.2)
        out.append(sorted(seen.values()))
print(json.dumps(out))
"""


@needs_numba
def test_engine_workers_have_the_kernel_before_their_first_chunk():
    """With preload=KERNEL_PRELOAD every worker of a local cluster has the compiled loop loaded
    before a chunk asks for it: forked so from the fork server, or, where the fork server was
    already running without it, by the import queued ahead of the chunks. Without it, a
    worker has none of it before its first chunk."""
    assert fresh(ENGINES % ([True],)) == [[1, 1]]  # the fork server's preload
    assert fresh(ENGINES % ([False, True],)) == [[0, 0], [1, 1]]  # the queued import
