"""Evaluation: metrics, the physical limit, seeded datasets, and the protocols.

* :mod:`~estimators.evaluation.metrics` — R, RMSE, NRMSE, band scores, IRI, ISO class;
* :mod:`~estimators.evaluation.bound` — the non-causal physical limit ``R_max``;
* :mod:`~estimators.evaluation.datasets` — the one record generator, with disjoint split streams;
* :mod:`~estimators.evaluation.paper_replication` — the paper's protocol (open and closed loop);
* :mod:`~estimators.evaluation.deployable` — deployable (P2) and offline (P3) estimation on held-out roads.

Submodules are not imported here (``metrics`` stays free of torch).
"""
