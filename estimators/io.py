"""Save files for estimators: one atomic write, one validated read.

Every estimator file is a single ``torch.save`` archive holding only plain data — a dict with tensors, strings
and ints — so it loads with ``torch.load(..., weights_only=True)`` and never unpickles an arbitrary object:

``{"format": "road_env.estimator", "format_version": 1, "kind": <class name>, "package_version": <road_env
version>, "meta_json": <JSON string>, "tensors": {name: Tensor}}``

``meta_json`` holds the estimator's constructor settings and its fitted scalar state; ``tensors`` holds
network weights and array statistics (float64, so a load reproduces predictions bitwise).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

import torch

import road_env
from road_env.atomic import atomic_write as _atomic_write

__all__ = [
    "FILE_FORMAT",
    "FORMAT_VERSION",
    "atomic_write",
    "checkpoint_kind",
    "load_checkpoint",
    "load_estimator",
    "save_checkpoint",
]

FILE_FORMAT = "road_env.estimator"
FORMAT_VERSION = 1
_TOP_LEVEL_KEYS = ("format", "format_version", "kind", "package_version", "meta_json", "tensors")


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[bytes]], None]) -> Path:
    """Write ``path`` atomically (see :mod:`road_env.atomic`); its folder must exist. Returns the path."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise FileNotFoundError(f"cannot save to {path}: directory {directory} does not exist")
    return _atomic_write(path, write)


def _major(version: str) -> str:
    return str(version).split(".", 1)[0]


def save_checkpoint(
    path: str | os.PathLike[str],
    *,
    kind: str,
    meta: Mapping[str, Any],
    tensors: Mapping[str, torch.Tensor],
) -> Path:
    """Atomically write an estimator file (see the module docstring for the layout).

    Parameters
    ----------
    path
        Destination file (conventionally ``*.pt``).
    kind
        Estimator class name; :func:`load_checkpoint` refuses a file of another kind.
    meta
        JSON-serialisable settings and scalar state. Floats are written with ``repr`` precision, so they
        round-trip exactly.
    tensors
        Named tensors (weights, statistics); saved detached, contiguous and on the CPU.
    """
    try:
        meta_json = json.dumps(dict(meta), allow_nan=False, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"cannot save {kind} to {path}: metadata is not plain finite JSON ({exc})") from exc
    payload = {
        "format": FILE_FORMAT,
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "package_version": road_env.__version__,
        "meta_json": meta_json,
        "tensors": {name: t.detach().cpu().contiguous().clone() for name, t in tensors.items()},
    }
    return atomic_write(path, lambda f: torch.save(payload, f))


def load_checkpoint(
    path: str | os.PathLike[str],
    *,
    kind: str,
    required_meta: tuple[str, ...] = (),
    required_tensors: tuple[str, ...] = (),
) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """Read and validate an estimator file written by :func:`save_checkpoint`.

    Parameters
    ----------
    path
        File to read.
    kind
        Expected estimator class name.
    required_meta, required_tensors
        Keys that must be present in the metadata and in the tensors.

    Returns
    -------
    meta, tensors
        The decoded metadata dict and the tensors.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If the file is not a readable estimator file (corrupt, truncated, a pickled object), has another
        format version, was written by an incompatible ``road_env`` major version, holds another estimator
        kind, or lacks a required key. The message names the file and the problem.
    """
    path = Path(path)
    payload = _read_payload(path)
    missing = [k for k in _TOP_LEVEL_KEYS if k not in payload]
    if missing:
        raise ValueError(f"{path} is missing the entries {missing}")
    version = payload["format_version"]
    if version != FORMAT_VERSION:
        raise ValueError(
            f"{path} has file format version {version!r}; this road_env {road_env.__version__} reads "
            f"version {FORMAT_VERSION} only"
        )
    saved_pkg = str(payload["package_version"])
    if _major(saved_pkg) != _major(road_env.__version__):
        raise ValueError(
            f"{path} was written by road_env {saved_pkg}, whose major version is incompatible with the "
            f"installed road_env {road_env.__version__}"
        )
    if payload["kind"] != kind:
        raise ValueError(f"{path} holds a {payload['kind']!r}, not a {kind!r}")
    try:
        meta = json.loads(payload["meta_json"])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path} has unreadable metadata: {exc}") from exc
    tensors = payload["tensors"]
    if not isinstance(meta, dict) or not isinstance(tensors, dict):
        raise ValueError(f"{path} has malformed metadata or tensors")
    if not all(isinstance(t, torch.Tensor) for t in tensors.values()):
        raise ValueError(f"{path}: every stored tensor entry must be a tensor")
    missing_meta = [k for k in required_meta if k not in meta]
    missing_tensors = [k for k in required_tensors if k not in tensors]
    if missing_meta or missing_tensors:
        raise ValueError(f"{path} is missing metadata {missing_meta} and/or tensors {missing_tensors}")
    return meta, tensors


#: Estimator classes :func:`load_estimator` can read, by the ``kind`` stored in the file: (module, class name).
ESTIMATOR_KINDS: dict[str, tuple[str, str]] = {
    "ARXEstimator": ("estimators.arx", "ARXEstimator"),
    "BPEstimator": ("estimators.bp", "BPEstimator"),
    "NARXEstimator": ("estimators.narx", "NARXEstimator"),
    "WienerEstimator": ("estimators.window", "WienerEstimator"),
}


def checkpoint_kind(path: str | os.PathLike[str]) -> str:
    """The estimator kind (class name) stored in an estimator file, after checking its header.

    Raises ``FileNotFoundError`` or ``ValueError`` (not an estimator file, other format version) like
    :func:`load_checkpoint`.
    """
    payload = _read_payload(Path(path))
    if "kind" not in payload:
        raise ValueError(f"{path} is not a road_env estimator file (no {FILE_FORMAT!r} header)")
    return str(payload["kind"])


def _read_payload(path: Path) -> dict[str, Any]:
    """The raw dict of an estimator file (tensors and plain types only: ``weights_only=True``)."""
    if not path.is_file():
        raise FileNotFoundError(f"estimator file {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several unrelated types for corrupt archives
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]  # torch's messages run long
        raise ValueError(
            f"{path} is not a readable road_env estimator file (corrupt or truncated?): {first}"
        ) from exc
    if not isinstance(payload, dict) or payload.get("format") != FILE_FORMAT:
        raise ValueError(f"{path} is not a road_env estimator file (no {FILE_FORMAT!r} header)")
    return payload


def load_estimator(path: str | os.PathLike[str]) -> Any:
    """Load any saved estimator, dispatching on the ``kind`` stored in the file (see :data:`ESTIMATOR_KINDS`).

    Raises ``FileNotFoundError`` if the file does not exist and ``ValueError`` (one line, naming the file) if
    it is not a valid estimator file or holds a kind this road_env cannot load.
    """
    import importlib

    kind = checkpoint_kind(path)
    if kind not in ESTIMATOR_KINDS:
        raise ValueError(
            f"{path} holds a {kind!r}, which cannot be loaded from a file; loadable kinds: "
            f"{sorted(ESTIMATOR_KINDS)}"
        )
    module, name = ESTIMATOR_KINDS[kind]
    cls = getattr(importlib.import_module(module), name)
    return cls.load(path)
