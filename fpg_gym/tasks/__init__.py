"""The tasks, one folder each, with the same role names in every task.

``env`` (the registered Gymnasium env, where the task has one), its simulation parts,
``expert``, ``data``, ``policy`` (the task's network), ``train``, ``metrics``, ``protocol``
(the paper-table evaluation) and ``study``. A task never imports another task (declared
exception: ``pointmaze`` uses ``maze2d``'s public API). See ``docs/architecture.md``.
"""
