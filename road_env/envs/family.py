"""``road_env/QuarterToFullCar-v0``: the model family, one id with a ``model`` keyword."""

from __future__ import annotations

from typing import Any, ClassVar

from road_env.envs.base import RoadEnv

__all__ = ["QuarterToFullCarEnv"]


class QuarterToFullCarEnv(RoadEnv):
    """
    ## Description

    The road_env model family behind one id: ``model="quarter"`` (:class:`road_env.envs.QuarterCarEnv`),
    ``"half"`` (:class:`road_env.envs.HalfCarEnv`) or ``"full"`` (:class:`road_env.envs.FullCarEnv`, the
    default). Everything else — spaces, rewards, ``info`` — is that model's; see its documentation. Useful for
    curricula and model sweeps that keep one id.

    ## Action Space

    ``Discrete(1)`` in passive mode, else ``Box(-1, 1, (n_corners,), float32)`` with n_corners 1 / 2 / 4.

    ## Observation Space

    The chosen ``sensors`` (float32); default heave and pitch acceleration (quarter car: heave acceleration).

    ## Rewards

    The model's comfort / road-holding / travel cost (terms in ``info["reward_terms"]``).

    ## Starting State

    Static equilibrium on the road at t = 0.

    ## Episode End

    Never terminates; truncates after ``round(duration_s / dt)`` steps (1250 by default).

    ## Arguments

    ``gym.make("road_env/QuarterToFullCar-v0", model="half", ...)``: ``model`` plus every keyword of the
    individual environments. An unknown model raises ``ValueError`` listing the three.

    ## Version History

    * v0: initial version.
    """

    MODEL: ClassVar[str | None] = None

    def __init__(self, render_mode: str | None = None, model: str = "full", **kwargs: Any) -> None:
        super().__init__(render_mode=render_mode, model=model, **kwargs)
