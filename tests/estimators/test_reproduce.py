"""P1 reproduction: rows, protocol (train on 850, score on the 400 held-out samples only), CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from estimators.app.cmd_reproduce import _run_reproduce
from estimators.evaluation import paper_replication as reproduce


def test_scores_use_only_the_400_held_out_samples():
    rng = np.random.default_rng(0)
    y = rng.normal(size=1250)
    pred = y.copy()
    pred[: reproduce.N_TRAIN] += rng.normal(size=reproduce.N_TRAIN) * 10  # garbage on the training part
    s = reproduce._scores(pred, y)
    assert s["R"] == pytest.approx(1.0) and s["rmse_m"] == pytest.approx(0.0)
    pred[-1] += 1.0  # but any error on the held-out part counts
    assert reproduce._scores(pred, y)["rmse_m"] == pytest.approx(1.0 / np.sqrt(400))


def test_estimators_are_fitted_on_the_first_850_samples_only(monkeypatch):
    seen = []
    original = reproduce.NARXEstimator.fit

    def spy(self, u, y):
        seen.append((len(u), len(y)))
        return original(self, u, y)

    monkeypatch.setattr(reproduce.NARXEstimator, "fit", spy)
    rows, _, _ = reproduce.run_p1(1, classes=("B",))
    assert seen and all(s == (850, 850) for s in seen)
    keys = {"protocol", "method", "inputs", "mode", "road_class", "noise", "R", "rmse_m", "max_rel_err"}
    assert all(keys <= set(r) for r in rows)
    assert {r["mode"] for r in rows} == {"open_loop", "closed_loop"}
    narx_open = [r for r in rows if r["method"] == "NARX" and r["mode"] == "open_loop"]
    assert all(0.9 < r["R"] <= 1.0 for r in narx_open)  # the paper's open-loop protocol is easy
    assert all(r["protocol"] == "P1" for r in rows)


def test_reproduce_command_writes_json_and_figures(tmp_path, capsys):
    class Args:
        json = str(tmp_path / "p1.json")
        out = str(tmp_path / "figs")
        seeds = 1
        no_figures = False

    assert _run_reproduce(Args()) == 0
    rows = json.loads((tmp_path / "p1.json").read_text())
    assert len(rows) == 2 * 2 * (2 + 2 + 1)  # classes × noise × (NARX, NARX-7ch open+closed, BP)
    assert len(list((tmp_path / "figs").glob("*.png"))) == 10
    assert "paper_R" in capsys.readouterr().out
