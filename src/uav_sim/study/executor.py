"""Many in-process rollouts on workers, with a progress bar: the one executor of `sweep`, `tune`
(uav_sim.tuning.search) and benchmarks/robustness.py.

Three ways to run `fn` over a list of items, with the same results (a rollout of the in-process
engine is deterministic):

- `workers=1`: here, one after the other;
- `workers=N` (local, the default): N processes forked from this one, so that what the parent
  loaded or compiled before the first call (numba kernels, scenario files read into module
  caches) is theirs without being done again; a worker that dies breaks the pool with an error
  instead of a hang (concurrent.futures);
- `scheduler="tcp://HOST:8786"`: the items go to the workers of a running Dask cluster
  (`distributed.Client(address)`, `submit`, `as_completed`); they import uav_sim themselves, so
  `fn` and the items must pickle by reference (a module-level function, or a functools.partial
  of one). We run no scheduler of our own: `dask scheduler` and `dask worker` do (docs/sweep.md).

`map` keeps the items' order (tune's populations); `unordered` yields each result as it comes
(sweep appends it to its cache at once, so a killed sweep loses only the runs in flight).
"""

from __future__ import annotations

import multiprocessing as mp
import re
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any, Protocol

from uav_sim.config.model import ConfigError

CONNECT_TIMEOUT_S = 10.0  # seconds to reach a Dask scheduler before --scheduler is refused
ADDRESS = re.compile(r"((tcp|tls)://)?(\[[0-9A-Fa-f:]+\]|[A-Za-z0-9_.-]+):[0-9]{1,5}")  # [SCHEME://]HOST:PORT


class Progress(Protocol):
    """What the executor needs of a progress bar (a tqdm bar has it)."""

    def update(self, n: int = 1) -> Any: ...


OnError = Callable[[Any, BaseException], Any]  # (item, exception) -> the result that stands for it


def connect(address: str) -> Any:
    """A distributed.Client on a running scheduler; ConfigError (one line) when it cannot be reached."""
    if not ADDRESS.fullmatch(address):  # a Client made of a bad address fails again on exit, with a traceback
        raise ConfigError("--scheduler", "", f"expected an address such as tcp://HOST:8786, got {address!r}")
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - a dependency of the package
        raise ConfigError("--scheduler", "", f"needs dask[distributed] ({exc})") from None
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        problem = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError("--scheduler", "", f"cannot connect to {address!r}: {problem}") from None


class Rollouts:
    """`fn` over many items on `workers` forked processes, here (workers=1) or on a Dask cluster.

    Use as a context manager (or call close()). `progress.update(1)` is called once per finished
    item. `fn` runs in a worker: it should catch what a single item may raise and return a result
    saying so; `on_error` (unordered only) turns what escapes it, or a worker lost, into a result.
    """

    def __init__(self, fn: Callable[[Any], Any], workers: int = 2, scheduler: str | None = None,
                 progress: Progress | None = None):
        if workers < 1:
            raise ConfigError("--workers", "", f"must be >= 1, got {workers}")
        self.fn, self.workers, self.progress = fn, workers, progress
        self.client = connect(scheduler) if scheduler else None
        self._pool: ProcessPoolExecutor | None = None
        if self.client is None and workers > 1:  # forked at the first submit: after the parent's warm-up
            self._pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("fork"))

    @property
    def where(self) -> str:
        """Where the items run, for a summary line."""
        if self.client is not None:
            return f"Dask scheduler {self.client.scheduler.address}"
        return f"{self.workers} local worker process(es)" if self._pool else "this process"

    def _tick(self) -> None:
        if self.progress is not None:
            self.progress.update(1)

    def map(self, items: Sequence[Any]) -> list[Any]:
        """fn(item) for every item, in the items' order; an exception propagates."""
        out = []
        if self.client is not None:
            futures = [self.client.submit(self.fn, item, pure=False) for item in items]
            for fut in futures:
                out.append(fut.result())
                self._tick()
            return out
        results = self._pool.map(self.fn, items) if self._pool else map(self.fn, items)
        for r in results:
            out.append(r)
            self._tick()
        return out

    def unordered(self, items: Sequence[Any], on_error: OnError | None = None) -> Iterator[tuple[int, Any]]:
        """(index into items, fn(item)) as each finishes. Without on_error an exception propagates."""
        if self.client is not None:
            yield from self._dask_unordered(items, on_error)
            return
        if self._pool is None:
            for i, item in enumerate(items):
                yield i, self._guarded(item, on_error)
                self._tick()
            return
        index: dict[Future, int] = {self._pool.submit(self.fn, item): i for i, item in enumerate(items)}
        for fut in as_completed(index):
            i = index.pop(fut)
            yield i, self._outcome(items[i], fut, on_error)
            self._tick()

    def _guarded(self, item: Any, on_error: OnError | None) -> Any:
        try:
            return self.fn(item)
        except Exception as exc:
            if on_error is None:
                raise
            return on_error(item, exc)

    @staticmethod
    def _outcome(item: Any, fut: Any, on_error: OnError | None) -> Any:
        try:
            return fut.result()
        except Exception as exc:  # the item's own error, or a worker lost
            if on_error is None:
                raise
            return on_error(item, exc)

    def _dask_unordered(self, items: Sequence[Any], on_error: OnError | None) -> Iterator[tuple[int, Any]]:
        from distributed import as_completed as dask_completed

        futures: list[Any] = [self.client.submit(self.fn, item, pure=False) for item in items]
        index = {fut.key: i for i, fut in enumerate(futures)}
        for fut in dask_completed(futures, loop=self.client.loop):
            i = index[fut.key]
            yield i, self._outcome(items[i], fut, on_error)
            futures[i] = None  # the cluster may forget a result once it has been read
            self._tick()

    def close(self, cancel: bool = False) -> None:
        """Stop the local workers (cancel: drop what has not started) and leave the Dask cluster."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=cancel)
            self._pool = None
        if self.client is not None:
            self.client.close()
            self.client = None

    def __enter__(self) -> Rollouts:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        self.close(cancel=exc_type is not None)
