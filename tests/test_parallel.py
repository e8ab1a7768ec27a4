"""road_env.parallel: serial ≡ Ray (2 local workers) bit for bit for the commands that use it, task order kept,
one shared memo, one-line errors; and the RLlib smoke run evaluated through the evaluate-agents table.

All Ray tests share one local Ray instance of 2 CPUs (module fixture): a start costs seconds.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import subprocess
import sys
import time

import numpy as np
import pytest

from road_env.parallel import Engine, ordered_map


def _slow_square(x: int) -> int:
    time.sleep(0.05 * (3 - x))  # the first tasks finish last
    return x * x


def _fail_on_two(x: int) -> int:
    if x == 2:
        raise KeyError(f"task {x} failed")
    return x


def _memo_task(cache, key: str) -> tuple[int, float]:
    import os

    if key not in cache:
        time.sleep(0.2)  # long enough for the other worker to ask for the same key meanwhile
        cache[key] = (os.getpid(), float(np.random.default_rng().random()))
    return cache[key]


def test_serial_map_keeps_order_without_importing_ray():
    code = (
        "import sys; from road_env.parallel import ordered_map; "
        "assert ordered_map(pow, [(2, 3), (3, 2)], star=True, progress=False) == [8, 9]; "
        "assert 'ray' not in sys.modules, 'serial map imported ray'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_bad_engine_settings_and_missing_ray(monkeypatch):
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        Engine(workers=0)
    with pytest.raises(ValueError, match="not a Ray address"):
        Engine(workers=1, address="not an address")
    monkeypatch.setattr("road_env.parallel.os.cpu_count", lambda: 2)
    with pytest.raises(
        ValueError, match=r"workers=64 is more than this machine's 2 CPU cores.*--ray-address"
    ):
        Engine(workers=64)
    Engine(workers=2)
    Engine(workers=64, address="127.0.0.1:1")  # a cluster's CPUs, not this machine's
    monkeypatch.undo()
    with pytest.raises(ValueError, match="permutation"):
        ordered_map(abs, [1, 2], submit_order=[0, 0], workers=2, progress=False)
    if importlib.util.find_spec("ray") is not None:  # nothing listens on port 1: one line, in seconds
        with pytest.raises(ValueError, match=r"cannot connect to the Ray cluster at '127.0.0.1:1'"):
            ordered_map(abs, [1, 2], address="127.0.0.1:1", progress=False)
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now fails as if it were not installed
    with pytest.raises(ValueError, match=r"pip install road-env\[ray\]"):
        ordered_map(abs, [1, 2], workers=2, progress=False)


def test_cli_bad_ray_address_is_one_line(capsys, tmp_path):
    from road_env.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--quick", "--ray-address", "nohost"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "'nohost' is not a Ray address" in err and "HOST:PORT" in err
    out = str(tmp_path / "p.zip")
    assert main(["train-agent", "--backend", "rllib", "--resume", "--out", out]) == 2  # before Ray starts
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--resume, --set and --timesteps are SB3 only" in err


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield Engine(workers=2)
    ray.shutdown()


def test_ray_map_order_errors_and_shared_memo(ray_local):
    assert ray_local.map(_slow_square, range(4), progress=False) == [0, 1, 4, 9]
    assert ray_local.map(_slow_square, range(4), progress=False, submit_order=[3, 2, 1, 0]) == [0, 1, 4, 9]
    with pytest.raises(KeyError, match="task 2 failed"):  # the task's own exception, not a Ray wrapper
        ray_local.map(_fail_on_two, range(4), progress=False)
    with ray_local:
        cache = ray_local.shared_cache()
        got = ray_local.map(_memo_task, [(cache, "a")] * 4 + [(cache, "b")] * 2, star=True, progress=False)
    assert len(set(got[:4])) == 1 and len(set(got[4:])) == 1  # each key computed once, by one worker
    assert got[0] != got[4]


def test_train_estimator_serial_equals_ray(ray_local):
    from estimators.training.wiener import TrainConfig, train_estimator

    cfg = TrainConfig(hours=8 * 2 * 10 / 3600, record_s=10.0, chunk=2, window_s=2.0, lag_s=0.2)
    assert cfg.n_chunks == 8
    serial, _ = train_estimator(cfg, None, progress=False)
    par, info = train_estimator(cfg, None, progress=False, engine=ray_local)
    assert info["n_records"] == cfg.n_records
    np.testing.assert_array_equal(serial.coef_, par.coef_)  # bit for bit
    other, _ = train_estimator(dataclasses.replace(cfg, seed=1), None, progress=False)
    assert not np.array_equal(other.coef_, serial.coef_)  # the comparison can fail


def _same_rows(a: list[dict], b: list[dict]) -> bool:
    def eq(x, y):
        return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))

    return len(a) == len(b) and all(
        ra.keys() == rb.keys() and all(eq(ra[k], rb[k]) for k in ra) for ra, rb in zip(a, b, strict=True)
    )


def test_evaluate_agents_serial_equals_ray(ray_local):
    from agents.tasks.semi_active.table import evaluate

    kw = {"rows": ["passive", "skyhook"], "conditions": [("B", 60.0), ("C", 100.0)], "n_episodes": 1}
    serial = evaluate(**kw)
    par = evaluate(**kw, engine=ray_local)
    assert len(serial) == 4 and _same_rows(serial, par)
    assert [r["controller"] for r in par] == ["passive", "passive", "skyhook", "skyhook"]


@pytest.mark.slow
def test_quick_evaluate_serial_equals_ray(ray_local):
    from estimators.evaluation.deployable import evaluate

    serial = evaluate(quick=True, progress=False)
    par = evaluate(quick=True, progress=False, engine=ray_local)
    assert len(serial) > 20 and _same_rows(serial, par)


def test_rllib_sac_smoke_run_evaluates_in_the_agents_table(ray_local, tmp_path):
    pytest.importorskip("ray.rllib")
    from agents.policy_io import load_policy
    from agents.rllib import register_envs, task_env_name, train_rllib
    from agents.tasks.semi_active.table import evaluate

    names = register_envs()
    assert task_env_name("semi-active") in names and "road_env/FullCar-v0" in names
    assert "road_env/ActivePreview-v0" in names
    rec = train_rllib(tmp_path / "sac_none.zip", algo="sac", iterations=2, num_env_runners=1, fast=True)
    assert rec["backend"] == "rllib" and rec["timesteps"] > 0
    policy = load_policy(tmp_path / "sac_none.zip")
    obs = np.zeros(policy.module.observation_space.shape, np.float32)
    action, _ = policy.predict(obs, deterministic=True)
    assert action.shape == (4,) and np.all(np.abs(action) <= 1.0)
    rows = evaluate(rows=["agent-no-road"], policy_dir=tmp_path, conditions=[("B", 60.0)], n_episodes=1)
    assert len(rows) == 1 and math.isfinite(rows[0]["wk_rms_heave"]) and rows[0]["wk_rms_heave"] > 0
