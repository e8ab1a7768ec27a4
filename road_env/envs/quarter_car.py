"""``road_env/QuarterCar-v0``: the two-mass quarter car over an ISO 8608 track."""

from __future__ import annotations

from typing import ClassVar

from road_env.envs.base import RoadEnv

__all__ = ["QuarterCarEnv"]


class QuarterCarEnv(RoadEnv):
    """
    ## Description

    A quarter car — the front-left corner of the paper's car with its static share of the sprung mass, ``m·b /
    (2(a+b))`` ≈ 228 kg, on the corner's suspension over a 25 kg wheel — drives at constant speed over a
    random ISO 8608 road. The linear model is discretised exactly (matrix exponential).

    ## Action Space

    | control | space | meaning |
    |---|---|---|
    | `"passive"` (default) | `Discrete(1)` | the only action, `0`, does nothing |
    | `"semi_active"` | `Box(-1, 1, (1,), float32)` | damping: −1 → 500, +1 → 6000 N·s/m, linear |
    | `"active"` | `Box(-1, 1, (1,), float32)` | actuator force: ±1 → ±3000 N (positive pushes the body up) |

    Finite out-of-range actions are clipped (they act as the bound); a wrong shape, NaN or ±inf raises
    ``ValueError``. The control force acts on
    the fixed passive core as for the full car (see :class:`road_env.envs.FullCarEnv`).

    ## Observation Space

    A float32 vector of the ``sensors`` channels in order; by default:

    | Num | Observation | Unit | Min | Max |
    |-----|-------------|------|-----|-----|
    | 0 | `heave_acc`: body (sprung-mass) acceleration | m/s² | -500 | 500 |

    Other channels (``road_env.envs.valid_sensors("quarter")``): ``body_acc``, ``wheel_acc`` [m/s²],
    ``body_vel``, ``wheel_vel``, ``susp_vel`` [m/s], ``susp_defl``, ``tire_defl`` [m], ``tire_force`` [N] and
    ``speed`` [m/s]; bounds and noise as for the full car.

    ## Rewards

    ``reward = −Σ w_i·term_i`` with terms ``heave_acc`` (/1 m/s²)², ``tire_load`` ((dynamic / static tire
    load)²) and ``susp_travel`` ((deflection / 0.1 m)²), reported in ``info["reward_terms"]``; in every mode.
    Default weights 1, 10, 1 (see :class:`road_env.envs.FullCarEnv`). Passive, class B, 60 km/h: about −0.94
    per step.

    ## Starting State

    Static equilibrium on the road at t = 0, zero velocities.

    ## Episode End

    Never terminates; truncates after ``round(duration_s / dt)`` steps (1250 by default; see
    :class:`road_env.envs.FullCarEnv` for ``max_episode_steps`` with other durations).

    ## Arguments

    ```python
    env = gym.make("road_env/QuarterCar-v0", road_class="B", speed_kmh=60.0, dt=0.01, duration_s=12.5,
                   sensors=("heave_acc",), sensor_noise=0.0, control="passive", vehicle=None,
                   reward_weights=None, render_mode=None)
    ```

    As for the full car (``vehicle="nonlinear"`` or a :class:`road_env.vehicle.NonlinearQuarterCarParams` or
    :class:`road_env.vehicle.NonlinearFullCarParams` for the nonlinear car); ``vehicle`` is a
    :class:`road_env.vehicle.QuarterCarParams` or a
    :class:`road_env.vehicle.FullCarParams` whose front-left corner is taken (or a dict of
    ``QuarterCarParams`` fields).

    ``info``: ``"road"`` — road under the wheel (shape (1,)) [m]; ``"time"`` [s]; ``"distance"`` [m];
    ``"speed"`` [m/s]; ``"road_class"``; ``"state"`` — wheel, body [m], then their velocities; on steps
    ``"reward_terms"``.

    ## Version History

    * v0: initial version.
    """

    MODEL: ClassVar[str | None] = "quarter"
