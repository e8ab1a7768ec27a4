"""``road-env`` subcommands of the estimators package (registered through the ``road_env.commands`` entry point).

One module per command group: :mod:`~estimators.app.cmd_reproduce` (``reproduce``, ``bound``),
:mod:`~estimators.app.cmd_evaluate` (``train-estimator``, ``evaluate``), :mod:`~estimators.app.cmd_estimate`
(``estimate``) and :mod:`~estimators.app.cmd_roughness` (``evaluate-roughness``)."""

from __future__ import annotations

from estimators.app import cmd_estimate, cmd_evaluate, cmd_reproduce, cmd_roughness

COMMANDS = [*cmd_reproduce.COMMANDS, *cmd_evaluate.COMMANDS, *cmd_estimate.COMMANDS, *cmd_roughness.COMMANDS]
