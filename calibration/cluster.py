"""The Ray executor of robust tuning (issue 15): episodes as tasks on Ray actors.

:func:`ray_executor` connects to a Ray cluster (``address`` "auto" or
``ray://HOST:10001``) or, without an address, starts one on this machine bound to
127.0.0.1 with the dashboard off. It starts ``workers`` actors (default one per CPU of
the cluster), each holding the tune's :class:`~calibration.tuning.EpisodeSpec` and with
MuJoCo and the controllers imported, so a task carries only gains. A generation is
split into fixed work units — ``chunk`` (default :data:`CHUNK`) consecutive individuals
in one scenario, the same split whatever the number of workers — handed round-robin to
the actors, and their results are put back by index. Each unit is
:func:`calibration.tuning.scenario_fitness` of its rows, which does not depend on its
batch-mates (MuJoCo's rows are independent), so the result equals the local executor's
bit for bit.

A Ray started here listens on 127.0.0.1 only. Ray turns a requested node address of
127.0.0.1 into the machine's outward one unless its multi-node mode is off
(``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, read when ``ray`` is imported); this module
imports Ray only when an executor starts, setting that for a local Ray, and refuses to
start one whose node address is not loopback (a test lists the sockets).

An actor whose process dies is restarted and its unfinished tasks run again
(``max_restarts`` and ``max_task_retries`` -1): a unit is a pure function of its
arguments, so a retry returns what the first attempt would have.
"""

from __future__ import annotations

import os
import sys
import time
from types import ModuleType, TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt

from calibration.tuning import EpisodeSpec, ExecutorFactory, scenario_fitness

FloatArray = npt.NDArray[np.float64]

# Individuals per task. An episode batch's cost is mostly per control tick, not per row
# (the controller steps all rows in one numpy call): one 1 s quadruped episode costs
# ~0.4 s alone, ~0.11 s a row in a batch of 5, ~0.07 s in 10, ~0.035 s in 30 (one
# thread, loaded 2-core machine). 10 keeps a robust generation at 21 tasks for a cluster
# and costs 1.6 x less per episode than 5.
CHUNK = 10


class EpisodeWorker:
    """A Ray actor's state: the tune's spec; :meth:`run` is one work unit."""

    def __init__(self, spec: EpisodeSpec) -> None:
        self._spec = spec

    def run(self, scenario: int, x: FloatArray) -> FloatArray:
        # One MuJoCo thread: the actor holds one CPU, and W actors on W CPUs must not
        # start W threads each (on 2 cores, 2 workers ran 1.6 x slower than 1 without this).
        return scenario_fitness(self._spec, scenario, x, threads=1)

    def pid(self) -> int:
        return os.getpid()


LOOPBACK = "127.0.0.1"


def _ray(local: bool) -> ModuleType:
    """The ``ray`` module, imported in single-node mode for a local Ray (module docstring)."""
    if local and "ray" not in sys.modules:
        os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    import ray  # noqa: PLC0415 (an optional extra, imported on use)

    return ray


class RayExecutor:
    """Runs a tune's episodes on Ray actors (module docstring); a context manager that
    shuts down the Ray it started (it only disconnects from a cluster it joined)."""

    def __init__(self, spec: EpisodeSpec, address: str | None = None,
                 workers: int | None = None, chunk: int = CHUNK) -> None:
        if workers is not None and workers < 1:
            raise ValueError(f"workers must be ≥ 1, got {workers}")
        if chunk < 1:
            raise ValueError(f"chunk must be ≥ 1, got {chunk}")
        self._spec, self._chunk = spec, chunk
        self._address, self._asked = address, workers
        self._actors: list[Any] = []
        self._ray: Any = None

    @property
    def workers(self) -> int:
        return len(self._actors)

    def __enter__(self) -> RayExecutor:
        ray = self._ray = _ray(local=self._address is None)
        if self._address is None:
            ray.init(num_cpus=self._asked or os.cpu_count() or 1, include_dashboard=False,
                     _node_ip_address=LOOPBACK, log_to_driver=False, configure_logging=False)
        else:
            ray.init(address=self._address, log_to_driver=False, configure_logging=False)
        try:
            node = ray.util.get_node_ip_address()
            if self._address is None and node != LOOPBACK:
                raise RuntimeError(f"the local Ray took the address {node}, not {LOOPBACK}: "
                                   f"ray was imported before this executor started")
            count = self._asked or max(1, int(ray.cluster_resources().get("CPU", 1)))
            worker = ray.remote(num_cpus=1, max_restarts=-1,
                                max_task_retries=-1)(EpisodeWorker)
            self._actors = [worker.remote(self._spec) for _ in range(count)]
            ray.get([a.pid.remote() for a in self._actors])  # all up before the clock runs
        except BaseException:
            ray.shutdown()
            raise
        return self

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None,
                 tb: TracebackType | None) -> None:
        for actor in self._actors:
            self._ray.kill(actor)
        self._actors = []
        self._ray.shutdown()

    def pids(self) -> list[int]:
        """The actors' process ids (the failure test kills one)."""
        return [int(p) for p in self._ray.get([a.pid.remote() for a in self._actors])]

    def round_trips(self, count: int) -> list[float]:
        """Wall time [s] of ``count`` no-op tasks on one actor, one after the other: what
        Ray adds to every task (benchmarks/bench_tuning.py)."""
        times = []
        for _ in range(count):
            start = time.perf_counter()
            self._ray.get(self._actors[0].pid.remote())
            times.append(time.perf_counter() - start)
        return times

    def evaluate(self, x: FloatArray) -> FloatArray:
        """(S, N) Eq. 18: every (scenario, chunk) unit on the actors, round-robin."""
        n, scenarios = x.shape[0], len(self._spec.scenarios)
        units = [(s, start) for s in range(scenarios) for start in range(0, n, self._chunk)]
        refs = [self._actors[i % len(self._actors)].run.remote(
                    s, x[start:start + self._chunk].copy())
                for i, (s, start) in enumerate(units)]
        out = np.empty((scenarios, n))
        for (s, start), values in zip(units, self._ray.get(refs), strict=True):
            out[s, start:start + self._chunk] = values
        return out


def ray_executor(address: str | None = None, workers: int | None = None,
                 chunk: int = CHUNK) -> ExecutorFactory:
    """A factory of :class:`RayExecutor` for :func:`calibration.tuning.tune`."""
    def start(spec: EpisodeSpec) -> RayExecutor:
        return RayExecutor(spec, address=address, workers=workers, chunk=chunk)

    return start
