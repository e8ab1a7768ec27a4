"""The active-suspension task with a wheelbase preview of the front-road estimate (``docs/active_preview.md``):
the environment (:mod:`~agents.active.env`), the classical references (:mod:`~agents.active.lq_preview`,
:mod:`~agents.active.controllers`) and the ablation table (:mod:`~agents.active.table`)."""
