"""``road-env evaluate --quick`` runs (CI) and writes the documented JSON rows and figures: the whole quick grid
with the NARX baseline (slow tier, about 20 s at rest), and one sensor set without the trained baselines on both
cars (default tier)."""

from __future__ import annotations

import json

import pytest

from road_env.cli import main

KEYS = {
    "protocol",
    "method",
    "car",
    "R_band_std",
    "sensors",
    "lag_s",
    "road_class",
    "speed_kmh",
    "noise",
    "R_band",
    "R_full",
    "nrmse_band",
    "R_bound_band",
}


def _no_bound(row) -> bool:
    return row["R_bound_band"] is None or row["R_bound_band"] != row["R_bound_band"]  # null or NaN


def test_evaluate_one_sensor_set_without_baselines(tmp_path):
    """Both cars, P2, P3 and the mismatch rows, each shipped method, the nonlinear car without a bound."""
    out = tmp_path / "rows.json"
    args = ["evaluate", "--quick", "--json", str(out), "--out", str(tmp_path / "fig")]
    assert main([*args, "--sensor-set", "heave_acc,pitch_acc", "--baselines", "none"]) == 0
    rows = json.loads(out.read_text())
    assert all(set(r) >= KEYS for r in rows)
    assert {r["sensors"] for r in rows} == {"heave_acc,pitch_acc"}
    methods = {r["method"] for r in rows}
    assert {"wiener", "causal_bound", "kalman", "kalman_rts", "bank", "neural"} <= methods
    assert not methods & {"narx", "bp", "arx"}
    assert {r["protocol"] for r in rows} >= {"P2", "P3"}
    assert any(r["protocol"].startswith("P2-mismatch") for r in rows)
    assert {r["car"] for r in rows} == {"linear", "nonlinear"}
    nl = [r for r in rows if r["car"] == "nonlinear"]
    assert {"wiener", "linear_retrained", "bank", "neural", "kalman"} <= {r["method"] for r in nl}
    assert all(r["protocol"] == "P2" for r in nl) and all(map(_no_bound, nl))
    linear_bound = [r["R_bound_band"] for r in rows if r["car"] == "linear" and r["method"] == "wiener"]
    assert linear_bound and all(0.0 < b <= 1.0 for b in linear_bound)
    assert list((tmp_path / "fig").glob("*.png"))


@pytest.mark.slow
def test_evaluate_quick(tmp_path):
    out = tmp_path / "rows.json"
    assert main(["evaluate", "--quick", "--json", str(out), "--out", str(tmp_path / "fig")]) == 0
    rows = json.loads(out.read_text())
    assert all(set(r) >= KEYS for r in rows)
    methods = {r["method"] for r in rows}
    assert {"wiener", "causal_bound", "kalman", "narx", "kalman_rts"} <= methods
    assert {r["protocol"] for r in rows} >= {"P2", "P3"}
    assert any(r["protocol"].startswith("P2-mismatch") for r in rows)
    # both cars; the nonlinear car's reference is the retrained linear filter, no analytic bound
    assert {r["car"] for r in rows} == {"linear", "nonlinear"}
    nl = [r for r in rows if r["car"] == "nonlinear"]
    assert {"wiener", "linear_retrained", "bank", "neural", "kalman", "narx"} <= {r["method"] for r in nl}
    no_bound = [r["R_bound_band"] is None or r["R_bound_band"] != r["R_bound_band"] for r in nl]  # NaN/null
    assert all(r["protocol"] == "P2" for r in nl) and all(no_bound)
    assert {"bank", "neural"} <= methods
    assert list((tmp_path / "fig").glob("*.png"))
