"""One ordered map over independent tasks: serial in this process, or on Ray (local workers or a cluster).

``road-env evaluate``, ``train-estimator`` and ``evaluate-agents`` hand their independent pieces of work (grid
conditions, training chunks, episodes) to :func:`ordered_map`. With ``workers=1`` and no address it is a plain
loop in this process and Ray is not imported; with ``workers=N`` it starts a local Ray instance of ``N`` CPUs;
with ``address`` it connects to a running Ray cluster (``ray start --head`` on one machine, ``ray start
--address HEAD:6379`` on the others; see ``docs/scaling.md``). Results come back in task order whatever order
the workers finish in, so a task that depends only on its arguments (its seeds) gives the same numbers on any
number of workers. Each worker runs its tasks with BLAS / OpenMP / torch pinned to one thread (one task per
CPU). A progress bar advances as results arrive. :class:`road_env.parallel_memo.SharedCache` is a memo the workers share, so that a
model several tasks need is trained once.

>>> ordered_map(pow, [(2, 3), (3, 2)], star=True, progress=False)
[8, 9]
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

from tqdm.auto import tqdm

from road_env.cli_types import int_at_least
from road_env.parallel_memo import SharedCache

__all__ = [
    "THREAD_VARS",
    "Engine",
    "add_arguments",
    "connect",
    "engine_from_args",
    "ordered_map",
    "ray_address",
]

R = TypeVar("R")

#: Environment variables that pin the numerical libraries of a worker to one thread.
THREAD_VARS = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
_ADDRESS = re.compile(r"^(auto|local|(ray://)?[A-Za-z0-9_.\-]+:\d{1,5})$")
INSTALL_HINT = "Ray is not installed: pip install road-env[ray]"


def ray_address(text: str) -> str:
    """``argparse`` type of ``--ray-address``: ``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``.

    >>> ray_address("10.0.0.5:6379")
    '10.0.0.5:6379'
    """
    t = text.strip()
    if not _ADDRESS.match(t):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a Ray address; valid: auto, HOST:PORT (e.g. 10.0.0.5:6379) or ray://HOST:PORT"
        )
    return t


@dataclass(frozen=True)
class Engine:
    """Where :func:`ordered_map` runs: ``workers`` local processes (1: serial, no Ray) or the Ray cluster at
    ``address`` (then ``workers`` is ignored: the cluster's CPUs are used).

    Used as a context manager it keeps one Ray instance up for several maps (a local start costs seconds)::

        with Engine(workers=2) as eng:
            a = eng.map(f, tasks_a)
            b = eng.map(g, tasks_b)
    """

    workers: int = 1
    address: str | None = None
    _started: list[bool] = field(default_factory=list, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {self.workers!r}")
        cores = os.cpu_count() or 1
        if self.address is None and self.workers > cores:
            raise ValueError(
                f"workers={self.workers} is more than this machine's {cores} CPU cores (local workers run one "
                f"task per core: more only add memory and start-up time); use at most {cores}, or a Ray "
                "cluster's address (--ray-address)"
            )
        if self.address is not None:
            try:
                ray_address(self.address)
            except argparse.ArgumentTypeError as exc:
                raise ValueError(str(exc)) from None

    @property
    def serial(self) -> bool:
        """True when the tasks run in this process (one worker, no cluster)."""
        return self.workers == 1 and self.address is None

    def __enter__(self) -> Engine:
        if not self.serial:
            self._started.append(connect(self.workers, self.address))
        return self

    def __exit__(self, *exc: object) -> None:
        if self._started and self._started.pop():
            _POOLS.clear()
            _import_ray().shutdown()

    def map(
        self,
        fn: Callable[..., R],
        tasks: Iterable[Any],
        *,
        star: bool = False,
        desc: str | None = None,
        progress: bool = True,
        submit_order: Sequence[int] | None = None,
    ) -> list[R]:
        """``[fn(t) for t in tasks]`` (``fn(*t)`` with ``star``) on this engine; see :func:`ordered_map`."""
        return ordered_map(
            fn,
            tasks,
            workers=self.workers,
            address=self.address,
            star=star,
            desc=desc,
            progress=progress,
            submit_order=submit_order,
        )

    def shared_cache(self) -> dict[Any, Any] | SharedCache:
        """A memo for the tasks of this engine: a plain dict when serial, else a
        :class:`road_env.parallel_memo.SharedCache` (call inside ``with engine:``)."""
        if self.serial:
            return {}
        return SharedCache()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--workers N`` and ``--ray-address ADDR`` to a subcommand's parser."""
    parser.add_argument(
        "--workers",
        type=int_at_least(1),
        default=1,
        help="run on N local Ray workers (default 1: serial, in this process); same numbers either way",
    )
    parser.add_argument(
        "--ray-address",
        type=ray_address,
        default=None,
        metavar="ADDR",
        help="run on an existing Ray cluster (auto, HOST:PORT or ray://HOST:PORT); see docs/scaling.md",
    )


def engine_from_args(args: argparse.Namespace) -> Engine:
    """The :class:`Engine` of ``--workers`` / ``--ray-address``."""
    return Engine(workers=args.workers, address=args.ray_address)


def _pinned_call(fn: Callable[..., R], task: Any, star: bool) -> R:
    """Run one task with the numerical libraries on one thread (what every worker does)."""
    from threadpoolctl import threadpool_limits

    torch = sys.modules.get("torch")  # torch keeps its own pool; set it only where torch is already loaded
    before = torch.get_num_threads() if torch is not None else None
    try:
        with threadpool_limits(limits=1):
            if torch is not None:
                torch.set_num_threads(1)
            return fn(*task) if star else fn(task)
    finally:  # the serial loop runs in the caller's process: give it its threads back
        if torch is not None and before is not None:
            torch.set_num_threads(before)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:  # a ValueError: --workers / --ray-address cannot be used in this installation
        raise ValueError(INSTALL_HINT) from None
    return ray


def _check_reachable(address: str) -> None:
    """Fail in seconds, in one line, when nothing listens at ``HOST:PORT`` (Ray itself retries for minutes)."""
    import socket

    host, port = address.removeprefix("ray://").rsplit(":", 1)
    try:
        socket.create_connection((host, int(port)), timeout=5.0).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ValueError(
            f"cannot connect to the Ray cluster at {address!r}: {reason} (is `ray start --head` running there?)"
        ) from None


def connect(workers: int, address: str | None = None) -> bool:
    """Start a local Ray instance of ``workers`` CPUs or join the cluster at ``address`` unless Ray is already
    initialised; returns True when this call connected (the caller then calls ``ray.shutdown()``)."""
    ray = _import_ray()
    if ray.is_initialized():
        return False
    if address not in (None, "auto"):
        _check_reachable(address)
    try:
        if address is None:  # local workers inherit this process's environment (PYTHONPATH included)
            os.environ.update({k: v for k, v in THREAD_VARS.items() if k not in os.environ})
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, configure_logging=False)
        else:  # the cluster's nodes have road-env installed (docs/scaling.md); pin their threads
            ray.init(
                address=address,
                log_to_driver=False,
                runtime_env={"env_vars": THREAD_VARS},
                configure_logging=False,
            )
    except (ConnectionError, RuntimeError, ValueError, TimeoutError) as exc:
        where = (
            "start a local Ray instance" if address is None else f"connect to the Ray cluster at {address!r}"
        )
        detail = " ".join(str(exc).split())[:200]
        raise ValueError(f"cannot {where}: {detail} (start one with `ray start --head`)") from None
    return True


def ordered_map(
    fn: Callable[..., R],
    tasks: Iterable[Any],
    *,
    workers: int = 1,
    address: str | None = None,
    star: bool = False,
    desc: str | None = None,
    progress: bool = True,
    submit_order: Sequence[int] | None = None,
) -> list[R]:
    """``[fn(t) for t in tasks]`` (``fn(*t)`` with ``star``), serially or on Ray, results in task order.

    Parameters
    ----------
    fn
        A module-level function (Ray ships it to the workers by reference: the workers import its module).
    tasks
        The task arguments; each must be picklable.
    workers
        1 (default): a loop in this process, Ray is not imported. ``N > 1``: a local Ray instance of ``N`` CPUs,
        started for this call and shut down after it (unless Ray was already initialised).
    address
        A running Ray cluster (``auto``, ``HOST:PORT``, ``ray://HOST:PORT``); ``workers`` is then ignored.
    star
        Unpack each task as positional arguments.
    desc, progress
        The progress bar's label; ``progress=False`` hides it.
    submit_order
        A permutation of the task indices: the order in which Ray workers pick the tasks up (e.g. the longest
        first, or tasks that need different cached models side by side); the results stay in task order.
        The serial loop ignores it.

    Returns
    -------
    list
        ``fn``'s results, in the order of ``tasks``.

    Raises
    ------
    ValueError
        Bad ``workers`` / ``address`` / ``submit_order``, Ray needed and not installed (``pip install
        road-env[ray]``), or the cluster cannot be reached. A task's own exception is re-raised as itself.
    """
    engine = Engine(workers, address)
    items: Sequence[Any] = list(tasks)
    bar = tqdm(total=len(items), desc=desc, disable=not progress)
    try:
        if engine.serial:
            out = []
            for t in items:  # pinned like a worker, so the sums are the same bit for bit
                out.append(_pinned_call(fn, t, star))
                bar.update(1)
            return out
        order = list(range(len(items))) if submit_order is None else list(submit_order)
        if sorted(order) != list(range(len(items))):
            raise ValueError(f"submit_order must be a permutation of 0..{len(items) - 1}, got {order}")
        with engine:
            return _ray_map(fn, items, star, bar, order, engine)
    finally:
        bar.close()


class _Worker:
    """One Ray worker process (an actor: its per-process state, such as a :class:`SharedCache`'s local copies
    and loaded models, lives as long as the engine)."""

    def run(self, fn: Callable[..., Any], k: int, task: Any, star: bool) -> tuple[int, Any]:
        return k, _pinned_call(fn, task, star)


_POOLS: dict[Any, list[Any]] = {}  # Ray job id -> its worker actors


def _workers(ray: Any, n: int | None) -> list[Any]:
    """The worker actors of the current Ray session: ``n`` of them (None: one per CPU of the cluster)."""
    job = ray.get_runtime_context().get_job_id()
    if job not in _POOLS:
        _POOLS.clear()  # actors of an earlier (shut down) session are gone
        size = n if n is not None else max(1, int(ray.cluster_resources().get("CPU", 1)))
        # locally the pool size is the limit (reserving no CPU leaves them to RLlib in the same session); on a
        # cluster one CPU each spreads the workers over the nodes
        cls = ray.remote(num_cpus=0 if n is not None else 1, max_restarts=0)(_Worker)
        _POOLS[job] = [cls.remote() for _ in range(size)]
    return _POOLS[job]


def _ray_map(
    fn: Callable[..., R], items: Sequence[Any], star: bool, bar: Any, order: list[int], engine: Engine
) -> list[R]:
    """The tasks on a fixed pool of worker actors (not one Ray task each: a task blocked on the shared memo
    would lend its CPU to an extra worker process, which then imports everything again)."""
    ray = _import_ray()
    from ray.util import ActorPool

    pool = ActorPool(_workers(ray, engine.workers if engine.address is None else None))
    fn_ref = ray.put(fn)  # shipped once (a partial may carry trained models), not once per task
    for k in order:
        pool.submit(lambda w, kt: w.run.remote(fn_ref, kt[0], kt[1], star), (k, items[k]))
    results: dict[int, Any] = {}
    try:
        while pool.has_next():
            k, value = pool.get_next_unordered()
            results[k] = value
            bar.update(1)
    except ray.exceptions.RayTaskError as exc:
        cause = getattr(exc, "cause", None)
        raise (cause if isinstance(cause, BaseException) else exc.as_instanceof_cause()) from None
    return [results[k] for k in range(len(items))]
