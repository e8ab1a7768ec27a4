"""A memo shared by the Ray workers of one :class:`road_env.parallel.Engine` (``engine.shared_cache()``).

A task that trains a model several tasks need (``road-env evaluate``: the causal-bound filters, the neural
baselines, ...) stores it under a key; the first worker to miss a key computes it, the others wait for it, so
each model is trained once and every worker uses the same one. The engine hands one out only once Ray is
running, so Ray is imported here without a fallback.
"""

from __future__ import annotations

import time
import uuid
from typing import Any

__all__ = ["SharedCache"]


class _Store:
    """The Ray actor behind :class:`SharedCache`: values by key, and which keys a worker is computing."""

    def __init__(self) -> None:
        self.values: dict[Any, Any] = {}
        self.claimed: set[Any] = set()

    def claim(self, key: Any) -> tuple[str, Any]:
        if key in self.values:
            return "ready", self.values[key]
        if key in self.claimed:
            return "wait", None
        self.claimed.add(key)
        return "yours", None

    def put(self, key: Any, value: Any) -> None:
        self.values[key] = value


_LOCAL: dict[str, dict[Any, Any]] = {}  # per worker process: the values it has already fetched or computed


class SharedCache:
    """A memo shared by the Ray workers of one :class:`Engine`, used like the dict of a ``key not in cache:
    cache[key] = compute()`` memo: the first worker to miss a key computes it, a worker that misses a key
    another one is computing waits for it, and every worker keeps what it has seen. When the computation is a
    pure function of the key (seeded), the values are those of the serial run.
    """

    _POLL_S = 0.05

    def __init__(self) -> None:
        import ray

        self._id = uuid.uuid4().hex
        self._store = ray.remote(num_cpus=0)(_Store).remote()

    def __getstate__(self) -> dict[str, Any]:
        return {"_id": self._id, "_store": self._store}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    @property
    def _local(self) -> dict[Any, Any]:
        return _LOCAL.setdefault(self._id, {})

    def __contains__(self, key: Any) -> bool:
        if key in self._local:
            return True
        import ray

        while True:
            state, value = ray.get(self._store.claim.remote(key))
            if state == "ready":
                self._local[key] = value
                return True
            if state == "yours":
                return False
            time.sleep(self._POLL_S)

    def __getitem__(self, key: Any) -> Any:
        return self._local[key]

    def __setitem__(self, key: Any, value: Any) -> None:
        self._local[key] = value
        import ray

        ray.get(self._store.put.remote(key, value))
