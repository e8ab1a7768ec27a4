"""``road_env/FullCar-v0``: the paper's 7-DOF car over a two-track ISO 8608 road."""

from __future__ import annotations

from typing import ClassVar

from road_env.envs.base import RoadEnv

__all__ = ["FullCarEnv"]


class FullCarEnv(RoadEnv):
    """
    ## Description

    The 7-DOF full car of the paper (four wheels, body heave, roll and pitch; ``docs/physics.md``) drives at constant
    speed over a random two-track ISO 8608 road (left and right tracks coherent like an isotropic surface).
    The road is
    a function of distance: the rear wheels meet what the front wheels met ``wheelbase/v`` seconds earlier.
    The linear model is discretised exactly once (matrix exponential: road linear between samples, forces held
    over a step), so there is no integration error in passive mode.

    The environment serves two uses: a sensor-signal source for road identification (passive mode, the paper's
    setting: observe heave and pitch accelerations, read the true road in ``info["road"]``), and a semi-active
    or active suspension control task.

    ## Action Space

    Depends on ``control``:

    | control | space | meaning |
    |---|---|---|
    | `"passive"` (default) | `Discrete(1)` | the only action, `0`, does nothing (the paper's dampers act) |
    | `"semi_active"` | `Box(-1, 1, (4,))` | damping per corner LF, RF, LR, RR: −1 → 500, +1 → 6000 N·s/m |
    | `"active"` | `Box(-1, 1, (4,))` | actuator force per corner: ±1 → ±3000 N (+ pushes the body up) |

    The boxes are float32 and the mapping is linear.

    Finite out-of-range actions are clipped (they act as the bound); a wrong shape, NaN or ±inf raises
    ``ValueError``.
    Passive mode uses ``Discrete(1)`` because every checker (Gymnasium's and Stable-Baselines3's) accepts it
    without warnings, unlike an empty or zero-width ``Box``.

    Semi-active and active modes keep the discretised passive core (paper dampers, 2845/3340 N·s/m) and add
    corner forces held constant over short intervals (zero-order hold). Active: ``f = 3000 N · a`` over the
    step, exact. Semi-active: the damper difference ``f = −(c_cmd − c_passive) · v_rel`` (``v_rel`` the
    suspension velocity, channel ``susp_vel_*``) is applied on 4 sub-steps of 2.5 ms, each held force equal to
    ``−Δc`` times the *mean* suspension velocity over its sub-step (so each delivers the damper's exact
    impulse; a small linear solve, see :mod:`road_env.envs.plant`). Against ``scipy.integrate.solve_ivp``
    (rtol 1e-9) with the commanded damping held over each step, the largest state error over 2 s (class B, 60
    km/h, dt = 0.01 s) is 0.09 % of the state's peak for displacements and 0.4 % for velocities with random
    commands every step, and 0.6 % / 1.4 % with the softest dampers throughout. The plain explicit form
    (``f = −Δc · v_rel(t_k)`` held over the whole step) errs by 15–25 % of the peak here and is not used. The
    commanded rates all lie in [500, 6000] N·s/m, so the dampers only dissipate.

    ## Observation Space

    A float32 vector of the ``sensors`` channels, in the order given; by default the paper's two inputs:

    | Num | Observation | Unit | Min | Max |
    |-----|-------------|------|-----|-----|
    | 0 | `heave_acc`: body vertical acceleration at the CG | m/s² | -500 | 500 |
    | 1 | `pitch_acc`: body pitch angular acceleration | rad/s² | -500 | 500 |

    Any channel of ``road_env.envs.valid_sensors("full")`` may be chosen: ``roll_acc`` [rad/s²],
    ``body_acc_<c>`` / ``wheel_acc_<c>`` [m/s²], ``body_vel_<c>`` / ``wheel_vel_<c>`` / ``susp_vel_<c>``
    [m/s], ``susp_defl_<c>`` / ``tire_defl_<c>`` [m], ``tire_force_<c>`` (dynamic tire load) [N] for corners
    ``c`` in LF, RF, LR, RR, and ``speed`` [m/s]. Bounds are sensor full-scale ranges (±500 m/s² or rad/s² for
    body accelerations, ±5000 m/s² for wheels, ±50 m/s for velocities, ±2 m for deflections, ±1 MN for tire
    loads, the configured speed range for ``speed``); observations saturate there (on class E at 120 km/h
    every channel's RMS is below 2.6 % of its range). Accelerations at sample k include the control force
    acting at the end of the step that ended at k. With ``sensor_noise > 0`` each vehicle channel gets white
    Gaussian noise of std ``sensor_noise ×`` its stationary RMS on the episode's class and speed
    (:func:`road_env.spectral.channel_rms`, as in :func:`road_env.simulate.simulate`); ``speed`` is
    noise-free.

    ## Rewards

    A ride-comfort / road-holding / travel cost, in every mode (so a passive baseline scores on the same
    scale), evaluated at the end of each step from the clean (noise-free) channels; ``reward = −Σ w_i·term_i``
    and ``info["reward_terms"]`` holds the weighted terms ``w_i·term_i``:

    | term | definition | default weight |
    |---|---|---|
    | `heave_acc` | (heave acceleration / 1 m/s²)² | 1 |
    | `pitch_acc` | (pitch acceleration / 1 rad/s²)² | 0.16 (ISO 2631-1 pitch factor 0.40 m/rad, squared) |
    | `roll_acc` | (roll acceleration / 1 rad/s²)² | 0.397 (ISO 2631-1 roll factor 0.63 m/rad, squared) |
    | `tire_load` | mean over corners of (dynamic tire load / static tire load)² | 10 |
    | `susp_travel` | mean over corners of (suspension deflection / 0.1 m)² | 1 |

    ``reward_weights={"tire_load": 20.0}`` changes a weight. For the passive paper car on class B at 60 km/h
    the mean reward is about −0.75 per step (heave 0.24, pitch 0.06, roll 0.35, tire load 0.11, travel 0.001).

    ## Starting State

    Static equilibrium on the road under the four wheels at t = 0 (``K z = Kt q(0)``, zero velocities), the
    batch simulation's initial state. The road, class and speed are drawn anew in every ``reset``.

    ## Episode End

    * Termination: never (the linear car has no failure state).
    * Truncation: after ``round(duration_s / dt)`` steps (1250 with the defaults). The environment truncates
      itself there, and ``gymnasium.make`` adds ``TimeLimit`` with the registered
      ``max_episode_steps=1250``; for a ``duration_s`` longer than 12.5 s (or a smaller ``dt``) also pass
      ``max_episode_steps=round(duration_s / dt)`` to ``gymnasium.make``.

    ## Arguments

    ```python
    import gymnasium as gym
    import road_env

    env = gym.make("road_env/FullCar-v0", road_class="B", speed_kmh=60.0, dt=0.01, duration_s=12.5,
                   sensors=("heave_acc", "pitch_acc"), sensor_noise=0.0, control="passive", vehicle=None,
                   reward_weights=None, render_mode=None)
    ```

    * ``road_class``: ISO 8608 class ``"A"`` … ``"H"``, or a tuple drawn uniformly per episode.
    * ``speed_kmh``: speed [km/h] in [1, 250], or a ``(low, high)`` range drawn uniformly per episode.
    * ``dt``: step [s] in [1e-4, 0.1]; ``duration_s``: episode length [s] in (0, 3600].
    * ``sensors``: observed channels (see Observation Space).
    * ``sensor_noise``: noise std as a fraction of each channel's RMS in [0, 1].

    The ranges are :data:`road_env.validation.PARAMETER_CONSTRAINTS`, the ones ``road-env simulate`` accepts.
    * ``control``: ``"passive"``, ``"semi_active"`` or ``"active"``.
    * ``vehicle``: a :class:`road_env.vehicle.FullCarParams` (or a dict of its fields); default the paper's
      car. ``"nonlinear"`` or a :class:`road_env.vehicle.NonlinearFullCarParams` drives the nonlinear car
      (measured damper curves, progressive springs, bump and rebound stops, tire lift-off;
      docs/vehicle_nonlinear.md) in every control mode: semi-active scales the measured damper curve between
      its soft (500 N·s/m) and hard (6000 N·s/m) ends, active adds the actuator to the nonlinear damper.
    * ``reward_weights``: weight per reward term (missing terms keep their defaults, see Rewards).
    * ``actuator_lag_s``: with ``control="active"`` on the linear car, the time constant [s] in [0, 1] of a
      first-order lag between the commanded and the acting force of each actuator (0, the default: none); the
      acting forces [N] then follow the velocities in ``info["state"]``.
    * ``render_mode``: ``None``, ``"rgb_array"`` (a 600×400 side view, NumPy only) or ``"human"`` (pygame,
      ``pip install road-env[render]``); ``render_fps = 1/dt``.

    Unknown keywords, classes, channels or modes raise ``ValueError`` listing the valid choices.
    ``reset(options={"road_class": "C", "speed_kmh": 80.0})`` fixes the class and/or speed of one episode.

    ``info`` on reset and every step: ``"road"`` — road elevation under LF, RF, LR, RR now [m]; ``"time"``
    [s]; ``"distance"`` — front-axle position [m]; ``"speed"`` [m/s]; ``"road_class"``; ``"state"`` — z1…z7
    (wheels LF RF LR RR [m], heave [m], roll [rad], pitch [rad]) then their velocities; on steps also
    ``"reward_terms"``. The nonlinear car adds per-corner flags (4 bools) at the new sample: ``"lift_off"``
    (wheel off the ground), ``"jounce_bumper"`` and ``"rebound_stop"`` (suspension on that stop).

    A native vector environment (batched NumPy state, next-step autoreset) is registered as the
    ``vector_entry_point``: ``gymnasium.make_vec("road_env/FullCar-v0", num_envs=1024)``.

    ## Version History

    * v0: initial version.
    """

    MODEL: ClassVar[str | None] = "full"
