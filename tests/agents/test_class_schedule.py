"""Where class matters (agents.tasks.class_schedule.schedule): the damper compensation against the passive car, the band variance
against a synthesized road, homogeneity on the linear car and its break on the nonlinear one, the wheel-motion
roughness under control, the schedule's choice of gain, and the CLI table."""

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import road_env  # noqa: F401
from agents.observation import SENSORS
from agents.tasks.class_schedule.schedule import (
    DamperCompensation,
    RunningRoughness,
    ScheduledSkyhook,
    WheelRoughness,
    band_variance_per_gd,
)
from agents.tasks.class_schedule.table import make_env, tune_gains
from agents.tasks.semi_active.controllers import SkyhookController
from agents.tasks.semi_active.env import ENV_ID, task_env_kwargs
from estimators.band import highpass_distance
from road_env.road import synthesize_elevations
from road_env.road.iso8608 import gd_n0


def _compensation_errors(vehicle, steps=600):
    kw = task_env_kwargs(road_class="C", speed_kmh=60.0, vehicle=vehicle, duration_s=steps * 0.01)
    env = DamperCompensation(gym.make(ENV_ID, **kw))
    passive = gym.make(ENV_ID, **{**kw, "control": "passive"})
    rng = np.random.default_rng(0)
    env.reset(seed=3)
    passive.reset(seed=3)
    comp, raw, ref = [], [], []
    for _ in range(steps):
        obs, *_, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        comp.append(obs[:3])
        raw.append(info["raw_obs"][:3])
        ref.append(passive.step(0)[0][:3])
    comp, raw, ref = map(np.asarray, (comp, raw, ref))
    scale = ref.std(axis=0)
    return (comp - ref).std(axis=0) / scale, (raw - ref).std(axis=0) / scale


def test_damper_compensation_recovers_the_passive_car():
    """Linear car, random damping commands: the compensated heave/roll/pitch accelerations equal the passive
    car's on the same road to a few % of their RMS (the raw ones differ by 25-33 %)."""
    comp, raw = _compensation_errors(None)
    assert (raw > 0.2).all()
    assert (comp < 0.08).all(), comp


def test_damper_compensation_refuses_what_it_cannot_do():
    with pytest.raises(ValueError, match="semi-active"):
        DamperCompensation(gym.make(ENV_ID, control="active", sensors=SENSORS))
    with pytest.raises(ValueError, match="missing"):
        DamperCompensation(gym.make(ENV_ID, control="semi_active", sensors=("heave_acc",)))


def test_band_variance_matches_a_synthesized_road():
    """The band variance per unit Gd(n0) from the ISO formula equals that of a long synthesized road through the
    causal band (independent: the road synthesis and scipy's filter)."""
    dx = 0.1
    road = np.ravel(synthesize_elevations(gd_n0("C"), 400_000, dx, np.random.default_rng(1))[0])
    hp = highpass_distance(road, dx, causal=True)[2000:]
    assert np.var(hp) / gd_n0("C") == pytest.approx(band_variance_per_gd(), rel=0.08)


def test_linear_car_is_homogeneous_nonlinear_is_not():
    """Skyhook on an ISO road: on the linear car Wk heave / passive is the same on class B and D (exact scaling
    of one road), so the best gain cannot depend on the class; on the nonlinear car it does."""
    grid = (3000.0, 10000.0)
    lin = tune_gains("linear", ("B", "D"), grid, seeds=(0,), duration_s=4.0)["wk_vs_passive"]
    for g in grid:
        assert lin["B"][g] == pytest.approx(lin["D"][g], rel=1e-9)
    nl = tune_gains("nonlinear", ("B", "D"), grid, seeds=(0,), duration_s=4.0)["wk_vs_passive"]
    assert abs(nl["D"][10000.0] / nl["B"][10000.0] - 1) > 0.05


@pytest.mark.parametrize("vehicle", [None, "nonlinear"])
def test_wheel_roughness_reads_the_class_under_control(vehicle):
    """Under a hard skyhook the wheel-motion roughness still reads the road's Gd(n0) (within the class bin of a
    40 s stretch) on both cars, although the dampers change the body's motion."""
    env = gym.make(
        ENV_ID, **task_env_kwargs(road_class="D", speed_kmh=60.0, vehicle=vehicle, duration_s=40.0)
    )
    ib, iv = SENSORS.index("body_vel_LF"), SENSORS.index("susp_vel_LF")
    ctrl = SkyhookController(c_sky=10000.0)
    rough = WheelRoughness(window_m=1e9)  # the whole episode
    obs, info = env.reset(seed=5)
    s0, done = info["distance"], False
    while not done:
        obs, _, term, trunc, info = env.step(ctrl.act(obs, info))
        done = term or trunc
        gd = rough.update(float(obs[ib] - obs[iv]), info["distance"] - s0, info["speed"])
        s0 = info["distance"]
    assert 0.5 < gd / gd_n0("D") < 2.0


def test_running_roughness_of_a_known_signal():
    r = RunningRoughness(window_m=50.0, unit=2.0)
    rng = np.random.default_rng(0)
    for x in rng.normal(0.0, 0.3, 20000):
        gd = r.update(float(x), 0.1)
    assert gd == pytest.approx(0.09 / 2.0, rel=0.15)


def test_schedule_takes_the_gain_of_the_class():
    env = make_env("linear", "D", 2.0)
    gains = {"B": 3000.0, "D": 10000.0}
    true = ScheduledSkyhook(gains, 3000.0, source="true")
    fixed = ScheduledSkyhook(gains, 3000.0, source="fixed")
    obs, info = env.reset(seed=0)
    for _ in range(50):
        obs, *_, info = env.step(fixed.act(obs, info))
    np.testing.assert_array_equal(true.act(obs, info), SkyhookController(c_sky=10000.0).act(obs, info))
    np.testing.assert_array_equal(fixed.act(obs, info), SkyhookController(c_sky=3000.0).act(obs, info))
    assert true.classes_seen[-1] == "D"
    with pytest.raises(ValueError, match="source must be one of"):
        ScheduledSkyhook(gains, 3000.0, source="psychic")
    with pytest.raises(ValueError, match="road_index"):
        ScheduledSkyhook(gains, 3000.0, source="estimated")


@pytest.mark.slow
def test_cli_class_schedule_quick(tmp_path):
    out = tmp_path / "cs.json"
    r = subprocess.run(
        [sys.executable, "-m", "agents.cli", "evaluate-agents", "--task", "class-schedule", "--quick", "--json",
         str(out)], capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    data = json.loads(out.read_text())
    cars = {row["car"] for row in data["rows"]}
    assert cars == {"linear", "nonlinear"}
    lin = [row for row in data["rows"] if row["car"] == "linear" and row["controller"] != "passive"]
    assert len({round(row["wk_rms_heave"], 9) for row in lin if row["class"] == "B"}) == 1  # homogeneous
