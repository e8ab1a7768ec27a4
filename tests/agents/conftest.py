"""Session-scoped trained models of tests/agents: each short training runs once per session."""

from __future__ import annotations

import pytest

SHORT_ENV = {"duration_s": 0.5}
SAC_OVER = {"learning_starts": 50, "batch_size": 32}
PPO_OVER = {"n_steps": 64, "batch_size": 32}


@pytest.fixture(scope="session")
def semi_active_policies(tmp_path_factory):
    """(algo, road) → (policy path, sidecar record) of two short semi-active trainings."""
    from agents.train import train_agent

    out = {}
    folder = tmp_path_factory.mktemp("semi_active_policies")
    for algo, road in (("sac", "estimated"), ("ppo", "true")):
        path = folder / f"{algo}.zip"
        rec = train_agent(path, road=road, algo=algo, seed=1, timesteps=128, progress=False, env_kwargs=SHORT_ENV,
                          overrides=SAC_OVER if algo == "sac" else PPO_OVER)  # fmt: skip
        out[algo, road] = (path, rec)
    return out


@pytest.fixture(scope="session")
def active_policy(tmp_path_factory):
    """(policy path, sidecar record) of a short active-preview SAC training with the true-road preview."""
    from agents.train import train_agent

    path = tmp_path_factory.mktemp("active_policy") / "sac_active.zip"
    rec = train_agent(path, task="active-preview", road="true", seed=2, timesteps=120, progress=False,
                      overrides={"learning_starts": 40, "batch_size": 16}, env_kwargs=SHORT_ENV)  # fmt: skip
    return path, rec
