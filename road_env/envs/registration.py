"""Registration of the road_env ids with Gymnasium (done on ``import road_env``)."""

from __future__ import annotations

import gymnasium as gym

__all__ = ["DEFAULT_DT", "DEFAULT_DURATION_S", "ENV_IDS", "PLUGIN_GROUP", "register_envs"]

#: Default step [s] and episode length [s] (the :class:`~road_env.envs.config.EnvConfig` defaults; kept here
#: so that registering the ids on ``import road_env`` imports nothing heavy).
DEFAULT_DT: float = 0.01
DEFAULT_DURATION_S: float = 12.5

#: Registered id → (single-env entry point, native vector entry point).
ENV_IDS: dict[str, tuple[str, str]] = {
    "road_env/FullCar-v0": ("road_env.envs.full_car:FullCarEnv", "road_env.envs.vector:FullCarVectorEnv"),
    "road_env/HalfCar-v0": ("road_env.envs.half_car:HalfCarEnv", "road_env.envs.vector:HalfCarVectorEnv"),
    "road_env/QuarterCar-v0": (
        "road_env.envs.quarter_car:QuarterCarEnv",
        "road_env.envs.vector:QuarterCarVectorEnv",
    ),
    "road_env/QuarterToFullCar-v0": (
        "road_env.envs.family:QuarterToFullCarEnv",
        "road_env.envs.vector:QuarterToFullCarVectorEnv",
    ),
}

#: Entry-point group of packages that register more ids under ``road_env/`` (the agents' task ids: the
#: ``agents`` distribution declares ``agents = "agents.registration:register_envs"``). Each entry is a function
#: of no argument that registers its ids with string entry points, so that loading it imports nothing heavy;
#: ``road_env`` itself never imports those packages.
PLUGIN_GROUP = "road_env.envs"


def register_envs() -> None:
    """Register every id in :data:`ENV_IDS` (idempotent: ids already registered are left alone).

    No ``max_episode_steps`` is registered: the environments truncate themselves after ``round(duration_s /
    dt)`` steps for whatever ``duration_s`` and ``dt`` they are made with, so ``gymnasium.make(...,
    duration_s=30)`` runs 30 s (a registered limit would wrap a ``TimeLimit`` cutting every episode at the
    default 12.5 s). ``gymnasium.make(..., max_episode_steps=N)`` still adds a shorter limit if wanted.
    """
    for env_id, (entry, vector_entry) in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point=entry, vector_entry_point=vector_entry)
    from importlib.metadata import entry_points

    for ep in sorted(entry_points(group=PLUGIN_GROUP), key=lambda e: e.name):
        ep.load()()
