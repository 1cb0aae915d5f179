"""Where cells run: a local process pool (default) or Ray tasks on a cluster.

A backend takes the missing cells and a :class:`CellContext` and calls ``on_done(cell, result,
error)`` as each finishes. Every cell's collect/train/evaluate runs in a worker process, never in
the driver, and the worker writes ``OUT/cells/<key>.json`` itself, so a driver that dies loses only
the cells in flight (their training runs resume from ``runs/<key>/last``).

**Threads.** Measured on the 2-core dev box: two trainings sharing 2 cores each ran about 3x
slower than alone, and torch with 2 threads under contention was up to 20x slower than with 1
(spinning OpenMP workers). So the local pool keeps ``workers x threads <= cores`` and gives each
worker 1 torch thread by default; the default worker count is ``cores - 1`` (at least 1), which is
1 worker on 2 cores, leaving a core for the driver, the simulator's rendering and other jobs. On an
idle 2-core box ``--workers 1 --threads 2`` may be faster; measure before changing the default.

**Ray.** ``--backend ray --address HOST:PORT`` runs each cell as a Ray task on an existing
cluster, requesting ``--cpus-per-cell`` CPUs and ``--gpus-per-cell`` GPUs (the scale's defaults:
1 CPU at ``cpu`` scale; 4 CPUs + 1 GPU at ``paper`` scale); torch gets ``int(cpus)`` threads. Every
node needs this package installed (same version) and ``OUT`` (and ``--work``) on a shared
file system; without one, results still come back to the driver, which writes the cell JSON, but
datasets are then collected once per node.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from connector_bc.experiments.cells import Cell, CellContext, run_cell
from connector_bc.interrupted import take_sigint_as_ctrl_c

OnDone = Callable[[Cell, "dict[str, Any] | None", "BaseException | None"], None]


class Backend(Protocol):
    name: str
    threads: int

    def run(self, cells: Sequence[Cell], ctx: CellContext, on_done: OnDone) -> None: ...

    def describe(self) -> str: ...


class StudyTerminated(KeyboardInterrupt):
    """The driver got SIGTERM (raised by :func:`raise_terminated`, the drivers' handler)."""


def raise_terminated(signum, frame) -> None:
    """SIGTERM handler of a driver: turns the signal into :class:`StudyTerminated`, so that the
    local backend forwards SIGINT to its workers (they save a resumable state) before it stops."""
    raise StudyTerminated


def _local_worker_init(threads: int) -> None:
    # The stop path forwards SIGINT to the workers; one that inherited an ignored SIGINT would never
    # see it, and the pool would wait for the whole cell to end.
    take_sigint_as_ctrl_c()
    _limit_threads(threads)


def _limit_threads(threads: int) -> None:
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = str(threads)
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(threads)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:  # already set in this process
        pass


def default_workers(cores: int | None = None) -> int:
    cores = cores or os.cpu_count() or 1
    return max(1, cores - 1)


@dataclass
class LocalBackend:
    """A pool of ``workers`` spawned processes, each with ``threads`` torch threads."""

    workers: int = field(default_factory=default_workers)
    threads: int = 1
    name: str = "local"

    def __post_init__(self) -> None:
        if self.workers < 1 or self.threads < 1:
            raise ValueError(f"workers and threads must be >= 1, got {self.workers}, {self.threads}")

    def describe(self) -> str:
        return f"local pool: {self.workers} worker(s) x {self.threads} torch thread(s), {os.cpu_count()} cores"

    def run(self, cells: Sequence[Cell], ctx: CellContext, on_done: OnDone) -> None:
        import multiprocessing
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

        if not cells:
            return
        ctx = dataclasses.replace(ctx, threads=self.threads)
        workers = min(self.workers, len(cells))
        pending = list(cells)
        # spawn, not fork: the driver may hold torch / EGL state that must not be forked
        with ProcessPoolExecutor(max_workers=workers, initializer=_local_worker_init,
                                 initargs=(self.threads,), mp_context=multiprocessing.get_context("spawn")) as pool:
            # At most one cell per worker in flight: the executor queues one call beyond its workers,
            # and a queued cell would start (and run to its end) after a stop had interrupted the others.
            futures = {pool.submit(run_cell, cell, ctx): cell for cell in pending[:workers]}
            del pending[:workers]
            try:
                while futures:
                    done, _ = wait(futures, return_when=FIRST_COMPLETED)
                    for future in done:
                        cell = futures.pop(future)
                        error = future.exception()
                        on_done(cell, None if error else future.result(), error)
                        if pending:
                            nxt = pending.pop(0)
                            futures[pool.submit(run_cell, nxt, ctx)] = nxt
            except KeyboardInterrupt as exc:
                # Ctrl-C reaches the workers through the process group; a SIGTERM of the driver
                # (StudyTerminated) does not: forward SIGINT once, so a training saves its resumable
                # state (runs/<key>/last) and a collection stops after its episode.
                if isinstance(exc, StudyTerminated):
                    for process in list(getattr(pool, "_processes", {}).values()):
                        with contextlib.suppress(OSError):
                            os.kill(process.pid, signal.SIGINT)
                pool.shutdown(wait=True, cancel_futures=True)
                raise


def _ray_cell(cell: Cell, ctx: CellContext) -> dict[str, Any]:
    _limit_threads(ctx.threads)
    return run_cell(cell, ctx)


@dataclass
class RayBackend:
    """Ray tasks on ``ray.init(address=address)`` (None: a local instance, with ``init_kwargs``
    such as ``num_cpus=2``), each requesting ``cpus_per_cell`` CPUs and ``gpus_per_cell`` GPUs."""

    address: str | None = None
    cpus_per_cell: float = 1
    gpus_per_cell: float = 0
    init_kwargs: dict[str, Any] = field(default_factory=dict)
    name: str = "ray"

    @property
    def threads(self) -> int:
        return max(1, int(self.cpus_per_cell))

    def describe(self) -> str:
        where = self.address or "a local Ray instance"
        return f"ray ({where}): {self.cpus_per_cell:g} CPU(s) + {self.gpus_per_cell:g} GPU(s) per cell"

    def run(self, cells: Sequence[Cell], ctx: CellContext, on_done: OnDone) -> None:
        import ray

        if not cells:
            return
        if not ray.is_initialized():
            ray.init(address=self.address, runtime_env={"env_vars": {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}},
                     **self.init_kwargs)
        ctx = dataclasses.replace(ctx, threads=self.threads)
        task = ray.remote(num_cpus=self.cpus_per_cell, num_gpus=self.gpus_per_cell, max_retries=0)(_ray_cell)
        pending = {task.remote(cell, ctx): cell for cell in cells}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    cell = pending.pop(ref)
                    try:
                        result, error = ray.get(ref), None
                    except Exception as exc:  # noqa: BLE001 - a failed cell must not stop the others
                        result, error = None, exc
                    on_done(cell, result, error)
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref)
            raise


BACKENDS: dict[str, type] = {"local": LocalBackend, "ray": RayBackend}

__all__ = ["BACKENDS", "Backend", "LocalBackend", "RayBackend", "StudyTerminated", "default_workers"]
