"""Native vector environments: ``num_envs`` cars stepped together as one batched NumPy state.

``gymnasium.make_vec(id, num_envs=n)`` uses these (the ids' ``vector_entry_point``). Each sub-environment
keeps its own ``np.random.Generator``, seeded exactly like a single environment's ``np_random``
(``reset(seed=s)`` seeds sub-environment i with ``s + i``; a list gives one seed each) and drawing its
episodes in the same order, so sub-environment i reproduces the single environment reset with the same seed —
roads, speeds, classes and noise; the trajectories agree to floating-point rounding (the batched product sums
in another order). Sub-environments that reset together are sampled together
(:func:`road_env.envs.episodes.sample_batch`: one pass over their spectra and FFTs, each still drawing from its
own generator), written straight into the time-major road buffer (time, corner, sub-environment).

When every sub-environment starts an episode together, their next episodes are drawn and synthesised while
they run (:mod:`road_env.envs.prefetch`): by default on a background worker thread, else (``prefetch="inline"``)
a chunk of sub-environments every few dozen steps on the stepping thread. The autoreset of a 1024-car batch
then costs about a millisecond instead of stalling the loop for the whole synthesis.

While every sub-environment is at the same step and none resets (the usual case), the passive mode steps in
feature-major form — one product ``[Mx Mq0 Mq1] [x; q_k; q_{k+1}]`` with the sub-environments along the
columns — so that every array operation of the step runs along the batch (:meth:`RoadVectorEnv._step_passive`).

Autoreset is Gymnasium's next-step mode (``metadata["autoreset_mode"] = AutoresetMode.NEXT_STEP``): the step
after a sub-environment truncates resets it, ignoring its action, and returns the new episode's first
observation with reward 0 and ``terminated = truncated = False``. ``reset(options={"reset_mask": mask})``
resets only the masked sub-environments.

``info`` holds one array per key over the sub-environments (``"road"`` (n, n_c), ``"time"``, ``"distance"``,
``"speed"``, ``"road_class"`` (object), ``"state"`` (n, n_x), for the nonlinear car the event flags
``"lift_off"``, ``"jounce_bumper"``, ``"rebound_stop"`` (n, n_c), and on steps ``"reward_terms"`` — a dict of
arrays), each with Gymnasium's boolean ``"_<key>"`` mask of the sub-environments that report it
(``reward_terms`` is absent for the sub-environments that were just reset).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from road_env.envs.config import EnvConfig
from road_env.envs.episodes import parse_reset_options, sample_batch
from road_env.envs.plant import Episode, Plant, blas_threads, mm
from road_env.envs.prefetch import PREFETCH_MODES, EpisodePrefetch, prefetch_pool
from road_env.validation import as_seed, check_memory, real_action

__all__ = [
    "PRECISIONS",
    "FullCarVectorEnv",
    "HalfCarVectorEnv",
    "QuarterCarVectorEnv",
    "QuarterToFullCarVectorEnv",
    "RoadVectorEnv",
]

#: Floating-point precisions of the passive step (``precision=``).
PRECISIONS: tuple[str, ...] = ("float64", "float32")


class RoadVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """``num_envs`` independent cars (same settings, own roads) as one batched environment.

    Keywords are the single environments' (see :class:`road_env.envs.FullCarEnv`) plus ``num_envs`` and
    ``max_episode_steps`` (episodes truncate after ``min(max_episode_steps, round(duration_s / dt))`` steps,
    exactly like a single environment under ``gymnasium.make``'s ``TimeLimit``). ``render_mode="rgb_array"``
    renders every sub-environment. ``precision="float32"`` runs the passive step's product (state and outputs)
    in float32 (the semi-active, active and nonlinear modes ignore it): the product takes half the time (the step, without the next episodes' synthesis, about 20 %
    less for 1024 full cars), off the float64 step by < 1e-4 of each channel's RMS (tested; roads and noise
    unchanged, ``info["state"]`` and rewards still float64 arrays); the default ``"float64"`` agrees with the
    single environment to rounding. ``prefetch`` (:data:`road_env.envs.prefetch.PREFETCH_MODES`): how the next
    episodes of a reset of every sub-environment are prepared while the current ones run — ``"thread"`` (the
    default) on a background worker thread, ``"inline"`` a chunk at a time on the stepping thread, ``"off"``
    by the autoreset itself; the episodes are the same, bit for bit, in all three. :meth:`close` stops the
    worker thread.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": 100,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }
    MODEL: ClassVar[str | None] = None

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        precision: str = "float64",
        prefetch: str = "thread",
        **kwargs: Any,
    ) -> None:
        self._check_arguments(num_envs, precision, prefetch, render_mode, kwargs)
        self.config = EnvConfig.from_kwargs(render_mode=render_mode, **kwargs)
        self.plant = p = Plant(self.config)
        self.render_mode = render_mode
        self.num_envs = n = int(num_envs)
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / self.config.dt))}
        check_memory(  # before the batched spaces, which allocate per sub-environment
            f"{n} sub-environments of {p.n_steps + 1} steps",
            8.0
            * 2
            * n
            * (p.n_steps + 1)
            * (p.n_c + p.n_obs),  # the episodes' roads and offsets, and the next ones
            "use fewer sub-environments, a shorter duration_s or a larger dt",
        )
        self.single_observation_space = p.observation_space
        self.observation_space = batch_space(p.observation_space, n)
        self.single_action_space = p.action_space
        self.action_space = batch_space(p.action_space, n)
        self._closed = False
        self.horizon = _horizon(max_episode_steps, p.n_steps)
        self._passive = p.control == "passive"
        self._semi = p.control == "semi_active"
        nx, nc, no = p.n_x, p.n_c, p.n_obs
        self._nx, self._nc, self._no = nx, nc, no
        self._MxT, self._Mq0T, self._Mq1T, self._MfT = p.Mx.T, p.Mq0.T, p.Mq1.T, p.Mf.T
        self._DvT = p.Dv.T
        self._nl = p.nonlinear  # the nonlinear car's time loop, or None
        self._nl_state: Any = None  # its batched state (road_env.vehicle.nonlinear_step.StepState)
        self._nl_start: Any = None  # the state of the sub-environments last reset
        self._init_episode_buffers()
        self._init_fast_path(precision)
        self._cols = np.arange(n)
        self._all = np.ones(n, dtype=bool)
        self._true, self._false = np.ones(n, dtype=bool), np.zeros(n, dtype=bool)  # never handed out: copies
        self._mask_names: dict[int, tuple[list[str], list[tuple[str, str]]]] = {}
        self._k = np.zeros(n, dtype=np.int64)
        self._k_common: int | None = 0  # the common step index, or None when sub-environments differ
        self._speed = np.zeros(n)
        self._class = np.full(n, p.config.road_class[0], dtype=object)  # type: ignore[index]
        self._obs = np.zeros((n, no), dtype=np.float32)
        self._prev_done = np.zeros(n, dtype=bool)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._episodes: list[Episode | None] = [None] * n
        self._started = False
        self._renderer: Any = None
        self._next: EpisodePrefetch | None = None
        self.prefetch = prefetch
        self._pool: Any = None  # the prefetch's worker thread (prefetch="thread"), made when first needed

    def _check_arguments(
        self, num_envs: Any, precision: str, prefetch: str, render_mode: str | None, kwargs: dict[str, Any]
    ) -> None:
        """The vector-only keywords; fixes ``kwargs["model"]`` to :attr:`MODEL` (refusing another model)."""
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {list(PRECISIONS)}, got {precision!r}")
        if prefetch not in PREFETCH_MODES:
            raise ValueError(f"prefetch must be one of {list(PREFETCH_MODES)}, got {prefetch!r}")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if self.MODEL is not None:
            if kwargs.get("model", self.MODEL) != self.MODEL:
                raise ValueError(
                    f"{type(self).__name__} is the {self.MODEL} car; got model={kwargs['model']!r}"
                )
            kwargs["model"] = self.MODEL
        if render_mode == "human":
            raise ValueError(
                "the vector environments render as 'rgb_array' only (one frame per sub-environment)"
            )

    def _init_episode_buffers(self) -> None:
        """Time-major episode data, so that a step's slice is contiguous: road (T+1, n_c, n), observation
        offset (noise, speed) (T+1, n, n_obs), and the next episodes' (prepared while stepping). While every
        sub-environment is at the same step k (the usual case: episodes have equal lengths) a step reads plain
        slices; otherwise it gathers per sub-environment. Noise offsets are stored only if there is noise;
        otherwise the offset is a per-episode constant (the speed for a ``speed`` channel, else zero)."""
        p, n = self.plant, self.num_envs
        T1, no = p.n_steps + 1, p.n_obs
        self._Q = np.zeros((T1, p.n_c, n))  # road (time, corner, sub-environment): Q[k].T is (n, n_c)
        self._Qn = np.zeros_like(self._Q)
        self._noisy = p.config.sensor_noise > 0 and bool(p.phys_sensors)
        self._O = np.zeros((T1, n, no)) if self._noisy else np.zeros((0, n, no))
        self._On = np.zeros_like(self._O)
        self._Of = self._O.reshape(-1, no)
        self._const = np.zeros((n, no))
        self._add_const = p.speed_index is not None

    def _init_fast_path(self, precision: str) -> None:
        """Buffers of the passive fast path (:meth:`_step_passive`), feature-major so that every array op runs
        along the sub-environments: ``[x_{k+1}; y_{k+1}] = [Mq0 Mq1 Mx] [q_k; q_{k+1}; x_k]``. Two buffers of
        rows ``[road (2 n_c); state (n_x); outputs (n_out)]`` take turns: a step reads rows ``[:2 n_c + n_x]``
        of one and its product lands in rows ``[2 n_c:]`` of the other, so the new state is already in place
        for the next step (no copies of the state between steps). ``precision`` applies to the passive linear
        step only (the other modes step in float64)."""
        p, n, nc, nx = self.plant, self.num_envs, self._nc, self._nx
        dtype = np.dtype(precision if self._passive and self._nl is None else "float64")
        self._M = np.hstack([p.Mq0, p.Mq1, p.Mx]).astype(dtype)
        rows = 2 * nc + nx + p.n_out
        self._bufs = (np.zeros((rows, n), dtype), np.zeros((rows, n), dtype))
        # split the step's product into single-thread blocks (while BLAS runs on several threads)
        self._split = True
        self._cur = 0  # the buffer whose state rows hold the state (when self._X is a view of them)
        self._X = self._bufs[0][2 * nc : 2 * nc + nx].T  # a view of its buffer rows (see _step_passive)
        # reward rows of the product → [terms; −cost]: the last row is the reward itself
        self._WrT = np.ascontiguousarray(np.hstack([p.W[:, :-1], -p.W[:, -1:]]).T)
        self._lo, self._hi = p.obs_low[:, None].astype(dtype), p.obs_high[:, None].astype(dtype)

    # ------------------------------------------------------------------ episodes
    def _start(self, idx: np.ndarray, options: dict[str, Any] | None) -> tuple[np.ndarray, np.ndarray]:
        """Draw new episodes for sub-environments ``idx``; returns their initial states and observations.

        Uses the episodes prepared while stepping (:mod:`road_env.envs.prefetch`) when it resets every
        sub-environment without options on the generators they were prepared from; otherwise discards them
        (restoring the generators) and samples here. A start of every sub-environment prepares the next ones.
        """
        p = self.plant
        for i in idx:
            if self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(None)
        full = idx.size == self.num_envs
        pre, self._next = self._next, None
        if pre is not None and full and options is None and pre.matches(self._rngs):
            d = pre.complete()
            self._Q, self._Qn = self._Qn, self._Q
            if self._noisy:
                self._O, self._On = self._On, self._O
            self._speed[:], self._class[:], self._const[:] = d.speed, d.road_class, d.const
            gd, std = d.gd, d.noise_std
        else:
            if pre is not None:
                pre.discard()
            d = sample_batch(p, [self._rngs[i] for i in idx], options, self._Q, idx)
            self._speed[idx], self._class[idx], self._const[idx] = d.speed, d.road_class, d.const
            if self._noisy:
                self._O[:, idx] = d.offset
            gd, std = np.zeros(self.num_envs), np.zeros((self.num_envs, self._no))
            gd[idx], std[idx] = d.gd_n0, d.noise_std
        if self.render_mode is not None:
            for i in idx:
                off = (
                    self._O[:, i].copy()
                    if self._noisy
                    else np.repeat(self._const[i : i + 1], p.n_steps + 1, 0)
                )
                self._episodes[i] = Episode(self._class[i], float(gd[i]), float(self._speed[i]), p.dt,
                                            self._Q[:, :, i].copy(), off, std[i], p.model.wheelbase,
                                            p.rear_left)  # fmt: skip
        q0, q1 = self._Q[0][:, idx].T, self._Q[1][:, idx].T
        if self._nl is not None:  # the nonlinear car: its own static equilibrium and time-loop state
            s0, y0 = self._nl.initial(q0, q1)
            x0 = np.ascontiguousarray(s0.x.T)
            if self._nl_state is None:
                self._nl_state = s0
            else:
                self._nl.put(self._nl_state, idx, s0)
            self._nl_start = s0
        else:
            x0 = p.initial_state(q0)
            y0 = p.outputs(x0, q0, (q1 - q0) / p.dt)
        obs0 = p.clip_obs((y0[:, : self._no] + self._offset_at(0, idx)).astype(np.float32))
        self._X[idx] = x0
        self._k[idx] = 0
        self._split = blas_threads() > 1  # checked once an episode
        if full and self.prefetch != "off":  # every sub-environment starts together: prepare the next ones
            O = self._On if self._noisy else None
            if self.prefetch == "thread" and self._pool is None:
                self._pool = prefetch_pool()
            pool = self._pool if self.prefetch == "thread" else None
            self._next = EpisodePrefetch(p, self._rngs, self._Qn, O, self.horizon, pool)  # type: ignore[arg-type]
        return x0, obs0

    def _offset_at(self, k: int, idx: np.ndarray | slice) -> np.ndarray:
        """What is added to the clean observation at sample ``k`` of sub-environments ``idx``."""
        return self._O[k, idx] if self._noisy else self._const[idx]

    def _sync(self) -> None:
        """Recompute whether every sub-environment is at the same step."""
        k = self._k
        self._k_common = int(k[0]) if (k == k[0]).all() else None

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all (or ``options["reset_mask"]``) sub-environments; ``seed``: None, an int (sub-environment
        i gets ``seed + i``) or one seed per sub-environment. Other options as for the single environment."""
        if self._closed:
            raise RuntimeError("reset() called after close(); make a new environment")
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [as_seed(seed) + i for i in range(n)]  # type: ignore[operator]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(
                    f"seed must be None, an int or {n} seeds (one per sub-environment), got {seed!r}"
                )
            seeds = [as_seed(s) for s in seeds]  # NumPy integers as the single env takes them
        opts = dict(options) if options is not None else None
        mask = np.ones(n, dtype=bool)
        if opts is not None and "reset_mask" in opts:
            mask = opts.pop("reset_mask")
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (n,)):
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},), got {mask!r}")
            if not mask.any():
                raise ValueError("options['reset_mask'] must select at least one sub-environment")
            mask = mask.copy()
        if not self._started and not mask.all():
            raise ValueError("the first reset must reset every sub-environment (no reset_mask)")
        parse_reset_options(opts)  # validate before any random draw
        idx = np.flatnonzero(mask)
        for i in idx:
            if seeds[i] is not None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
        _, obs0 = self._start(idx, opts)
        self._prev_done[idx] = False
        obs = self._obs.copy()  # the last step returned self._obs itself: do not change it in place
        obs[idx] = obs0
        self._obs = obs
        self._sync()
        self._started = True
        info = self._info(mask, None, None)
        return self._obs.copy(), info

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-environment (next-step autoreset for those that ended on the previous step)."""
        if self._closed:
            raise RuntimeError("step() called after close(); make a new environment")
        if not self._started:
            raise RuntimeError("step() called before reset(); call reset() first")
        a = self._checked_actions(actions)
        done = self._prev_done
        kc = self._k_common
        if self._passive and self._nl is None and kc is not None and not np.count_nonzero(done):
            return self._step_passive(kc)
        reset_idx = np.flatnonzero(done)
        if reset_idx.size:
            x0, obs0 = self._start(reset_idx, None)
            self._sync()
        kc = self._k_common
        if kc is not None:  # slices of the time-major episode data
            q0, q1 = self._Q[kc].T, self._Q[kc + 1].T
            off = self._O[kc + 1] if self._noisy else self._const
        else:
            n = self.num_envs
            q0, q1 = self._Q[self._k, :, self._cols], self._Q[self._k + 1, :, self._cols]
            off = self._Of[self._k * n + self._cols + n] if self._noisy else self._const
        X1, Y, nl_state = self._advance(q0, q1, a)
        no = self._no
        obs = (Y[:, :no] + off).astype(np.float32)
        self.plant.clip_obs(obs)
        cost = self.plant.reward(Y[:, no:])
        reward = -cost[:, -1]
        k = self._k + 1
        truncated = k >= self.horizon
        terminated = np.zeros(self.num_envs, dtype=bool)
        road = q1.copy()
        if reset_idx.size:  # next-step autoreset: these return their new episode's first sample
            X1[reset_idx] = x0
            obs[reset_idx] = obs0
            reward[reset_idx] = 0.0
            cost[reset_idx] = 0.0
            truncated[reset_idx] = False
            k[reset_idx] = 0
            road[reset_idx] = self._Q[0][:, reset_idx].T
            if nl_state is not None:
                self._nl.put(nl_state, reset_idx, self._nl_start)  # type: ignore[union-attr]
        if nl_state is not None:
            self._nl_state = nl_state
        self._X = X1
        self._k = k
        if kc is not None:
            self._k_common = kc + 1 if not reset_idx.size else None
        if self._k_common is None:
            self._sync()
        self._obs = obs
        self._prev_done = truncated | terminated
        info = self._info(~done, road, cost)
        if self._next is not None and self._k_common is not None:
            self._next.advance(self._k_common)
        return obs.copy(), reward, terminated, truncated, info

    def _checked_actions(self, actions: Any) -> np.ndarray:
        """Passive: the do-nothing actions, checked; else float64 actions (n, n_c) clipped to [−1, 1]."""
        p, n, nc = self.plant, self.num_envs, self._nc
        if self._passive:
            a = np.asarray(actions)
            if a.shape != (n,) or a.dtype.kind not in "biuf" or np.count_nonzero(a):
                raise ValueError(
                    f"passive mode takes the do-nothing action 0 for each of the {n} sub-environments "
                    f"(shape ({n},)), got {actions!r}"
                )
            return a
        a = real_action(actions)
        if a.shape != (n, nc):
            raise ValueError(
                f"{p.control} actions must have shape ({n}, {nc}) (one value in [-1, 1] per sub-environment "
                f"and corner {p.model.corner_names}), got shape {a.shape}"
            )
        if not np.isfinite(a).all():
            bad = np.argwhere(~np.isfinite(a))[0]
            raise ValueError(
                f"actions must be finite (NaN and ±inf are refused), got {float(a[tuple(bad)])} at "
                f"sub-environment {bad[0]}, corner {p.model.corner_names[bad[1]]}"
            )
        return np.clip(a, -1.0, 1.0)  # out-of-range actions act as the bound

    def _advance(self, q0: np.ndarray, q1: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, Any]:
        """One step of every sub-environment from the roads ``q0``, ``q1`` (n, n_c) with actions ``a``: the new
        states (n, n_x), clean outputs (n, n_out) and, for the nonlinear car, its new time-loop state."""
        p, X, nx = self.plant, self._X, self._nx
        if self._nl is not None:
            nl_state, Y = self._nl.step(self._nl_state, q0, q1, None if self._passive else a)
            return np.ascontiguousarray(nl_state.x.T), Y, nl_state
        if self._semi:
            dc = p.delta_damping(a)
            X1 = p.semi_step(X, dc, p.sub_drive(q0, q1))
            return X1, p.outputs(X1, q1, (q1 - q0) / p.dt, -dc * mm(X1, self._DvT)), None
        Z = mm(X, self._MxT)
        Z += mm(q0, self._Mq0T)
        Z += mm(q1, self._Mq1T)
        if not self._passive:
            Z += mm(p.max_force * a, self._MfT)
        return np.ascontiguousarray(Z[:, :nx]), Z[:, nx:], None

    def _step_passive(self, kc: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """The passive step while every sub-environment is at step ``kc`` and none resets.

        Feature-major: ``[x_{k+1}; y_{k+1}] = [Mq0 Mq1 Mx] [q_k; q_{k+1}; x_k]`` as one product with the
        sub-environments along the columns, from one buffer into the other (``__init__``), so that every
        following array operation (offsets, clipping, squares of the reward channels) runs along them; the
        state stays a transposed view of its buffer rows.
        """
        nx, nc2, no, n = self._nx, 2 * self._nc, self._no, self.num_envs
        src, dst = self._bufs[self._cur], self._bufs[1 - self._cur]
        if self._X.base is not src:  # not the view of src's rows: replaced (a step off this path, unpickling)
            src[nc2 : nc2 + nx] = self._X.T
        Q = self._Q
        src[:nc2] = Q[kc : kc + 2].reshape(nc2, n)  # q_k and q_{k+1}: one contiguous block of Q
        mm(self._M, src[: nc2 + nx], out=dst[nc2:], split=self._split)
        self._cur = 1 - self._cur
        self._X = dst[nc2 : nc2 + nx].T
        obsT = dst[nc2 + nx : nc2 + nx + no]
        if self._noisy:
            obsT += self._O[kc + 1].T
        elif self._add_const:
            obsT += self._const.T
        np.minimum(np.maximum(obsT, self._lo, out=obsT), self._hi, out=obsT)
        obs = obsT.T.astype(np.float32)
        costT = self._WrT @ np.square(dst[nc2 + nx + no :])  # (terms + 1, n); last row: the reward
        k = kc + 1
        self._k += 1
        self._k_common = k
        truncated = (self._true if k >= self.horizon else self._false).copy()
        self._obs = obs
        self._prev_done = truncated.copy()
        info = self._info(self._all, Q[k].T.copy(order="K"), costT, feature_major=True)
        if self._next is not None:
            self._next.advance(k)
        return obs, costT[-1], self._false.copy(), truncated, info

    def _info(
        self,
        mask: np.ndarray,
        road: np.ndarray | None,
        cost: np.ndarray | None,
        feature_major: bool = False,
    ) -> dict[str, Any]:
        """Per-key arrays over the sub-environments (fresh arrays: nothing is shared with the environment).

        On a step (``cost`` given: (n, n_terms + 1), or (n_terms + 1, n) if ``feature_major``) every
        sub-environment reports every key except ``reward_terms``, which only those in ``mask`` (not just
        reset) report; on a reset, ``mask`` marks the sub-environments reset. The boolean masks of one call
        are rows of one allocation (each its own memory)."""
        n = self.num_envs
        k_common = self._k_common
        if k_common is not None:
            t = np.empty(n)
            t.fill(k_common * self.plant.dt)
        else:
            t = self._k * self.plant.dt
        if road is None:
            road = self._Q[self._k, :, self._cols]
        info: dict[str, Any] = {
            "road": road,
            "time": t,
            "distance": self._speed * t,
            "speed": self._speed.copy(),
            "road_class": self._class.copy(),
            # the memory order of the state (a transposed view when passive)
            "state": self._X.astype(np.float64, order="K"),  # a copy (float64 also in float32 precision)
        }
        if self._nl is not None:
            info.update(self._nl.events(self._nl_state))
        names = self._mask_names.get(len(info))
        if names is None:  # the mask keys of these info keys, and of the reward terms (built once)
            terms = self.plant.reward_terms
            pairs = [(name, f"_{name}") for name in terms]
            names = self._mask_names[len(info)] = ([f"_{key}" for key in info], pairs)
        keys, terms = names
        n_masks = len(keys) + (len(terms) + 1 if cost is not None else 0)
        if cost is not None and mask is self._all:  # a step on which no sub-environment was reset
            masks = np.ones((n_masks, n), dtype=bool)
        else:
            masks = np.empty((n_masks, n), dtype=bool)
            masks[: len(keys)] = True if cost is not None else mask
            masks[len(keys) :] = mask
        for j, key in enumerate(keys):
            info[key] = masks[j]
        if cost is not None:
            rows = cost if feature_major else cost.T
            out: dict[str, np.ndarray] = {}
            for j, (name, mask_name) in enumerate(terms):
                out[name] = rows[j]  # views of this step's own cost array
                out[mask_name] = masks[len(keys) + j]
            info["reward_terms"] = out
            info["_reward_terms"] = masks[-1]
        return info

    # ------------------------------------------------------------------ rendering
    def render(self) -> tuple[np.ndarray, ...] | None:
        """One (H, W, 3) uint8 frame per sub-environment (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            warnings.warn(
                "You are calling render method without specifying any render mode; "
                "pass render_mode='rgb_array'",
                stacklevel=2,
            )
            return None
        if not self._started:
            raise RuntimeError("render() needs an episode: call reset() first")
        from road_env.envs.rendering import RoadRenderer

        if self._renderer is None:
            self._renderer = RoadRenderer(self.plant.model, fps=self.metadata["render_fps"])
        dt, T = self.plant.dt, self.plant.n_steps
        frames = []
        for i, ep in enumerate(self._episodes):
            assert ep is not None
            frames.append(self._renderer.draw(self._X[i], ep, self._k[i] * dt, T * dt))
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the prefetch and its worker thread, release the renderer; the environment cannot step or reset
        after."""
        if self._next is not None:
            self._next.discard()
            self._next = None
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._closed = True

    def __getstate__(self) -> dict[str, Any]:
        """A copy without the worker thread (the copy makes its own when it next prefetches). The prefetch is
        finished first, so that no buffer is copied while the worker writes it."""
        if self._next is not None:
            self._next.complete()
        state = self.__dict__.copy()
        state["_pool"] = None
        return state


def _horizon(max_episode_steps: Any, n_steps: int) -> int:
    """Steps before truncation: ``min(max_episode_steps, n_steps)`` (warning when it cuts episodes short)."""
    if max_episode_steps is None:
        return n_steps
    if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer)):
        raise ValueError(f"max_episode_steps must be an integer >= 1 or None, got {max_episode_steps!r}")
    if max_episode_steps < 1:
        raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps!r}")
    if max_episode_steps < n_steps:
        warnings.warn(
            f"max_episode_steps={max_episode_steps} cuts episodes before duration_s/dt = {n_steps} steps; pass "
            f"max_episode_steps={n_steps} to keep the whole duration",
            stacklevel=3,
        )
    return min(n_steps, int(max_episode_steps))


class FullCarVectorEnv(RoadVectorEnv):
    """Native vector version of :class:`road_env.envs.FullCarEnv` (``road_env/FullCar-v0``)."""

    MODEL: ClassVar[str | None] = "full"


class HalfCarVectorEnv(RoadVectorEnv):
    """Native vector version of :class:`road_env.envs.HalfCarEnv` (``road_env/HalfCar-v0``)."""

    MODEL: ClassVar[str | None] = "half"


class QuarterCarVectorEnv(RoadVectorEnv):
    """Native vector version of :class:`road_env.envs.QuarterCarEnv` (``road_env/QuarterCar-v0``)."""

    MODEL: ClassVar[str | None] = "quarter"


class QuarterToFullCarVectorEnv(RoadVectorEnv):
    """Native vector version of :class:`road_env.envs.QuarterToFullCarEnv` (``model=`` keyword)."""

    MODEL: ClassVar[str | None] = None

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        precision: str = "float64",
        model: str = "full",
        **kwargs: Any,
    ) -> None:
        super().__init__(num_envs, max_episode_steps, render_mode, precision, model=model, **kwargs)
