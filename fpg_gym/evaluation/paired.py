"""Paired differences between two evaluation rows run on the same episodes, per episode or per route.

Two rows of a route-suite table (``fpg-gym eval imagenav``, its ablation, ``fpg-gym study guidance --env
imagenav``) that ran the same routes with the same reset seeds pair episode by episode: episode ``j`` of route
``r`` has the same start, goal and seed in both. Their difference in a metric ``m`` is

.. math::

    \\bar d = \\frac{1}{R} \\sum_{r=1}^{R} \\bar d_r, \\qquad
    \\bar d_r = \\frac{1}{J} \\sum_{j=1}^{J} \\left(m^{A}_{rj} - m^{B}_{rj}\\right)

for ``R`` routes of ``J`` repeats each (the mean over all episodes). Its 95 % interval depends on the question:

* ``by="episode"``: a Student-t interval over the ``R J`` per-episode differences ``d_rj`` (``R J - 1``
  degrees of freedom). It treats every episode as an independent draw, which holds for the sampler noise within
  a route but not across repeats of one route: they share its start, goal and walls. It answers "on *these*
  routes, does A beat B in expectation over the sampler's noise?".
* ``by="route"``: a Student-t interval over the ``R`` per-route means ``d_r`` (``R - 1`` degrees of freedom),
  the cluster-robust interval with the route as the cluster. It answers "on new routes like these?", the
  question a user asks of a method. More repeats shrink the within-route noise but not the spread between
  routes, so this interval stops narrowing once ``J`` is large: 190 episodes on 19 routes are 19 routes.

With a deterministic row (a regression policy, the expert) the repeats of a route are identical on that side, and
only the ``by="route"`` interval accounts for it.

Pure functions of the rows' ``by_route`` mappings (``{route: {metric: [value per repeat]}}``); numpy and scipy only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from fpg_gym.core.stats import t_interval

__all__ = ["PAIRED_BY", "PairedDifference", "first_repeats", "paired_difference", "row_by_route"]

#: the two intervals :func:`paired_difference` computes
PAIRED_BY = ("episode", "route")

ByRoute = Mapping[str, Mapping[str, Sequence[float]]]


@dataclass(frozen=True)
class PairedDifference:
    """``first - second`` in one metric: the mean over episodes and its 95 % interval.

    ``by`` names the interval (:data:`PAIRED_BY`), ``units`` how many values it was computed from (episodes or
    routes), ``episodes`` and ``routes`` the size of the pairing.
    """

    metric: str
    by: str
    mean: float
    ci: tuple[float, float]
    units: int
    episodes: int
    routes: int

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["ci"] = list(self.ci)
        return out


def _values(by_route: ByRoute, route: str, metric: str, side: str) -> np.ndarray:
    entry = by_route[route]
    if metric not in entry:
        raise ValueError(f"the {side} row has no metric {metric!r} for route {route!r} (it has: {', '.join(entry)})")
    values = np.asarray(entry[metric], dtype=np.float64)
    if values.ndim != 1 or len(values) == 0:
        raise ValueError(f"expected a non-empty list of per-episode values for {metric!r} on route {route!r} "
                         f"({side} row), got shape {values.shape}")
    if not np.all(np.isfinite(values)):
        raise ValueError(f"the {side} row's {metric!r} on route {route!r} holds NaN or inf")
    return values


def paired_difference(first: ByRoute, second: ByRoute, metric: str, *,
                      by: Literal["episode", "route"] = "route") -> PairedDifference:
    """The paired difference ``first - second`` in ``metric`` and its 95 % Student-t interval.

    ``first`` / ``second``: the rows' ``by_route`` mappings, with the same routes and the same number of repeats
    per route (the same episodes), in any order. Booleans (success) count as 0 / 1. ``by="route"`` needs at
    least two routes, ``by="episode"`` at least two episodes; every route must hold the same number of repeats,
    so that the mean of the route means is the mean over episodes. Anything else is a ``ValueError`` that says
    what differs.
    """
    if by not in PAIRED_BY:
        raise ValueError(f"by must be one of {', '.join(PAIRED_BY)}, got {by!r}")
    if not isinstance(first, Mapping) or not isinstance(second, Mapping):
        raise ValueError("expected two by_route mappings {route: {metric: [values]}}")
    if set(first) != set(second):
        only = sorted(set(first) ^ set(second))
        raise ValueError(f"the rows did not run the same routes (in one row only: {', '.join(only[:5])}"
                         + (", ..." if len(only) > 5 else "") + ")")
    if not first:
        raise ValueError("the rows hold no routes")
    routes = sorted(first)
    per_route = []
    for route in routes:
        a, b = _values(first, route, metric, "first"), _values(second, route, metric, "second")
        if len(a) != len(b):
            raise ValueError(f"route {route!r} has {len(a)} episodes in the first row and {len(b)} in the second; "
                             "a paired difference needs the same episodes")
        per_route.append(a - b)
    repeats = {len(d) for d in per_route}
    if len(repeats) != 1:
        raise ValueError(f"every route must hold the same number of repeats, got {sorted(repeats)}")
    diffs = np.stack(per_route)  # (routes, repeats)
    units = diffs.mean(axis=1) if by == "route" else diffs.ravel()
    if len(units) < 2:
        raise ValueError(f"a by={by!r} interval needs at least two {by}s, got {len(units)}")
    lo, hi = t_interval(units)
    return PairedDifference(metric=metric, by=by, mean=float(diffs.mean()), ci=(lo, hi), units=len(units),
                            episodes=int(diffs.size), routes=len(routes))


def first_repeats(by_route: ByRoute, repeats: int) -> dict[str, dict[str, list[Any]]]:
    """The first ``repeats`` episodes of every route of a row: episode ``j`` of a route has the same reset seed
    in every run with the same ``seed_start``, so the first 3 repeats of a 10-repeat run pair with a 3-repeat
    run. A route with fewer episodes is a ``ValueError``."""
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    out = {}
    for route, metrics in by_route.items():
        short = {m: len(v) for m, v in metrics.items() if len(v) < repeats}
        if short:
            raise ValueError(f"route {route!r} holds fewer than {repeats} episodes ({short})")
        out[route] = {m: list(v)[:repeats] for m, v in metrics.items()}
    return out


def row_by_route(table: Mapping[str, Any], method: str) -> ByRoute:
    """A row's ``by_route`` mapping from a loaded route-suite table.

    Reads ``fpg-gym eval imagenav`` tables (``methods[method]["by_route"]``) and ``fpg-gym study guidance --env
    imagenav`` studies (``rows``: the row whose ``method`` is ``method``; give ``method@gamma``, e.g.
    ``tg@0.3``, where a study holds one method at several gammas).
    """
    if not isinstance(table, Mapping):
        raise ValueError("expected a table JSON object (eval imagenav or study guidance --env imagenav)")
    rows = table.get("methods")
    if isinstance(rows, Mapping):
        if method not in rows:
            raise ValueError(f"no row {method!r} in this table (rows: {', '.join(rows)})")
        row = rows[method]
    elif isinstance(table.get("rows"), list):
        name, _, gamma = method.partition("@")
        found = [r for r in table["rows"] if r.get("method") == name
                 and (not gamma or _same_gamma(r.get("gamma"), gamma))]
        labels = ", ".join(_study_label(r) for r in table["rows"])
        if not found:
            raise ValueError(f"no row {method!r} in this study (rows: {labels})")
        if len(found) > 1:
            raise ValueError(f"{method!r} names {len(found)} rows of this study; add @gamma (rows: {labels})")
        row = found[0]
    else:
        raise ValueError("expected a table with 'methods' (eval imagenav) or 'rows' (study guidance)")
    by_route = row.get("by_route") if isinstance(row, Mapping) else None
    if not isinstance(by_route, Mapping) or not by_route:
        raise ValueError(f"row {method!r} keeps no per-episode values by route (by_route)")
    return by_route


def _same_gamma(value: Any, text: str) -> bool:
    try:
        return value is not None and float(value) == float(text)
    except ValueError:
        raise ValueError(f"expected a number after '@' in a study row name, got {text!r}") from None


def _study_label(row: Mapping[str, Any]) -> str:
    gamma = row.get("gamma")
    return str(row.get("method")) + ("" if gamma is None else f"@{gamma:g}")
