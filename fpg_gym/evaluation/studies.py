"""What every guidance-strength study's gamma rule needs first: its unguided row and its ``tg`` rows.

The rules themselves (``choose_gamma``) live with each task's study (:mod:`fpg_gym.tasks.maze2d.study`,
:mod:`fpg_gym.tasks.pusht.study`, :mod:`fpg_gym.tasks.imagenav.guidance_study`); they differ in the metrics they
trade off, not in this part.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["baseline_and_tg_rows"]


def baseline_and_tg_rows(study: dict[str, Any], rows: list[dict[str, Any]], what: str,
                         keep: Callable[[dict[str, Any]], bool] = lambda row: True,
                         ) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The unguided row of ``rows`` and its ``tg`` rows (those ``keep`` accepts), sorted by gamma.

    Args:
        study: the study dict; its ``seed_range`` must be ``"validation"`` (gamma is never chosen on test seeds).
        rows: the study's rows (each with ``method`` and ``gamma``).
        what: what the seeds are, for the error message ("seeds", "maps", "routes").
        keep: which ``tg`` rows count (e.g. one step rule).

    Raises:
        ValueError: the study is not a validation study, or lacks the unguided row or every kept ``tg`` row.
    """
    if study.get("seed_range") != "validation":
        raise ValueError(f"gamma is chosen on a validation study, not on {study.get('seed_range')!r} {what}")
    base = [r for r in rows if r["method"] == "none"]
    tg = sorted((r for r in rows if r["method"] == "tg" and keep(r)), key=lambda r: r["gamma"])
    if not base or not tg:
        raise ValueError("choosing gamma needs the study's unguided row and its tg rows")
    return base[0], tg
