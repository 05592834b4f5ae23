"""The distributed engine of ``sweep`` and ``tune``: Dask distributed (docs/tuning.md says why).

A job is a list of picklable tasks and a module-level function that turns one task (a chunk:
one batched simulation) into its result; ``Engine.map`` returns the results in task order,
whatever order they complete in, so a result depends only on its task, never on the number of
workers or on who computed what. Three modes:

* ``in_process``: the tasks run one after another in this process, no cluster;
* local (the default, no address): a LocalCluster started from this process, one
  single-threaded worker process per core (or ``workers``);
* ``scheduler`` = an address (``tcp://host:8786``) or a scheduler file: that cluster as it is.

Each result is fetched as soon as its chunk completes and released on the workers: a worker
that dies mid-run takes with it only the chunk it was computing, which the scheduler runs again
on another worker (up to Dask's ``distributed.scheduler.allowed-failures`` times).

``preload`` names a module whose import loads what the chunks need (tuning/kernel_preload.py:
numba and the compiled loop). A local cluster's fork server imports it before it forks the
first worker, so every worker starts with it loaded, at the cost of one load beside the
scheduler's start; on any cluster each worker imports it before its first chunk (at once where
it is already loaded). Nothing waits for it: a chunk that needs what failed to load fails
itself, with its error.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import logging
import multiprocessing
import multiprocessing.forkserver
import os
import signal
import sys
import threading
import time
from pathlib import Path

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.process import PROGRAM_ENV, program_name

CONNECT_TIMEOUT_S = 20.0
KERNEL_PRELOAD = "wmr_controller.tuning.kernel_preload"  # ``preload`` of tune and sweep
FORK_METHOD = "distributed.worker.multiprocessing-method"


def scheduler_address(path) -> str | None:
    """The address in a ``dask scheduler --scheduler-file`` file, or None while the file is
    missing or half written (the scheduler creates it, then writes its JSON)."""
    try:
        return json.loads(Path(path).read_text())["address"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def local_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class ProgressBar:
    """``label [#####.....] chunks 12/40  elapsed 10 s  ETA 23 s`` on stderr, one line."""

    def __init__(self, label: str, stream=None):
        self.label, self.stream, self.start = label, stream or sys.stderr, None

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if self.start is None:
            self.start = now
        elapsed = now - self.start
        eta = "?" if done == 0 else f"{elapsed / done * (total - done):.0f} s"
        bar = round(20 * done / total) if total else 20
        self.stream.write(
            f"\r{self.label} [{'#' * bar}{'.' * (20 - bar)}] chunks {done}/{total}  "
            f"elapsed {elapsed:.0f} s  ETA {eta} " + ("\n" if done == total else "")
        )
        self.stream.flush()


def import_module(name: str) -> None:
    """Engine task: import ``name`` on the worker (``preload``)."""
    importlib.import_module(name)


def start_workers_deaf_to_ctrl_c() -> None:
    """Local workers are forked from multiprocessing's fork server, started here with SIGINT
    ignored, so that every worker inherits that from its first instruction on: a Ctrl-C at
    the terminal (SIGINT to the whole process group) reaches only this process, which stops
    the cluster itself, and no worker prints KeyboardInterrupt tracebacks. (Python keeps a
    SIGINT it starts with ignored, the fork server passes its own on, asyncio then installs
    no handler.)"""
    if threading.current_thread() is not threading.main_thread():
        return
    # the fork server and its workers speak in the tool's name (a compile notice, say)
    if program := program_name():
        os.environ[PROGRAM_ENV] = program
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def ctrl_c_deferred():
    """A Ctrl-C while the local cluster starts, raised once it has started, so that it is
    closed whole (half built, Dask's own exit handlers fail on it with tracebacks)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda *_: caught.append(True))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


class Engine:
    """Runs chunks in process, on a local cluster, or on a cluster at an address."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None,
                 in_process: bool = False, connect_timeout: float = CONNECT_TIMEOUT_S,
                 preload: str | None = None):  # fmt: skip
        if in_process and (scheduler or workers):
            raise ConfigError("--in-process: not with --scheduler or --workers")
        if scheduler and workers:
            raise ConfigError("--workers: not with --scheduler (the cluster has its workers)")
        if workers is not None and not 1 <= workers <= 1024:
            raise ConfigError(f"--workers: must be in [1, 1024], got {workers}")
        self.scheduler, self.in_process = scheduler, in_process
        self.workers = None if scheduler or in_process else (workers or local_cores())
        self.connect_timeout = connect_timeout
        self.preload = preload
        self.cluster = self.client = None
        self._preloads = []  # the preload futures, held until the engine closes

    @property
    def mode(self) -> str:
        return "in-process" if self.in_process else "scheduler" if self.scheduler else "local"

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()

    def start(self) -> None:
        if self.in_process or self.client is not None:
            return
        import dask  # noqa: PLC0415 - only when clustered
        from distributed import Client, LocalCluster  # noqa: PLC0415

        logging.getLogger("distributed").setLevel(logging.ERROR)  # worker loss is handled
        if self.scheduler:
            target = self.scheduler
            if Path(target).is_file():  # a scheduler file (dask scheduler --scheduler-file)
                kwargs = {"scheduler_file": target}
            elif "://" in target or ":" in target:
                kwargs = {"address": target}
            else:
                raise ConfigError(f"--scheduler: {target!r} is neither an address nor a file")
            try:
                self.client = Client(**kwargs, timeout=self.connect_timeout, set_as_default=False)
            except (OSError, TimeoutError, ValueError) as exc:
                reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                raise ConfigError(f"--scheduler: cannot connect to {target}: {reason}") from None
            self._warm_workers()
            return
        try:
            if self.preload:  # the workers are forked with it (a fork server running keeps its own)
                multiprocessing.set_forkserver_preload([self.preload])
            start_workers_deaf_to_ctrl_c()
            with ctrl_c_deferred(), dask.config.set({FORK_METHOD: "forkserver"}):
                self.cluster = LocalCluster(  # on loopback only, no dashboard
                    n_workers=self.workers, threads_per_worker=1, processes=True,
                    host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR,
                    scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                )  # fmt: skip
            self.client = Client(self.cluster, set_as_default=False)
            self._warm_workers()
        except (RuntimeError, OSError, TimeoutError) as exc:
            self.close()
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ConfigError(f"engine: cannot start a local cluster: {reason}") from None
        except KeyboardInterrupt:  # a Ctrl-C during the start: the workers go too
            self.close()
            raise

    def _warm_workers(self) -> None:
        """The import of ``preload`` queued on each worker there is now, ahead of any chunk."""
        if self.preload is None:
            return
        for address in self.client.scheduler_info(n_workers=-1)["workers"]:
            self._preloads.append(self.client.submit(
                import_module, self.preload, workers=[address], allow_other_workers=False,
                pure=False, priority=1,  # before the chunks (priority 0)
            ))  # fmt: skip

    def close(self) -> None:
        for future in self._preloads:
            future.release()
        self._preloads = []
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None

    def worker_count(self) -> int:
        if self.in_process:
            return 1
        self.start()
        return len(self.client.scheduler_info(n_workers=-1)["workers"])

    def describe(self) -> dict:
        out = {"mode": self.mode, "workers": self.worker_count()}
        if self.client is not None:
            out["address"] = self.client.scheduler.address
        return out

    def map(self, fn, tasks: list, progress=None) -> list:
        """[fn(task) for task in tasks], computed in chunks on the engine; ``progress(done,
        total)`` after each completed task (and once at 0)."""
        total = len(tasks)
        if progress:
            progress(0, total)
        if self.in_process:
            results = []
            for i, task in enumerate(tasks):
                results.append(fn(task))
                if progress:
                    progress(i + 1, total)
            return results
        from distributed import KilledWorker, as_completed  # noqa: PLC0415

        self.start()
        try:  # a cluster without workers would wait for ever
            self.client.wait_for_workers(1, timeout=self.connect_timeout)
        except TimeoutError:
            raise ConfigError(
                f"--scheduler: no worker joined {self.client.scheduler.address} within "
                f"{self.connect_timeout:g} s"
            ) from None
        futures = self.client.map(fn, tasks, pure=False)
        slot = {f.key: i for i, f in enumerate(futures)}
        results = [None] * total
        done = 0
        try:
            for future, result in as_completed(futures, with_results=True, loop=self.client.loop):
                results[slot[future.key]] = result
                future.release()  # the client holds it now; the worker may forget it
                done += 1
                if progress:
                    progress(done, total)
        except KilledWorker as exc:  # the same chunk took down worker after worker
            raise ConfigError(f"engine: a chunk killed every worker it ran on ({exc})") from None
        finally:
            for f in futures:
                f.release()
        return results


def add_engine_options(parser) -> None:
    add = parser.add_argument
    add("--scheduler", metavar="ADDRESS", help="run on this Dask cluster (tcp://host:8786 or a "
        "scheduler file) instead of starting a local one; text (default: a local "
        "cluster)")  # fmt: skip
    add("--workers", type=int, metavar="N", help="local cluster: worker processes; "
        "integer >= 1 (default: one per core)")  # fmt: skip
    add("--in-process", action="store_true", help="no cluster: run the chunks in this process")


def engine_from_args(args, preload: str | None = None) -> Engine:
    return Engine(args.scheduler, args.workers, args.in_process, preload=preload)
