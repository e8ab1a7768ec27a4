"""Vehicle models checked against the paper's matrices and independent computations (solve_ivp, eigenvalues,
analytic steady states and frequency responses)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from road_env.vehicle import (
    FullCarParams,
    HalfCarParams,
    QuarterCarParams,
    available_channels,
    build_model,
    discretize,
    full_car,
    half_car,
    quarter_car,
    state_space,
)


def paper_matrix(k: dict[int, float], a: float, b: float, L: float) -> np.ndarray:
    """The paper's eq. (5) K (or C, with c for k) written out literally, entry by entry.

    ``k[1], k[3], k[5], k[7]`` tires; ``k[2], k[4]`` front and ``k[6], k[8]`` rear suspension.
    """
    k1, k2, k3, k4, k5, k6, k7, k8 = (k[i] for i in range(1, 9))
    h = L / 2
    return np.array(
        [
            [k1 + k2, 0, 0, 0, -k2, -h * k2, a * k2],
            [0, k3 + k4, 0, 0, -k4, h * k4, a * k4],
            [0, 0, k5 + k6, 0, -k6, -h * k6, -b * k6],
            [0, 0, 0, k7 + k8, -k8, h * k8, -b * k8],
            [
                -k2,
                -k4,
                -k6,
                -k8,
                k2 + k4 + k6 + k8,
                h * (k2 - k4 + k6 - k8),
                -a * k2 - a * k4 + b * k6 + b * k8,
            ],
            [
                -h * k2,
                h * k4,
                -h * k6,
                h * k8,
                h * (k2 - k4 + k6 - k8),
                L**2 / 4 * (k2 + k4 + k6 + k8),
                h * (-a * k2 + a * k4 + b * k6 - b * k8),
            ],
            [
                a * k2,
                a * k4,
                -b * k6,
                -b * k8,
                -a * k2 - a * k4 + b * k6 + b * k8,
                h * (-a * k2 + a * k4 + b * k6 - b * k8),
                a**2 * (k2 + k4) + b**2 * (k6 + k8),
            ],
        ]
    )


def test_full_car_matches_paper_matrices():
    p = FullCarParams()
    m = full_car(p)
    # paper numbering: tires 1,3,5,7 ; suspensions 2,4 (front) 6,8 (rear)
    k = {1: 147e3, 3: 147e3, 5: 147e3, 7: 147e3, 2: 16.7e3, 4: 16.7e3, 6: 21.1e3, 8: 21.1e3}
    c = {1: 40.0, 3: 40.0, 5: 40.0, 7: 40.0, 2: 2845.0, 4: 2845.0, 6: 3340.0, 8: 3340.0}
    np.testing.assert_allclose(m.K, paper_matrix(k, 1.109, 1.09, 1.22), rtol=0, atol=1e-9)
    np.testing.assert_allclose(m.C, paper_matrix(c, 1.109, 1.09, 1.22), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(m.M, np.diag([25.0, 25, 25, 25, 920, 239, 948]))
    np.testing.assert_array_equal(m.Kt[:4], np.diag([147e3] * 4))
    np.testing.assert_array_equal(m.Ct[:4], np.diag([40.0] * 4))
    assert not m.Kt[4:].any() and not m.Ct[4:].any()


def test_paper_matrices_with_asymmetric_parameters():
    """Distinct per-corner values catch index mix-ups that the symmetric defaults would hide."""
    ks, kt = (11e3, 12e3, 13e3, 14e3), (101e3, 102e3, 103e3, 104e3)
    p = FullCarParams(k_susp=ks, k_tire=kt, a=1.3, b=0.9, track=1.5)
    k = {1: kt[0], 3: kt[1], 5: kt[2], 7: kt[3], 2: ks[0], 4: ks[1], 6: ks[2], 8: ks[3]}
    np.testing.assert_allclose(full_car(p).K, paper_matrix(k, 1.3, 0.9, 1.5), rtol=1e-14)


def _smooth_road(t: np.ndarray, delays: np.ndarray, phases: np.ndarray):
    """A smooth road (sum of 0.3–1.7 Hz sines, faded in over the first second so the car starts at rest) and its
    exact time derivative, per corner."""
    freqs = np.array([0.3, 0.8, 1.7])[:, None, None]
    amps = np.array([0.01, 0.004, 0.002])[:, None, None]
    arg = 2 * np.pi * freqs * (t[None, :, None] - delays) + phases
    s, sd = (amps * np.sin(arg)).sum(0), (amps * 2 * np.pi * freqs * np.cos(arg)).sum(0)
    fade = (np.sin(np.pi * np.clip(t, 0, 1) / 2) ** 2)[:, None]
    fade_d = (np.pi / 2 * np.sin(np.pi * np.clip(t, 0, 1)) * (t < 1))[:, None]
    return s * fade, sd * fade + s * fade_d


@pytest.mark.parametrize("name", ["full", "half", "quarter"])
def test_discrete_matches_solve_ivp_on_smooth_road(name):
    model = build_model(name)
    channels = ("heave_acc",) if name == "quarter" else ("heave_acc", "pitch_acc")
    ss = state_space(model, channels)
    dt, n = 0.01, 400
    t = np.arange(n + 1) * dt
    rng = np.random.default_rng(1)
    delays = 0.13 * model.is_rear
    phases = rng.uniform(0, 2 * np.pi, (3, 1, model.n_corners))
    q, _ = _smooth_road(t, delays, phases)

    def rhs(tt, x):
        qq, qqd = _smooth_road(np.array([tt]), delays, phases)
        return ss.derivative(x, qq[0], qqd[0])

    x0 = np.zeros(ss.n_states)
    ref = solve_ivp(rhs, (0, t[-1]), x0, t_eval=t, rtol=1e-9, atol=1e-12, method="DOP853").y.T
    dss = discretize(ss, dt)
    x = x0
    sim = [x]
    for k in range(n):
        x = dss.step(x, q[k], q[k + 1])
        sim.append(x)
    sim = np.array(sim)
    err = np.abs(sim - ref).max(axis=0) / np.abs(ref).max(axis=0)
    assert err.max() < 1e-3, f"max relative error {err.max():.2e}"


def test_discretisation_is_exact_for_piecewise_linear_road():
    """Integrating interval by interval with the road linear inside each step: agreement to integrator tolerance."""
    ss = state_space(full_car(), ("heave_acc",))
    dt = 0.01
    rng = np.random.default_rng(0)
    q = np.cumsum(rng.normal(0, 1e-3, (51, 4)), axis=0)
    f = rng.normal(0, 200, (50, 4))
    dss = discretize(ss, dt)
    x_ref = x = np.zeros(ss.n_states)
    for k in range(50):
        slope = (q[k + 1] - q[k]) / dt
        sol = solve_ivp(
            lambda tt, xx, k=k, slope=slope: ss.derivative(xx, q[k] + slope * tt, slope, f[k]),
            (0, dt),
            x_ref,
            rtol=1e-11,
            atol=1e-14,
            method="DOP853",
        )
        x_ref = sol.y[:, -1]
        x = dss.step(x, q[k], q[k + 1], f[k])
    np.testing.assert_allclose(x, x_ref, rtol=1e-7, atol=1e-10)


@pytest.mark.parametrize("name", ["full", "half", "quarter"])
def test_constant_lift_settles_to_equal_displacement(name):
    model = build_model(name)
    lift = 0.05
    ss = state_space(model, ())
    dss = discretize(ss, 0.01)
    q = np.full(model.n_corners, lift)
    x = np.zeros(ss.n_states)
    for _ in range(3000):
        x = dss.step(x, q, q)
    n = model.n_dof
    expected = np.where([d in ("roll", "pitch") for d in model.dof_names], 0.0, lift)
    np.testing.assert_allclose(x[:n], expected, atol=1e-9)
    np.testing.assert_allclose(x[n:], 0.0, atol=1e-9)
    # and the analytic static solution K z = Kt q
    np.testing.assert_allclose(np.linalg.solve(model.K, model.Kt @ q), expected, atol=1e-12)


@pytest.mark.parametrize("name", ["full", "half", "quarter"])
def test_passive_free_response_decays(name):
    ss = state_space(build_model(name), ())
    assert np.linalg.eigvals(ss.A).real.max() < -1.0  # every mode damped, slowest time constant < 1 s
    dss = discretize(ss, 0.01)
    x = np.random.default_rng(2).normal(0, 0.01, ss.n_states)
    start = np.linalg.norm(x)
    q = np.zeros(build_model(name).n_corners)
    for _ in range(500):
        x = dss.step(x, q, q)
    assert np.linalg.norm(x) < 1e-4 * start


def test_full_car_with_identical_tracks_equals_half_car():
    p = FullCarParams()
    full, half = full_car(p), half_car(p.half_car())
    fch, hch = ("heave_acc", "pitch_acc", "roll_acc"), ("heave_acc", "pitch_acc")
    dfull, dhalf = discretize(state_space(full, fch), 0.01), discretize(state_space(half, hch), 0.01)
    rng = np.random.default_rng(3)
    front = np.cumsum(rng.normal(0, 1e-3, 601))
    rear = np.concatenate([np.zeros(13), front[:-13]])
    qh = np.stack([front, rear], 1)
    qf = np.stack([front, front, rear, rear], 1)
    xf, xh = np.zeros(14), np.zeros(8)
    for k in range(600):
        xf = dfull.step(xf, qf[k], qf[k + 1])
        xh = dhalf.step(xh, qh[k], qh[k + 1])
        yf = dfull.output(xf, qf[k + 1], np.zeros(4))
        yh = dhalf.output(xh, qh[k + 1], np.zeros(2))
        np.testing.assert_allclose(yf[:2], yh, rtol=0, atol=1e-9)
        assert abs(yf[2]) < 1e-9 and abs(xf[5]) < 1e-12  # roll acceleration and roll angle stay 0
    # wheel motions: LF = RF = front wheel, LR = RR = rear wheel; heave and pitch equal
    np.testing.assert_allclose(xf[[0, 1, 2, 3, 4, 6]], xh[[0, 0, 1, 1, 2, 3]], atol=1e-9)


def test_quarter_car_frequency_response_equals_analytic_formula():
    p = QuarterCarParams()
    ss = state_space(quarter_car(p), ("heave_acc", "wheel_acc"))
    f = np.geomspace(0.1, 50, 200)
    s = 2j * np.pi * f
    from road_env.spectral import corner_response

    H = corner_response(ss, f)[:, :, 0]
    # classic 2-DOF result: Z_s/Q = (k_t + c_t s)(k_s + c_s s) / Δ, Z_u/Q = (k_t + c_t s)(m_s s² + k_s + c_s s) / Δ
    ks, cs, kt, ct, ms, mu = p.k_s, p.c_s, p.k_t, p.c_t, p.m_s, p.m_u
    delta = (ms * s**2 + cs * s + ks) * (mu * s**2 + (cs + ct) * s + ks + kt) - (cs * s + ks) ** 2
    zs = (kt + ct * s) * (ks + cs * s) / delta
    zu = (kt + ct * s) * (ms * s**2 + ks + cs * s) / delta
    np.testing.assert_allclose(H[:, 0], s**2 * zs, rtol=1e-9)
    np.testing.assert_allclose(H[:, 1], s**2 * zu, rtol=1e-9)


def test_channels_are_consistent_views_of_the_state():
    model = full_car()
    ss = state_space(
        model, ("heave_acc", "roll_acc", "pitch_acc", "body_acc_RR", "susp_defl_LF", "tire_force_LR")
    )
    rng = np.random.default_rng(4)
    x, q, qd = rng.normal(size=14), rng.normal(size=4) * 0.01, rng.normal(size=4) * 0.1
    y = ss.C @ x + ss.Dq @ q + ss.Dqd @ qd
    h = 1.22 / 2
    assert y[3] == pytest.approx(y[0] - h * y[1] + 1.09 * y[2])
    assert y[4] == pytest.approx(x[4] + h * x[5] - 1.109 * x[6] - x[0])
    assert y[5] == pytest.approx(147e3 * (q[2] - x[2]) + 40 * (qd[2] - x[9]))
    with pytest.raises(ValueError, match=r"unknown channel\(s\) \['yaw_acc'\].*valid channels"):
        state_space(model, ("yaw_acc",))
    assert "roll_acc" not in available_channels("half")


def test_half_and_quarter_derive_from_full_car():
    p = FullCarParams()
    assert p.half_car() == HalfCarParams()  # defaults are the axle-lumped paper car
    q = p.quarter_car("LF")
    assert q.m_s == pytest.approx(920 * 1.09 / (2 * 2.199))
    assert p.quarter_car("RR").m_s == pytest.approx(920 * 1.109 / (2 * 2.199))
    np.testing.assert_allclose(full_car(p).static_load.sum(), (920 + 100) * 9.80665)
    np.testing.assert_allclose(half_car().static_load.sum(), (920 + 100) * 9.80665)


@pytest.mark.parametrize(
    ("cls", "kwargs", "match"),
    [
        (FullCarParams, {"m": -1.0}, r"FullCarParams\.m must be finite and > 0 \[kg\], got -1"),
        (FullCarParams, {"Iy": 0.0}, r"FullCarParams\.Iy must be finite and > 0"),
        (FullCarParams, {"track": float("nan")}, r"FullCarParams\.track must be finite and > 0 \[m\]"),
        (FullCarParams, {"k_susp": (1.0, 2.0)}, r"k_susp needs 1 or 4 values"),
        (FullCarParams, {"k_tire": (1e5, 1e5, -1e5, 1e5)}, r"k_tire\[2\] must be finite and > 0 \[N/m\]"),
        (FullCarParams, {"c_susp": -5.0}, r"c_susp\[0\] must be finite and >= 0"),
        (HalfCarParams, {"a": 0}, r"HalfCarParams\.a must be finite and > 0 \[m\]"),
        (
            QuarterCarParams,
            {"m_u": "heavy"},
            r"QuarterCarParams\.m_u must be a real number \[kg\], got 'heavy'",
        ),
    ],
)
def test_bad_parameters_raise_clear_errors(cls, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cls(**kwargs)


def test_unknown_keys_and_models_are_rejected():
    with pytest.raises(
        ValueError, match=r"unknown FullCarParams key\(s\) \['mass'\]; valid keys: \['m', 'Ix'"
    ):
        FullCarParams.from_dict({"mass": 900})
    with pytest.raises(ValueError, match=r"unknown model 'bus'; valid models: \('full', 'half', 'quarter'\)"):
        build_model("bus")
    with pytest.raises(ValueError, match=r"corner must be one of"):
        FullCarParams().quarter_car("XX")
    with pytest.raises(ValueError, match=r"dt must be finite and > 0 \[s\], got 0"):
        discretize(state_space(full_car()), 0)
    assert FullCarParams(c_susp=3000.0).c_susp == (3000.0,) * 4
    assert FullCarParams().replace(m=1000.0).m == 1000.0
