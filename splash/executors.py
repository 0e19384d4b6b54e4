"""One small interface for independent jobs, run on a local process pool or as Ray tasks: a sweep's
experiment runs go through it, and so do the rollout shards inside one run, so on a Ray cluster both
spread over the nodes. Nothing here imports Ray unless a RayExecutor runs.

A job's exception is caught where it happened and comes back as text (one failed job never stops the
others); jobs get and return their data by value (no shared file system needed), and each job is one
CPU: pool workers start with one BLAS thread, Ray sets one for its 1-CPU tasks.
"""
import contextlib
import os
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from typing import Callable, Iterator, Optional, Sequence, Tuple


class Executor:
    """Runs ``fn(*args)`` for each args tuple; yields ``(index, result, error_text)`` as jobs finish,
    and stops its workers on exit (also on Ctrl-C)."""

    def run(self, fn: Callable, jobs: Sequence[tuple]) -> Iterator[Tuple[int, object, Optional[str]]]:
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError

    def inner(self, workers: int) -> "Executor":
        """The executor a job of this one uses for its own parallel parts (a run's rollout shards)."""
        raise NotImplementedError


def guarded(fn: Callable, args: tuple) -> Tuple[object, Optional[str]]:
    """``fn(*args)`` as (result, None), or (None, the error and its traceback as text)."""
    try:
        return fn(*args), None
    except BaseException as exc:  # noqa: B902 - a job's failure is data for the report, whatever it is
        return None, f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"


def checked(executor: Executor, fn: Callable, jobs: Sequence[tuple],
            labels: Sequence[str]) -> Iterator[Tuple[int, object]]:
    """``(index, result)`` as jobs finish; the first failure stops the rest and is a RuntimeError
    naming the job by ``labels[index]`` (for stages whose parts are worth nothing alone, like a
    run's rollout shards)."""
    for k, res, err in executor.run(fn, jobs):
        if err is not None:
            raise RuntimeError(f"{labels[k]} failed on {executor.describe()}: {err}")
        yield k, res


@contextlib.contextmanager
def _single_threaded_blas():
    """Spawned workers inherit one BLAS/OpenMP thread: a job is one CPU, and the policies' small
    matrix products are many times slower with a thread pool per process on a busy machine
    (measured 17 ms vs 115 ms a forward pass)."""
    names = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    old = {k: os.environ.get(k) for k in names}
    os.environ.update({k: "1" for k in names})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class PoolExecutor(Executor):
    """Local spawned processes (spawn: no forked torch/BLAS state), ``workers`` jobs at once."""

    def __init__(self, workers: int = 2):
        self.workers = workers

    def describe(self) -> str:
        return f"process pool ({self.workers} worker(s))"

    def inner(self, workers: int) -> Executor:
        return PoolExecutor(workers)

    def run(self, fn, jobs):
        if not jobs:
            return
        with ProcessPoolExecutor(max(1, min(self.workers, len(jobs))), mp_context=get_context("spawn")) as pool:
            with _single_threaded_blas():     # the workers are spawned at the first submit
                futs = {pool.submit(guarded, fn, args): k for k, args in enumerate(jobs)}
            try:
                pending = set(futs)
                while pending:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for f in done:
                        try:
                            res, err = f.result()
                        except Exception as exc:  # a worker killed (OOM, signal): that job failed
                            res, err = None, f"{type(exc).__name__}: {exc}"
                        yield futs[f], res, err
            finally:
                for f in futs:
                    f.cancel()


class RayExecutor(Executor):
    """Ray tasks of ``cpus`` CPUs each, anywhere in the cluster. ``address``: "auto" joins the
    running cluster, "local" starts a private one on this machine (loopback, no dashboard), anything
    else is a cluster address. An already initialized Ray (a test's, a notebook's, or the cluster a
    Ray task runs in) is used as is and left running; one started here is shut down after.

    Nested use does not deadlock: a task waiting in ``ray.wait`` for its own tasks (a run for its
    rollout shards) lends its CPU to them meanwhile."""

    def __init__(self, address: str = "auto", cpus: float = 1.0):
        self.address, self.cpus = address, cpus

    def describe(self) -> str:
        return f"Ray ({self.address}, {self.cpus:g} CPU a task)"

    def inner(self, workers: int) -> Executor:
        return RayExecutor("auto", 1.0)       # inside a task Ray is initialized: the same cluster

    def run(self, fn, jobs):
        try:
            import ray
        except ImportError:
            raise RuntimeError("--ray needs the ray package: pip install 'splash[ray]'") from None
        started = not ray.is_initialized()
        if started:
            if self.address == "local":
                init_local_ray()
            else:
                ray.init(address=self.address, log_to_driver=False)
        try:
            task = ray.remote(num_cpus=self.cpus, max_retries=0)(guarded)
            refs = {task.remote(fn, args): k for k, args in enumerate(jobs)}
            pending = list(refs)
            try:
                while pending:
                    done, pending = ray.wait(pending, num_returns=1)
                    for r in done:
                        try:
                            res, err = ray.get(r)
                        except Exception as exc:  # a lost node or worker: that job failed, the rest go on
                            res, err = None, f"{type(exc).__name__}: {exc}"
                        yield refs[r], res, err
            finally:
                for r in pending:
                    ray.cancel(r, force=True)
        finally:
            if started:
                ray.shutdown()


def init_local_ray(num_cpus: Optional[int] = None) -> None:
    """A private one-machine Ray on 127.0.0.1 only, no dashboard. Ray maps a 127.0.0.1 node address
    to the machine's public one unless its one-machine mode (the Windows/macOS default, env
    RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0) is on; that mode is set before Ray is imported, and inherited
    by its GCS, raylet and workers, so every socket they listen on is on loopback."""
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    import ray
    from ray._private import ray_constants

    ray_constants.ENABLE_RAY_CLUSTER = False       # in case Ray was imported before the variable was set
    ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)


def make_executor(ray_address: Optional[str], workers: int) -> Executor:
    """The pool of ``workers`` jobs at once, or Ray (``--ray``), one CPU a job."""
    return PoolExecutor(workers) if not ray_address else RayExecutor(ray_address, 1.0)
