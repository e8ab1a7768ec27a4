"""Batch simulation: many records of a car over ISO 8608 roads at once (vectorised over records).

The physics is the exact discretisation of :mod:`road_env.vehicle` (matrix exponential, road linear between
samples). The environments step the same :class:`~road_env.vehicle.DiscreteStateSpace` with the same road
(:func:`sample_wheel_roads`) and initial state (:func:`initial_state`), so both front doors give the same
physics.

Roads for a constant-speed record are synthesised directly at the wheels' sample positions (spacing ``v·dt``,
:mod:`road_env.road.wheels`): each bin gets the ISO power of its cell, right track = γ·left + √(1−γ²)·independent,
the rear wheels' wheelbase offset an exact fractional delay in the frequency domain. The road is periodic, which
the response uses: :mod:`road_env.spectral_sim` computes the recursion's periodic solution in the frequency domain
and adds the free transient from the static equilibrium at t = 0, which equals stepping the recursion (to 1e-13
of each channel's peak) without a time loop. Where the model has no well-conditioned modal form the records are
stepped in time instead (:func:`_run`). Records are processed in chunks small enough for the L2 cache.

Random draws from the ``seed`` generator: the roads of all records in record order, then one key for the sensor
noise (:func:`road_env.road.gaussian.derived_generator`), drawn whatever the noise level. A one-record call thus
draws exactly as an environment episode with the same seed, class and speed.

Every array of a :class:`SimulationResult` is indexed (record, time, channel) with time as the contiguous axis
(a view of a channel-major buffer): ``res.road[r, :, c]`` is a contiguous signal.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from road_env.road import DEFAULT_BAND, ISO_CLASSES, RoadProfile, as_road_profile, gd_n0, validate_band
from road_env.road.gaussian import derived_generator, standard_normals
from road_env.road.synthesis_work import synthesis_work
from road_env.road.wheels import (
    WheelGeometry,
    corner_roads,
    grouped_uniforms,
    profile_fit,
    profile_wheel_roads,
    road_spectra,
)
from road_env.spectral import channel_rms
from road_env.spectral_sim import LinearResponse
from road_env.validation import check_memory, check_param, kmh_to_m_s
from road_env.vehicle import (
    DiscreteStateSpace,
    FullCarParams,
    HalfCarParams,
    NonlinearFullCarParams,
    NonlinearHalfCarParams,
    NonlinearQuarterCarParams,
    QuarterCarParams,
    SecondOrderModel,
    as_nonlinear,
    build_model,
    discretize,
    sensor_channels,
    state_space,
)
from road_env.vehicle.nonlinear_run import run_records, worker_count
from road_env.vehicle.nonlinear_step import EVENT_NAMES, NonlinearDiscrete


def n_tracks_of(model: SecondOrderModel) -> int:
    """Number of road tracks a model drives on (2 for the full car, else 1)."""
    return 2 if model.name == "full" else 1


def sample_wheel_roads(
    model: SecondOrderModel,
    gd: np.ndarray,
    speed: np.ndarray,
    n_samples: int,
    dt: float,
    rng: np.random.Generator | Sequence[np.random.Generator],
    band: Sequence[float] = DEFAULT_BAND,
) -> np.ndarray:
    """Random ISO 8608 road under each corner at ``t_k = k·dt``, time-major: (n_samples, n_records, n_c) [m].

    ``gd`` (n_records,) Gd(n0) [m³] and ``speed`` (n_records,) [m/s] per record; the front axle is at distance
    ``v·t``. The method and the random draws are :mod:`road_env.road.wheels`'.

    ``rng`` is one generator for all records, or one per record: then record r draws from ``rng[r]`` alone,
    exactly as a one-record call with that generator does (records of one speed give the same roads batched or
    one by one; the FFT length depends on the slowest speed of the call).
    """
    band = validate_band(band)
    gd, speed = np.asarray(gd, float), np.asarray(speed, float)
    geo = WheelGeometry.of(model)
    dxs = speed * dt
    n_fft = geo.fft_length(n_samples, dxs, band)
    out = np.empty((n_samples, gd.size, geo.n_corners))
    for idx, plan, u in grouped_uniforms(geo, dxs, n_fft, rng, band):
        roads = corner_roads(road_spectra(geo, plan, u, gd[idx]), n_fft)
        out[:, idx] = roads[:, :, :n_samples].transpose(2, 0, 1)
    return out


@lru_cache(maxsize=64)
def _static_gain(model: SecondOrderModel) -> np.ndarray:
    """``(K⁻¹ Kt)ᵀ`` (n_c, n_dof): the static displacements per unit road under each corner."""
    return np.ascontiguousarray(np.linalg.solve(model.K, model.Kt).T)


def initial_state(model: SecondOrderModel, q0: np.ndarray) -> np.ndarray:
    """Static equilibrium on the initial road ``q0`` (..., n_c): ``K z = Kt q0``, zero velocities."""
    q0 = np.asarray(q0, float)
    out = np.zeros((*q0.shape[:-1], 2 * model.n_dof))
    np.matmul(q0, _static_gain(model), out=out[..., : model.n_dof])
    return out


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Output of :func:`simulate` (arrays indexed record, time, channel).

    ``channels`` noisy sensor signals and ``clean`` noise-free ones (n_rec, T, n_ch) in SI units; ``road``
    elevation under each corner (n_rec, T, n_c) [m]; ``time`` (T,) [s]; ``distance`` front-axle position
    (n_rec, T) [m]; ``speed`` (n_rec,) [m/s]; ``road_class`` per record; ``gd_n0`` (n_rec,) [m³];
    ``noise_std`` (n_rec, n_ch); ``states`` (n_rec, T, n_x) or None; ``dt`` [s]. ``channels``, ``clean``,
    ``road`` and ``states`` are views with time as the contiguous axis (``res.road[r, :, c]`` is contiguous);
    ``np.ascontiguousarray`` gives the (record, time, channel) memory order where that matters. For the
    nonlinear car, ``events`` counts per record and corner the samples off the ground (``"lift_off"``), on the
    jounce bumper and on the rebound stop (``"jounce_bumper"``, ``"rebound_stop"``), each (n_rec, n_c); None for
    the linear car.
    """

    time: np.ndarray
    channels: np.ndarray
    clean: np.ndarray
    road: np.ndarray
    distance: np.ndarray
    speed: np.ndarray
    road_class: tuple[str, ...]
    gd_n0: np.ndarray
    noise_std: np.ndarray
    channel_names: tuple[str, ...]
    corner_names: tuple[str, ...]
    states: np.ndarray | None
    dt: float
    model: str
    events: dict[str, np.ndarray] | None = None


_CHUNK = (
    32  # records simulated together: their working arrays stay in the 2 MB L2 cache of the reference machine
)


def _run(dss: DiscreteStateSpace, x0: np.ndarray, q: np.ndarray) -> np.ndarray:
    """States (T, n, n_x) from ``x0`` (n, n_x) for roads ``q`` (T+1, n, n_c), time-major (contiguous steps)."""
    n_steps, n, n_c = q.shape[0] - 1, q.shape[1], q.shape[2]
    n_x = dss.Ad.shape[0]
    flat = q.reshape(-1, n_c)
    drive = (flat @ dss.B0.T).reshape(n_steps + 1, n, n_x)[:-1]  # road contribution to every step at once
    drive += (flat @ dss.B1.T).reshape(n_steps + 1, n, n_x)[1:]
    X = np.empty((n_steps, n, n_x))
    x = x0
    AdT = np.ascontiguousarray(dss.Ad.T)
    for k in range(n_steps):
        X[k] = x
        x = x @ AdT
        x += drive[k]
    return X


def _outputs(dss: DiscreteStateSpace, X: np.ndarray, q: np.ndarray, dt: float) -> np.ndarray:
    """Channels (T, n, n_y) from states and roads; the road velocity is the slope of the step ending at each
    sample (at the first sample: the first step's slope)."""
    ss = dss.continuous
    Y = X @ ss.C.T
    if ss.Dq.any():
        Y += q[:-1] @ ss.Dq.T
    if ss.Dqd.any():
        slope = np.diff(q, axis=0) / dt
        Y += np.concatenate([slope[:1], slope[:-1]], axis=0) @ ss.Dqd.T
    return Y


def _simulate_chunks(
    car: SecondOrderModel,
    dss: DiscreteStateSpace,
    gds: np.ndarray,
    speeds: np.ndarray,
    n_steps: int,
    dt: float,
    rng: np.random.Generator,
    band: tuple[float, float],
    road: np.ndarray,
    Y: np.ndarray,
    X: np.ndarray | None,
) -> None:
    """Fill ``road`` (n, n_c, N), ``Y`` (n, n_y, N) (and ``X`` (n, n_x, N)), samples ``0 … T−1``, chunk by chunk
    of records: roads by :mod:`road_env.road.wheels`, responses by :mod:`road_env.spectral_sim` (or by the time
    loop where the model has no well-conditioned modal form)."""
    geo = WheelGeometry.of(car)
    n_fft = road.shape[-1]
    solver = LinearResponse.build(dss, geo, n_steps, want_states=X is not None)

    def compute(sl: slice, groups: list) -> None:  # the arithmetic of one chunk (its draws are made)
        for idx, plan, u in groups:
            rows = sl.start + idx
            whole = idx.size == sl.stop - sl.start  # one speed in the chunk: write into the outputs directly
            q = road[sl] if whole else np.empty((idx.size, *road.shape[1:]))
            work = synthesis_work(geo, n_fft, _CHUNK)  # this worker thread's buffers
            spectra = road_spectra(geo, plan, u, gds[rows], work=work)
            corner_roads(spectra, n_fft, out=q)
            x0 = initial_state(car, q[:, :, 0])
            if solver is not None:
                y = Y[sl] if whole else np.empty((idx.size, *Y.shape[1:]))
                x = None if X is None else (X[sl] if whole else np.empty((idx.size, *X.shape[1:])))
                solver.fill(plan, spectra, q, x0, y, x)
            else:
                qt = np.ascontiguousarray(q[:, :, : n_steps + 1].transpose(2, 0, 1))
                xt = _run(dss, x0, qt)
                y = _outputs(dss, xt, qt, dt).transpose(1, 2, 0)
                x = None if X is None else xt.transpose(1, 2, 0)
            if not whole or solver is None:
                road[rows] = q
                Y[rows, :, :n_steps] = y[:, :, :n_steps]
                if X is not None:
                    X[rows, :, :n_steps] = x[:, :, :n_steps]

    # The draws stay on this thread, chunk after chunk in record order (so the records do not depend on the
    # thread count); the FFTs and products of the chunks, which release the GIL, run on worker threads.
    chunks = [slice(r0, min(r0 + _CHUNK, gds.size)) for r0 in range(0, gds.size, _CHUNK)]
    workers = min(worker_count(), len(chunks))
    if workers == 1:
        for sl in chunks:
            compute(sl, grouped_uniforms(geo, speeds[sl] * dt, n_fft, rng, band))
        return
    with ThreadPoolExecutor(max_workers=workers) as pool:
        pending = []
        for sl in chunks:
            pending.append(pool.submit(compute, sl, grouped_uniforms(geo, speeds[sl] * dt, n_fft, rng, band)))
            if len(pending) > 2 * workers:  # bound the draws held in memory
                pending.pop(0).result()
        for f in pending:
            f.result()


def _simulate_profile(
    car: SecondOrderModel,
    dss: DiscreteStateSpace,
    profile: RoadProfile,
    speeds: np.ndarray,
    n_steps: int,
    dt: float,
    rng: np.random.Generator,
    road: np.ndarray,
    Y: np.ndarray,
    X: np.ndarray | None,
) -> None:
    """Like :func:`_simulate_chunks` for a measured profile (its roads are not periodic: stepped in time)."""
    geo = WheelGeometry.of(car)
    for r0 in range(0, speeds.size, _CHUNK):
        sl = slice(r0, min(r0 + _CHUNK, speeds.size))
        q = profile_wheel_roads(profile, geo, speeds[sl], n_steps + 1, dt, rng)
        road[sl] = q
        qt = np.ascontiguousarray(q.transpose(2, 0, 1))
        xt = _run(dss, initial_state(car, q[:, :, 0]), qt)
        Y[sl, :, :n_steps] = _outputs(dss, xt, qt, dt).transpose(1, 2, 0)
        if X is not None:
            X[sl, :, :n_steps] = xt.transpose(1, 2, 0)


class _RoadStream:
    """The roads of every record in record order, drawn exactly as :func:`_simulate_chunks` (or, for a measured
    profile, :func:`_simulate_profile`) draws them, chunk by chunk; :meth:`take` hands out the next records
    time-major, as :func:`road_env.vehicle.nonlinear_run.run_records` asks for them."""

    def __init__(self, car, gds, speeds, n_steps, n_fft, dt, rng, band, profile) -> None:
        self._chunks = self._draw(car, gds, speeds, n_steps, n_fft, dt, rng, band, profile)
        self._buf = np.empty((0, car.n_corners, n_steps + 1))
        self._n = n_steps + 1

    @staticmethod
    def _draw(car, gds, speeds, n_steps, n_fft, dt, rng, band, profile):
        geo = WheelGeometry.of(car)
        for r0 in range(0, gds.size, _CHUNK):
            sl = slice(r0, min(r0 + _CHUNK, gds.size))
            if profile is not None:
                yield profile_wheel_roads(profile, geo, speeds[sl], n_steps + 1, dt, rng)
                continue
            q = np.empty((sl.stop - r0, car.n_corners, n_fft))
            for idx, plan, u in grouped_uniforms(geo, speeds[sl] * dt, n_fft, rng, band):
                q[idx] = corner_roads(road_spectra(geo, plan, u, gds[sl][idx]), n_fft)
            yield q[:, :, : n_steps + 1]

    def take(self, r0: int, r1: int) -> np.ndarray:
        """The roads of records ``r0 … r1 − 1`` (called in record order), (T+1, r1 − r0, n_c)."""
        while self._buf.shape[0] < r1 - r0:
            self._buf = np.concatenate([self._buf, next(self._chunks)])
        q, self._buf = self._buf[: r1 - r0], self._buf[r1 - r0 :]
        return np.ascontiguousarray(q.transpose(2, 0, 1))


def _per_record(value, n: int, name: str) -> list:
    if isinstance(value, (str, int, float, np.floating, np.integer)):
        return [value] * n
    vals = list(value)
    if len(vals) != n:
        raise ValueError(f"{name} needs one value or n_records={n} values, got {len(vals)}")
    return vals


def simulate(
    model: str = "full",
    *,
    vehicle: FullCarParams
    | HalfCarParams
    | QuarterCarParams
    | NonlinearFullCarParams
    | NonlinearHalfCarParams
    | NonlinearQuarterCarParams
    | str
    | None = None,
    road_class: str | Sequence[str] = "B",
    speed_kmh: float | Sequence[float] = 60.0,
    duration_s: float = 12.5,
    dt: float = 0.01,
    channels: Sequence[str] | None = None,
    sensor_noise: float = 0.0,
    n_records: int = 1,
    seed: int | np.random.Generator | None = None,
    band: Sequence[float] = DEFAULT_BAND,
    return_states: bool = False,
    road_profile: RoadProfile | str | os.PathLike[str] | None = None,
) -> SimulationResult:
    """Simulate ``n_records`` independent records of the passive car over random ISO 8608 roads.

    Parameters
    ----------
    model : {"full", "half", "quarter"}
        The 7-DOF car, the pitch-plane half car or the quarter car.
    vehicle : parameter set, "nonlinear" or None
        The car's parameters (default: the paper's car). A nonlinear parameter set or ``"nonlinear"`` (that
        model's default nonlinear car) simulates the nonlinear car (:mod:`road_env.vehicle.nonlinear_step`),
        with the same outputs and event counts in ``events``; its sensor noise is scaled by the linear car's
        channel RMS, so a noise level means the same on both cars.
    road_class : str or sequence of str
        ISO 8608 class ``"A"``–``"H"``, or one per record.
    speed_kmh : float or sequence of float
        Constant speed [km/h] in [1, 250], or one per record.
    duration_s, dt : float
        Record length and sample interval [s] (dt in [1e-4, 0.1]); ``T = round(duration_s / dt)`` samples.
    channels : sequence of str, optional
        Output channels (default heave + pitch acceleration; the quarter car: heave); ``"speed"`` [m/s] is
        allowed and noise-free.
    sensor_noise : float
        White Gaussian noise std as a fraction of each clean channel's stationary RMS on that record's class and
        speed (:func:`road_env.spectral.channel_rms`).
    n_records : int
        Number of records; each gets its own independent road (left/right coherent for the full car).
    seed : int, numpy.random.Generator or None
        The same seed gives identical records.
    band : (float, float)
        Spatial band of the synthesised roads [cycles/m].
    return_states : bool
        Also return the state trajectories.
    road_profile : RoadProfile, path or None
        Drive a measured profile instead of random roads (:meth:`RoadProfile.from_file` for a file). Every
        record drives its left track from the start (rear axle at the first sample) at the record's speed; a
        two-track car gets a right track per record, coherent with the left one (:mod:`road_env.road.measured`).
        ``road_class`` is then not used: the result reports the ISO class and Gd(n0) fitted to the profile,
        which also scale the sensor noise.

    Returns
    -------
    SimulationResult

    Notes
    -----
    The car starts at static equilibrium on the road under its wheels at t = 0 (:func:`initial_state`).
    """
    req = _request(
        model, vehicle, road_class, speed_kmh, duration_s, dt, channels, n_records, band, road_profile
    )
    sensor_noise = check_param("sensor_noise", sensor_noise)
    rng = np.random.default_rng(seed)
    road, Y, X, events = _responses(req, rng, return_states)
    noise_rng = derived_generator(rng)  # drawn whatever the noise level (the stream does not depend on it)
    clean_cm, noisy_cm, noise_std = _sensor_signals(req, Y, sensor_noise, noise_rng)
    n, t = req.n_steps, np.arange(req.n_steps + 1) * req.dt
    return SimulationResult(
        time=t[:-1],
        channels=noisy_cm.transpose(0, 2, 1),
        clean=clean_cm.transpose(0, 2, 1),
        road=road[:, :, :n].transpose(0, 2, 1),
        distance=req.speeds[:, None] * t[None, :-1],
        speed=req.speeds,
        road_class=tuple(req.classes),
        gd_n0=req.gds,
        noise_std=noise_std,
        channel_names=req.channels,
        corner_names=req.car.corner_names,
        states=None if X is None else X[:, :, :n].transpose(0, 2, 1),
        dt=req.dt,
        model=model,
        events=events,
    )


@dataclass(frozen=True, eq=False)
class _Request:
    """The validated arguments of one :func:`simulate` call."""

    car: SecondOrderModel
    nonlinear: Any
    channels: tuple[str, ...]
    phys: tuple[str, ...]
    classes: list[str]
    gds: np.ndarray
    speeds: np.ndarray  # [m/s]
    profile: RoadProfile | None
    n_steps: int
    dt: float
    band: tuple[float, float]

    @property
    def n_records(self) -> int:
        return self.gds.size


def _request(model, vehicle, road_class, speed_kmh, duration_s, dt, channels, n_records, band, road_profile):
    nonlinear = as_nonlinear(model, vehicle)
    car = build_model(model, vehicle) if nonlinear is None else nonlinear.linear
    n_records = int(n_records)
    if n_records < 1:
        raise ValueError(f"n_records must be an integer >= 1, got {n_records!r}")
    duration_s = check_param("duration_s", duration_s)
    dt = check_param("dt", dt)
    band = validate_band(band)
    channels = sensor_channels(model, channels, "channels")
    classes = [str(c) for c in _per_record(road_class, n_records, "road_class")]
    table = {c: gd_n0(c) for c in dict.fromkeys(classes)}  # validates each class name once, in record order
    gds = np.array([table[c] for c in classes])
    profile = as_road_profile(road_profile)
    if profile is not None:
        fitted, gd_fit = profile_fit(profile, band)
        classes, gds = [fitted] * n_records, np.full(n_records, gd_fit)
    if isinstance(speed_kmh, (str, int, float, np.floating, np.integer)):  # one speed: validated once
        speeds = np.full(n_records, check_param("speed_kmh", speed_kmh))
    else:
        speeds = np.array(
            [check_param("speed_kmh", v) for v in _per_record(speed_kmh, n_records, "speed_kmh")]
        )
    n_steps = round(duration_s / dt)
    if n_steps < 1:
        raise ValueError(f"duration_s={duration_s} s is shorter than one step dt={dt} s")
    phys = tuple(c for c in channels if c != "speed")
    return _Request(
        car, nonlinear, channels, phys, classes, gds, kmh_to_m_s(speeds), profile, n_steps, dt, band
    )


def _responses(req: _Request, rng: np.random.Generator, return_states: bool) -> tuple:
    """Roads, outputs and (optionally) states of every record, channel-major (n, channel, time), and the
    nonlinear car's event counts (None for the linear car)."""
    car, n, n_steps, dt = req.car, req.n_records, req.n_steps, req.dt
    dss = discretize(state_space(car, req.phys), dt)
    n_fft = (
        n_steps + 1
        if req.profile is not None
        else WheelGeometry.of(car).fft_length(n_steps + 1, req.speeds * dt, req.band)
    )
    per_sample = car.n_corners + 3 * len(req.channels) + (dss.Ad.shape[0] if return_states else 0)
    check_memory(
        f"simulating {n} record(s) of {n_steps} samples (road FFTs of {n_fft})",
        8.0 * n * (per_sample * n_fft + 4 * car.n_corners * min(n_fft, 2**22)),
        "simulate fewer or shorter records per call, or a higher speed",
    )
    if (
        req.nonlinear is not None
    ):  # the same roads, drawn chunk by chunk as below, stepped by the nonlinear loop
        stream = _RoadStream(car, req.gds, req.speeds, n_steps, n_fft, dt, rng, req.band, req.profile)
        road_t = np.empty((n, n_steps, car.n_corners))
        Y_t = np.empty((n, n_steps, len(req.phys)))
        X_t = np.empty((n, n_steps, dss.Ad.shape[0])) if return_states else None
        counts = run_records(NonlinearDiscrete(req.nonlinear, dt, req.phys), stream.take, n, road_t, Y_t, X_t)
        events = {name: counts[:, i] for i, name in enumerate(EVENT_NAMES)}
        X = None if X_t is None else X_t.transpose(0, 2, 1)
        return road_t.transpose(0, 2, 1), Y_t.transpose(0, 2, 1), X, events
    # Time is the contiguous axis of every buffer; the results are (record, time, channel) views of them.
    road = np.empty((n, car.n_corners, n_fft))
    Y = np.empty((n, len(req.phys), n_fft))
    X = np.empty((n, dss.Ad.shape[0], n_fft)) if return_states else None
    # Records in chunks: bounded working memory that stays in cache; BLAS threads would only add
    # synchronisation to the small products, so everything runs on one.
    with threadpool_limits(limits=1, user_api="blas"):
        if req.profile is None:
            _simulate_chunks(car, dss, req.gds, req.speeds, n_steps, dt, rng, req.band, road, Y, X)
        else:
            _simulate_profile(car, dss, req.profile, req.speeds, n_steps, dt, rng, road, Y, X)
    return road, Y, X, None


def _sensor_signals(
    req: _Request, Y: np.ndarray, sensor_noise: float, noise_rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clean and noisy channels (n, channel, time) and the noise std per record and channel."""
    n, n_steps, channels = req.n_records, req.n_steps, req.channels
    if "speed" in channels:
        clean_cm = np.empty((n, len(channels), n_steps))
        clean_cm[:, [i for i, c in enumerate(channels) if c != "speed"]] = Y[:, :, :n_steps]
        clean_cm[:, channels.index("speed")] = req.speeds[:, None]
    else:
        clean_cm = Y[:, :, :n_steps]
    noise_std = np.zeros((n, len(channels)))
    if not (sensor_noise > 0 and req.phys):
        return clean_cm, clean_cm.copy(order="K"), noise_std
    idx = [i for i, c in enumerate(channels) if c != "speed"]
    v_unique, inverse = np.unique(req.speeds, return_inverse=True)
    unit_rms = channel_rms(req.car, req.phys, 1.0, v_unique, req.band)  # RMS scales exactly with √Gd(n0)
    noise_std[:, idx] = sensor_noise * unit_rms[inverse] * np.sqrt(req.gds)[:, None]
    noisy_cm = np.empty((n, len(channels), n_steps))
    for r0 in range(0, n, _CHUNK):
        sl = slice(r0, min(r0 + _CHUNK, n))
        z = standard_normals(noise_rng, (sl.stop - r0, n_steps, len(channels)))
        np.multiply(noise_std[sl, :, None], z.transpose(0, 2, 1), out=noisy_cm[sl])
        noisy_cm[sl] += clean_cm[sl]
    return clean_cm, noisy_cm, noise_std


__all__ = [
    "ISO_CLASSES",
    "SimulationResult",
    "initial_state",
    "sample_wheel_roads",
    "simulate",
]
