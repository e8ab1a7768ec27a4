"""The nonlinear car's time integration checked against an independent model: ``scipy.integrate.solve_ivp`` on
equations of motion written here from scratch in absolute forces (gravity, spring preloads and static tire
loads included, geometry spelled out, tables read with ``numpy.interp``), on the same road; static equilibrium
under gravity; the energy balance; the full car on identical tracks against the half car."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from road_env.road import gd_n0
from road_env.simulate import sample_wheel_roads, simulate
from road_env.vehicle import (
    NonlinearFullCarParams,
    NonlinearHalfCarParams,
    NonlinearQuarterCarParams,
    build_nonlinear_model,
)
from road_env.vehicle.nonlinear_run import run_block
from road_env.vehicle.nonlinear_step import NonlinearDiscrete

G = 9.80665


def _interp_extrap(u: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """Piecewise-linear through (xp, fp), continued along the end segments."""
    lo = (fp[1] - fp[0]) / (xp[1] - xp[0])
    hi = (fp[-1] - fp[-2]) / (xp[-1] - xp[-2])
    return np.interp(u, xp, fp) + np.minimum(u - xp[0], 0) * lo + np.maximum(u - xp[-1], 0) * hi


class Reference:
    """The nonlinear car from its definition (docs/vehicle_nonlinear.md), in absolute forces.

    Coordinates as the model's (wheels, then body coordinates; deviations from the static position), but every
    force is a total: the tire pushes ``max(0, F_static − k_t (z_w − q) − c_t (ż_w − q̇))``, the spring
    ``preload + k (c + α c²/2)`` (rate held beyond the free travel), gravity pulls every mass.
    """

    def __init__(self, name: str, p) -> None:
        self.name = name
        lin = p.linear
        if name == "full":
            self.lever = np.array([-lin.a, -lin.a, lin.b, lin.b])  # body corner = z + y φ + lever θ
            self.side = np.array([1.0, -1.0, 1.0, -1.0]) * lin.track / 2
            self.m_body = np.array([lin.m, lin.Ix, lin.Iy])
            share = np.array([lin.b, lin.b, lin.a, lin.a]) / (2 * (lin.a + lin.b))
            sprung = lin.m * share
            self.mu, self.kt, self.ct = (np.array(v) for v in (lin.m_unsprung, lin.k_tire, lin.c_tire))
            self.ks, self.cs = np.array(lin.k_susp), np.array(lin.c_susp)
            curves = [p.damper_front] * 2 + [p.damper_rear] * 2
            ratios = [p.motion_ratio_front] * 2 + [p.motion_ratio_rear] * 2
            self.bars = (p.anti_roll_front, p.anti_roll_rear)
        elif name == "half":
            self.lever = np.array([-lin.a, lin.b])
            self.side = np.zeros(2)
            self.m_body = np.array([lin.m, lin.Iy])
            sprung = lin.m * np.array([lin.b, lin.a]) / (lin.a + lin.b)
            self.mu, self.kt, self.ct = (np.array(v) for v in (lin.m_unsprung, lin.k_tire, lin.c_tire))
            self.ks, self.cs = np.array(lin.k_susp), np.array(lin.c_susp)
            curves = [p.damper_front, p.damper_rear]
            ratios = [p.motion_ratio_front, p.motion_ratio_rear]
            self.bars = (0.0, 0.0)
        else:
            self.lever, self.side = np.zeros(1), np.zeros(1)
            self.m_body = np.array([lin.m_s])
            sprung = np.array([lin.m_s])
            self.mu, self.kt, self.ct = (np.array([v]) for v in (lin.m_u, lin.k_t, lin.c_t))
            self.ks, self.cs = np.array([lin.k_s]), np.array([lin.c_s])
            curves, ratios = [p.damper], [p.motion_ratio]
            self.bars = (0.0, 0.0)
        self.preload = sprung * G
        self.f_static = (sprung + self.mu) * G
        self.curves, self.ratios = curves, np.array(ratios)
        self.scale = []
        for c, cv, r in zip(self.cs, curves, ratios, strict=True):
            if cv is None:
                self.scale.append(None)
                continue
            v = np.array(cv.velocity)
            c_eq = (np.interp(cv.reference_velocity, v, cv.rebound_force) + np.interp(cv.reference_velocity, v, cv.bump_force)) / (2 * cv.reference_velocity)  # fmt: skip
            self.scale.append(c / (r**2 * c_eq))
        j, e, rise = p.jounce_travel, p.rebound_travel, p.spring_rate_rise
        self.alpha = rise / (j + (1 + rise) * e)  # rate k(1 + α c): (1 + α j) / (1 − α e) = 1 + rise
        self.j, self.e = j, e
        self.bumper, self.rebound, self.lift_off = p.jounce_bumper, p.rebound_stop, p.tire_lift_off
        self.n_c = len(self.mu)

    def damper(self, i: int, v: float | np.ndarray) -> np.ndarray:
        """Force opposing the extension rate ``v`` at the wheel (positive for extension)."""
        cv = self.curves[i]
        if cv is None:
            return self.cs[i] * v
        r = self.ratios[i]
        vd = r * np.asarray(v)
        vel = np.array(cv.velocity)
        table = (
            np.concatenate([-vel[::-1], [0], vel]),
            np.concatenate([-np.array(cv.bump_force)[::-1], [0], cv.rebound_force]),
        )
        return r * self.scale[i] * _interp_extrap(vd, *table)

    def suspension(self, comp: np.ndarray, comp_rate: np.ndarray) -> np.ndarray:
        """Total force pushing each body corner up and its wheel down."""
        cc = np.clip(comp, -self.e, self.j)
        spring = self.preload + self.ks * (cc + self.alpha * cc**2 / 2 + (1 + self.alpha * cc) * (comp - cc))
        damp = -np.array([self.damper(i, -comp_rate[i]) for i in range(self.n_c)])
        stops = np.zeros(self.n_c)
        if self.bumper is not None:
            pen = comp - self.j
            stops += np.where(pen > 0, _interp_extrap(pen, np.array(self.bumper.penetration), np.array(self.bumper.force)), 0.0)  # fmt: skip
        if self.rebound is not None:
            pen = -comp - self.e
            stops -= np.where(pen > 0, _interp_extrap(pen, np.array(self.rebound.penetration), np.array(self.rebound.force)), 0.0)  # fmt: skip
        force = spring + damp + stops
        if self.name == "full":  # anti-roll bars: ∓k (d_L − d_R), d = −comp the extension
            for k, (left, right) in zip(self.bars, ((0, 1), (2, 3)), strict=True):
                diff = -comp[left] + comp[right]
                force[left] -= k * diff
                force[right] += k * diff
        return force

    def tire(self, zw, zwd, q, qd) -> np.ndarray:
        t = self.f_static - self.kt * (zw - q) - self.ct * (zwd - qd)
        return np.maximum(t, 0.0) if self.lift_off else t

    def rhs(self, t: float, y: np.ndarray, q0: np.ndarray, slope: np.ndarray, t0: float) -> np.ndarray:
        nc = self.n_c
        nb = self.m_body.size
        z, zd = y[: nc + nb], y[nc + nb :]
        q = q0 + slope * (t - t0)
        zw, zwd = z[:nc], zd[:nc]
        body, bodyd = z[nc:], zd[nc:]

        def corner(b: np.ndarray) -> np.ndarray:
            out = np.full(nc, b[0])
            if self.name == "full":
                out = out + self.side * b[1] + self.lever * b[2]
            elif self.name == "half":
                out = out + self.lever * b[1]
            return out

        comp = zw - corner(body)
        comp_rate = zwd - corner(bodyd)
        fs = self.suspension(comp, comp_rate)
        acc = np.empty(nc + nb)
        acc[:nc] = (self.tire(zw, zwd, q, slope) - fs - self.mu * G) / self.mu
        acc[nc] = (fs.sum() - self.m_body[0] * G) / self.m_body[0]
        if self.name == "full":
            acc[nc + 1] = (self.side * fs).sum() / self.m_body[1]
            acc[nc + 2] = (self.lever * fs).sum() / self.m_body[2]
        elif self.name == "half":
            acc[nc + 1] = (self.lever * fs).sum() / self.m_body[1]
        return np.concatenate([zd, acc])

    def run(self, q: np.ndarray, dt: float, x0: np.ndarray, rtol: float = 1e-8) -> np.ndarray:
        """States at every sample for the road ``q`` (T+1, n_c), linear between samples, integrated interval by
        interval (the road's kinks at the samples are interval ends). At rtol 1e-8 the reference's own error
        is below 1e-5 of each state's peak (against rtol 1e-10), far below the 1 % tolerance checked; at
        ``FAST_RTOL`` (the default-tier cases, half the time) below 1e-4 (4e-5 on the class-E full car)."""
        X = np.empty((q.shape[0], x0.size))
        X[0] = x = x0
        for k in range(q.shape[0] - 1):
            slope = (q[k + 1] - q[k]) / dt
            sol = solve_ivp(self.rhs, (k * dt, (k + 1) * dt), x, args=(q[k], slope, k * dt), method="DOP853",
                            rtol=rtol, atol=1e-12)  # fmt: skip
            X[k + 1] = x = sol.y[:, -1]
        return X


#: Reference tolerance of the default-tier cases: the reference's error stays below 1e-4 of a state's peak (4e-5
#: against rtol 1e-8 on the full car, class E, 100 km/h), 100× below the 1 % checked; the slow tier uses 1e-8.
FAST_RTOL = 1e-6

PARAMS = {
    "full": NonlinearFullCarParams,
    "half": NonlinearHalfCarParams,
    "quarter": NonlinearQuarterCarParams,
}


def _road(model: str, cls: str, speed_kmh: float, n_steps: int, seed: int, dt: float = 0.01) -> np.ndarray:
    car = build_nonlinear_model(model).linear
    q = sample_wheel_roads(car, np.array([gd_n0(cls)]), np.array([speed_kmh / 3.6]), n_steps + 1, dt,
                           np.random.default_rng(seed))  # fmt: skip
    return q[:, 0]


def _scheme(model: str, p, q: np.ndarray, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """States (T+1, n_x) of the time loop from static equilibrium, and its event counts (3, n_c)."""
    nd = NonlinearDiscrete(build_nonlinear_model(model, p), dt)
    qn = np.concatenate([q, q[-1:]])  # one more sample so that run_block returns every state up to q's end
    _, X, counts = run_block(nd, qn[:, None], return_states=True)
    return X[0], counts[0]


def _errors(X: np.ndarray, Xr: np.ndarray) -> np.ndarray:
    """Largest error of each state over the record as a fraction of that state's peak."""
    return np.abs(X - Xr).max(axis=0) / np.abs(Xr).max(axis=0)


@pytest.mark.parametrize(
    ("model", "cls", "speed", "seconds", "seed", "rtol"),
    [
        ("full", "E", 100.0, 0.8, 7, FAST_RTOL),  # lift-off, jounce bumper and rebound stop all within 0.8 s
        ("quarter", "E", 100.0, 1.0, 2, FAST_RTOL),
        pytest.param("half", "E", 100.0, 1.0, 1, 1e-8, marks=pytest.mark.slow),
        pytest.param("full", "E", 100.0, 3.0, 0, 1e-8, marks=pytest.mark.slow),
        pytest.param("full", "D", 60.0, 3.0, 5, 1e-8, marks=pytest.mark.slow),
        pytest.param("full", "C", 60.0, 3.0, 6, 1e-8, marks=pytest.mark.slow),
    ],
)
def test_time_loop_matches_solve_ivp_within_one_percent_of_peak(model, cls, speed, seconds, seed, rtol):
    p = PARAMS[model]()
    n = round(seconds / 0.01)
    q = _road(model, cls, speed, n, seed)
    X, counts = _scheme(model, p, q)
    Xr = Reference(model, p).run(q, 0.01, X[0], rtol=rtol)
    err = _errors(X[: n + 1], Xr)
    assert err.max() <= 0.01, f"largest error {err.max():.4f} of peak (per state: {np.round(err, 4)})"
    if cls == "E":  # the record exercises what the test is about
        assert counts[0].sum() > 0 and counts[1].sum() > 0, f"no lift-off / bumper contact: {counts}"


def test_anti_roll_bars_and_motion_ratio_match_solve_ivp():
    p = NonlinearFullCarParams(anti_roll_front=20e3, anti_roll_rear=8e3, motion_ratio_front=0.7,
                               motion_ratio_rear=0.9)  # fmt: skip
    q = _road("full", "D", 80.0, 60, 4)
    X, _ = _scheme("full", p, q)
    err = _errors(X, Reference("full", p).run(q, 0.01, X[0], rtol=FAST_RTOL))
    assert err.max() <= 0.01, np.round(err, 4)


def test_static_equilibrium_under_gravity():
    # analytic static loads: the corner's share of the sprung weight plus its wheel; the spring carries the
    # sprung share
    p = NonlinearFullCarParams()
    lin = p.linear
    model = build_nonlinear_model("full", p)
    front, rear = lin.b / (2 * lin.wheelbase), lin.a / (2 * lin.wheelbase)
    sprung = lin.m * np.array([front, front, rear, rear]) * G
    np.testing.assert_allclose(model.spring_preload, sprung, rtol=1e-12)
    np.testing.assert_allclose(model.static_load, sprung + 25.0 * G, rtol=1e-12)
    # the zero-deviation state is at rest under the absolute forces (gravity, preloads, static tire loads)
    ref = Reference("full", p)
    assert np.abs(ref.rhs(0.0, np.zeros(14), np.zeros(4), np.zeros(4), 0.0)).max() < 1e-9
    # on a flat road the time loop stays exactly there
    X, counts = _scheme("full", p, np.zeros((201, 4)))
    assert np.abs(X).max() == 0.0 and counts.sum() == 0
    # on a twisted road (LF on its bumper, RF hanging on its rebound stop) the static state of the model is
    # an equilibrium of the absolute forces
    q0 = np.array([0.10, -0.06, -0.05, 0.08])
    x0 = model.static_state(q0[:, None])[:, 0]
    acc = ref.rhs(0.0, x0, q0, np.zeros(4), 0.0)[7:]
    comp = -(model.linear.D @ x0[:7])
    assert comp[0] > p.jounce_travel and -comp[1] > p.rebound_travel  # the test reaches both stops
    assert np.abs(acc).max() < 1e-6, acc


def test_energy_balance_dissipation_never_exceeds_input():
    """Work done by the road on the tires = change of mechanical energy + dissipation in the dampers, with
    dissipation <= input (the dampers only absorb). Tire damping is set to 0 here so that the unilateral tire
    is purely elastic and the balance has no ambiguous term; dt = 1 ms for accurate power integrals."""
    p = NonlinearFullCarParams(linear=NonlinearFullCarParams().linear.replace(c_tire=0.0))
    dt = 0.001
    q = _road("full", "E", 100.0, 1500, 11, dt=dt)
    X, counts = _scheme("full", p, q, dt=dt)
    assert counts[0].sum() > 0 and counts[1].sum() > 0
    ref = Reference("full", p)
    nc = 4
    z, zd = X[:, :7], X[:, 7:]
    comp = np.stack(
        [z[:, i] - (z[:, 4] + ref.side[i] * z[:, 5] + ref.lever[i] * z[:, 6]) for i in range(nc)], 1
    )
    comp_rate = np.stack([zd[:, i] - (zd[:, 4] + ref.side[i] * zd[:, 5] + ref.lever[i] * zd[:, 6]) for i in range(nc)], 1)  # fmt: skip
    tire = np.maximum(ref.f_static - ref.kt * (z[:, :nc] - q), 0.0)
    # the road pushes each tire up while it rises: ∫ T dq, trapezoidal over each sample interval
    w_in = float(np.sum(0.5 * (tire[1:] + tire[:-1]) * np.diff(q, axis=0)))
    damper = -np.stack([ref.damper(i, -comp_rate[:, i]) for i in range(nc)], 1)
    p_diss = (damper * comp_rate).sum(axis=1)  # >= 0: the damper opposes the compression rate
    assert p_diss.min() >= -1e-9

    def spring_energy(c: np.ndarray) -> np.ndarray:  # ∫ (suspension force without damper) dc, per corner
        grid = np.linspace(-0.15, 0.12, 5401)
        f = np.stack([ref.suspension(np.full(nc, g), np.zeros(nc)) for g in grid])
        e = np.concatenate([np.zeros((1, nc)), np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(grid)[:, None], 0)])
        e -= np.array([np.interp(0.0, grid, e[:, i]) for i in range(nc)])
        return np.stack([np.interp(c[:, i], grid, e[:, i]) for i in range(nc)], 1).sum(axis=1)

    defl = z[:, :nc] - q  # tire: force max(0, F_st − k_t δ), energy ∫ of it from the static point
    delta0 = ref.f_static / ref.kt  # beyond this the tire is off the ground
    d_c = np.minimum(defl, delta0)
    e_tire = (ref.f_static * -d_c + 0.5 * ref.kt * d_c**2).sum(axis=1)  # minus ∫₀^δ T dδ
    masses = np.concatenate([ref.mu, ref.m_body])
    kinetic = 0.5 * (masses * zd**2).sum(axis=1)
    gravity = G * (ref.mu * z[:, :nc]).sum(axis=1) + G * ref.m_body[0] * z[:, 4]
    energy = kinetic + spring_energy(comp) + e_tire + gravity
    trap = lambda y: float(np.sum(0.5 * (y[1:] + y[:-1])) * dt)  # noqa: E731
    diss = trap(p_diss)
    change = energy[-1] - energy[0]
    assert 0 < diss <= w_in  # the dampers dissipate, and no more than the road put in
    print(f"road work {w_in:.1f} J, dissipated {diss:.1f} J, energy change {change:.1f} J")
    assert abs(w_in - diss - change) <= 0.005 * diss, (w_in, diss, change)  # the balance closes


def test_full_car_on_identical_tracks_equals_half_car():
    """The axle-lumped half car (two dampers and stop pairs per axle) moves like the full car on a road with
    identical tracks. Not to rounding: the full car's Newton step treats the left-right coupling through the
    body from the previous sweep, the half car's lumped force has none, so they differ by the scheme's error."""
    q = _road("half", "E", 90.0, 200, 8)
    full = NonlinearFullCarParams()
    Xf, cf = _scheme("full", full, q[:, [0, 0, 1, 1]])
    Xh, ch = _scheme("half", full.half_car(), q)
    assert _errors(Xf[:, [0, 2, 4, 6, 7, 9, 11, 13]], Xh).max() < 0.005
    assert np.abs(Xf[:, [5, 12]]).max() < 1e-12  # no roll
    assert np.abs(cf[:, [0, 2]] - ch).max() <= 3 and ch[0].sum() > 0 and ch[1].sum() > 0


def test_sampled_outputs_are_the_state_and_instantaneous_forces():
    """Accelerations from the time loop equal the reference equations of motion at the sampled states."""
    chans = (
        "heave_acc",
        "roll_acc",
        "pitch_acc",
        "wheel_acc_LF",
        "tire_force_RR",
        "tire_defl_LR",
        "susp_vel_RF",
    )
    res = simulate("full", vehicle="nonlinear", road_class="E", speed_kmh=100, n_records=1, seed=5,
                   channels=chans, duration_s=2.0, return_states=True)  # fmt: skip
    X, Y, q = res.states[0], res.clean[0], res.road[0]
    ref = Reference("full", NonlinearFullCarParams())
    slope = np.diff(q, axis=0) / res.dt
    for k in range(1, X.shape[0] - 1, 7):
        acc = ref.rhs(0.0, X[k], q[k], slope[k - 1], 0.0)[7:]
        tire = ref.tire(X[k, :4], X[k, 7:11], q[k], slope[k - 1])
        expect = [acc[4], acc[5], acc[6], acc[0], tire[3] - ref.f_static[3], X[k, 2] - q[k, 2],
                  X[k, 11] + ref.side[1] * X[k, 12] + ref.lever[1] * X[k, 13] - X[k, 8]]  # fmt: skip
        np.testing.assert_allclose(Y[k], expect, rtol=1e-7, atol=1e-6)
