"""Stepping the nonlinear car in the environments (``vehicle="nonlinear"`` or a nonlinear parameter set).

The time loop is :class:`~road_env.vehicle.nonlinear_step.NonlinearDiscrete`, the batch simulation's own, on
the episode's road; this module maps the environments' actions onto it and its outputs onto the plant's output
rows (observed channels in sensor order, then the reward channels). Both front doors use it — the single
environment with a batch of one — so the vector environment equals the single one.

Control on top of the nonlinear damper:

* **semi-active** — a continuously variable damper. The action sets the damper's equivalent rate between the
  soft and the hard end of :data:`~road_env.envs.config.SEMI_ACTIVE_DAMPING` (−1 → 500, +1 → 6000 N·s/m per
  damper, linear in between, as on the linear car), and the damper follows the measured force–velocity curve
  scaled to that rate: ``F_cmd(v) = (c_cmd / c_passive)·F(v)``. The soft and hard curves are the measured
  curve scaled to 500 and 6000 N·s/m, and the command moves between them — how a CDC valve shifts a damper's
  characteristic, keeping its digressive, asymmetric shape (one measured curve is all the data there is; a
  real valve's soft and hard curves differ somewhat in shape too). With the damper table switched off, the
  commanded damper is linear, ``c_cmd·v``.
* **active** — an actuator force ``F_max·a`` per corner in parallel with the passive nonlinear damper, held
  over the step (it enters the time loop exactly).

Events (``info``): per corner, whether at the new sample the wheel is off the ground (``"lift_off"``) and the
suspension is on its jounce bumper or rebound stop (``"jounce_bumper"``, ``"rebound_stop"``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from road_env.vehicle import NonlinearModel
from road_env.vehicle.nonlinear_step import EVENT_NAMES, NonlinearDiscrete, StepState

__all__ = ["EVENT_NAMES", "NonlinearPlant"]


class NonlinearPlant:
    """The nonlinear time loop of one environment's plant (batches laid out ``(N, ...)``).

    ``dt`` [s]; ``sensors`` the observed channels (``"speed"`` rows are zero); ``channels`` the plant's output
    channels without ``"speed"`` (the observed vehicle channels, then the reward channels); ``control`` one of
    :data:`~road_env.envs.config.CONTROL_MODES`; ``c_passive`` (n_c,) the passive damping rates [N·s/m];
    ``damping`` maps clipped semi-active actions (N, n_c) to commanded rates [N·s/m]; ``max_force`` (n_c,) the
    actuator force of action 1 [N].
    """

    def __init__(
        self,
        model: NonlinearModel,
        dt: float,
        sensors: Sequence[str],
        channels: Sequence[str],
        control: str,
        c_passive: np.ndarray,
        damping: Callable[[np.ndarray], np.ndarray],
        max_force: np.ndarray,
    ) -> None:
        self.model = model
        self.dt, self.control = dt, control
        self.c_passive, self.damping, self.max_force = c_passive, damping, max_force
        self.stepper = NonlinearDiscrete(model, dt, tuple(channels), control == "semi_active")
        j = 0
        rows = []
        for c in sensors:  # plant output row → stepper channel (−1: the speed row, zero)
            rows.append(-1 if c == "speed" else j)
            j += c != "speed"
        rows += list(range(j, len(channels)))
        self._rows = np.array(rows)
        self._speed_rows = self._rows < 0

    def _outputs(self, s: StepState, q: np.ndarray, qd: np.ndarray, f_act: np.ndarray | None) -> np.ndarray:
        """Clean output rows (N, n_out) of the plant for the stepper state ``s``; ``q``, ``qd`` (n_c, N)."""
        y = self.stepper.outputs(s, q, qd, f_act)[np.maximum(self._rows, 0)]
        y[self._speed_rows] = 0.0
        return y.T

    def initial(self, q0: np.ndarray, q1: np.ndarray) -> tuple[StepState, np.ndarray]:
        """Static equilibrium on the roads ``q0`` (N, n_c) and the outputs there (N, n_out), with the road
        slope of the first step (``q1`` the next sample) and no actuator force, as the linear plant."""
        q0c, qd = q0.T, ((q1 - q0) / self.dt).T
        s = self.stepper.initial(np.ascontiguousarray(q0c), np.ascontiguousarray(qd))
        return s, self._outputs(s, q0c, qd, None)

    def step(
        self, s: StepState, q0: np.ndarray, q1: np.ndarray, action: np.ndarray | None
    ) -> tuple[StepState, np.ndarray]:
        """One step for clipped ``action`` (N, n_c) (None in passive mode): new state and outputs (N, n_out)."""
        kappa = f_act = None
        if action is not None and self.control == "semi_active":
            kappa = (self.damping(action) / self.c_passive).T  # (c_cmd / c_passive) scales the damper curve
        elif action is not None:
            f_act = (self.max_force * action).T
        q0c, q1c = np.ascontiguousarray(q0.T), np.ascontiguousarray(q1.T)
        s = self.stepper.step(s, q0c, q1c, kappa, f_act)
        return s, self._outputs(s, q1c, (q1c - q0c) / self.dt, f_act)

    def events(self, s: StepState) -> dict[str, np.ndarray]:
        """Per-corner event flags at the state ``s``, each (N, n_c) bool (see the module docstring)."""
        flags = self.stepper.events(s)
        return {name: flags[i].T.copy() for i, name in enumerate(EVENT_NAMES)}

    @staticmethod
    def put(s: StepState, idx: np.ndarray, new: StepState) -> None:
        """Write the batch ``new`` into columns ``idx`` of the batch ``s`` (in place)."""
        for name in ("x", "f", "u", "f_c", "f_w"):
            getattr(s, name)[:, idx] = getattr(new, name)
