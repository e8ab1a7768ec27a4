"""Policy files: where they are, how they are saved and loaded, and their JSON sidecars.

A policy is a ``.zip`` (an SB3 model, or an RLlib module written by :func:`agents.rllib.train_rllib`) next to a
JSON sidecar of the same stem: the command, seed, algorithm and task keywords it was trained with. Every file is
written atomically (:mod:`road_env.atomic`).

* :data:`POLICY_DIR` — the default policies shipped in the package (``agents/policies``);
* :data:`RESEARCH_POLICY_DIR` — the research seeds of the active-preview table (``research/policies/active`` of
  the source checkout; not in the wheel), :func:`research_policy_dir` checks it is there.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from road_env.atomic import atomic_path

__all__ = [
    "ALGOS",
    "POLICY_DIR",
    "RESEARCH_POLICY_DIR",
    "RLlibPolicy",
    "algo_class",
    "atomic_save",
    "load_policy",
    "policy_info",
    "research_policy_dir",
    "write_sidecar",
]

ALGOS = ("sac", "ppo")
RLLIB_INSTALL = "RLlib is not installed: pip install road-env[ray]"
POLICY_DIR = Path(__file__).resolve().with_name("policies")
RESEARCH_POLICY_DIR = Path(__file__).resolve().parents[1] / "research" / "policies" / "active"


def research_policy_dir(path: str | os.PathLike[str] | None = None) -> Path:
    """``path`` (default :data:`RESEARCH_POLICY_DIR`) if it holds policies, else a one-line ``ValueError``."""
    folder = Path(path) if path is not None else RESEARCH_POLICY_DIR
    if not folder.is_dir() or not any(folder.glob("*.zip")):
        raise ValueError(
            f"no research policies in {folder}: they are in the source checkout (research/policies/active), "
            "not in the wheel; run from a clone of the repository or pass --policy-dir"
        )
    return folder


def algo_class(algo: str) -> Any:
    """The SB3 class of ``algo`` in :data:`ALGOS`."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {ALGOS}")
    from stable_baselines3 import PPO, SAC

    return {"sac": SAC, "ppo": PPO}[algo]


def atomic_save(save: Callable[[str], Any], path: Path) -> None:
    """Call ``save(tmp)`` on a temporary path in the same folder, then rename it to ``path`` (atomic)."""
    with atomic_path(path, suffix=path.suffix) as tmp:
        save(str(tmp))


def write_sidecar(policy: str | os.PathLike[str], record: dict[str, Any]) -> Path:
    """Write ``record`` as the JSON sidecar of ``policy`` (atomically); returns its path."""
    side = Path(policy).with_suffix(".json")
    atomic_save(lambda p: Path(p).write_text(json.dumps(record, indent=2, default=str) + "\n"), side)
    return side


def policy_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The JSON sidecar of a saved policy (empty, with a warning, when there is none)."""
    side = Path(path).with_suffix(".json")
    if not side.exists():
        warnings.warn(f"{side} missing: policy settings (algo, residual controller) unknown", stacklevel=2)
        return {}
    return json.loads(side.read_text())


def load_policy(path: str | os.PathLike[str], algo: str | None = None) -> Any:
    """Load a saved SB3 policy (algorithm from the JSON sidecar when not given), or an RLlib one (sidecar
    ``"backend": "rllib"``) as :class:`RLlibPolicy`."""
    path = Path(path)
    side = path.with_suffix(".json")
    info = json.loads(side.read_text()) if side.exists() else {}
    if info.get("backend") == "rllib":  # trained by `train-agent --backend rllib`
        return RLlibPolicy.load(path)
    return algo_class(algo or info.get("algo", "sac")).load(path, device="cpu")


class RLlibPolicy:
    """A saved RLlib policy with SB3's ``predict(obs, deterministic=True) -> (action, None)``.

    The network's deterministic action (the mean; for SAC the squashed mean) is clipped to [-1, 1] and mapped
    onto the action space's bounds, as RLlib's own env runners do (``normalize_actions``).
    """

    def __init__(self, module: Any, low: np.ndarray, high: np.ndarray) -> None:
        self.module, self.low, self.high = module, low, high
        self.dist_cls = module.get_inference_action_dist_cls()

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> RLlibPolicy:
        """Load the ``.zip`` written by :func:`train_rllib` (no Ray instance is started)."""
        try:
            from ray.rllib.core.rl_module.rl_module import RLModule
        except ImportError:
            raise ValueError(RLLIB_INSTALL) from None
        with tempfile.TemporaryDirectory() as tmp:
            shutil.unpack_archive(str(path), tmp, "zip")
            module = RLModule.from_checkpoint(tmp)
        space = module.action_space
        return cls(module, np.asarray(space.low, np.float64), np.asarray(space.high, np.float64))

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        import torch

        with torch.no_grad():
            batch = {"obs": torch.as_tensor(np.asarray(obs, np.float32)[None])}
            logits = self.module.forward_inference(batch)["action_dist_inputs"]
            dist = self.dist_cls.from_logits(logits)
            a = (dist.to_deterministic() if deterministic else dist).sample()[0].numpy()
        a = np.clip(a.astype(np.float64), -1.0, 1.0)
        return (self.low + (a + 1.0) * (self.high - self.low) / 2.0).astype(np.float32), None
