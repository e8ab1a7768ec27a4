"""``road-env evaluate --quick`` runs (CI) and writes the documented JSON rows and figures."""

from __future__ import annotations

import json

from road_env.cli import main


def test_evaluate_quick(tmp_path):
    out = tmp_path / "rows.json"
    assert main(["evaluate", "--quick", "--json", str(out), "--out", str(tmp_path / "fig")]) == 0
    rows = json.loads(out.read_text())
    keys = {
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
    assert all(keys <= set(r) for r in rows)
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
