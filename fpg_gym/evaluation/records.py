"""What an evaluation returns: per-episode records, their aggregate, and the merge of pieces.

Booleans aggregate to rates with Wilson intervals, numbers to means with normal intervals (95 %).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpg_gym.core.jsonio import write_json_file
from fpg_gym.core.stats import mean_interval, wilson_interval

__all__ = ["EpisodeRecord", "EvalResult", "aggregate", "jsonable", "merge_records"]


@dataclass
class EpisodeRecord:
    """One finished episode. ``metrics`` holds the env's own metrics (see the module doc)."""

    episode: int
    seed: int
    episode_return: float
    length: int
    terminated: bool
    truncated: bool
    metrics: dict[str, float | bool] = field(default_factory=dict)


@dataclass
class EvalResult:
    """Per-episode records and aggregate metrics of one :func:`evaluate` call.

    ``metrics[name]`` is ``{"mean": float, "ci": [lo, hi], "n": int, "kind": "rate" | "mean"}``;
    ``episode_return`` and ``length`` are always present. ``to_dict()`` is JSON-serialisable.
    """

    env_id: str
    agent: str
    seeds: list[int]
    num_envs: int
    episodes: list[EpisodeRecord]
    metrics: dict[str, dict[str, Any]]
    wall_time_s: float
    env_steps: int
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def mean(self, name: str) -> float:
        """The aggregate value of metric ``name``."""
        if name not in self.metrics:
            raise KeyError(f"no metric {name!r}; available: {sorted(self.metrics)}")
        return self.metrics[name]["mean"]

    def to_dict(self) -> dict[str, Any]:
        return {
            "env_id": self.env_id,
            "agent": self.agent,
            "n_episodes": len(self.episodes),
            "seeds": [self.seeds[0], self.seeds[-1]] if self.seeds else [],
            "num_envs": self.num_envs,
            "env_kwargs": jsonable(self.env_kwargs),
            "metrics": self.metrics,
            "wall_time_s": self.wall_time_s,
            "env_steps": self.env_steps,
            "episodes": [asdict(e) for e in self.episodes],
        }

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json_file(self.to_dict(), path)
        return path


def aggregate(records: Sequence[EpisodeRecord]) -> dict[str, dict[str, Any]]:
    """Mean and 95 % interval of every metric over ``records`` (rates for booleans)."""
    columns: dict[str, list] = {"episode_return": [r.episode_return for r in records],
                                "length": [float(r.length) for r in records]}
    for r in records:
        for name, value in r.metrics.items():
            columns.setdefault(name, []).append(value)
    out: dict[str, dict[str, Any]] = {}
    for name, values in columns.items():
        if len(values) != len(records):
            raise ValueError(f"metric {name!r} is missing from some episodes ({len(values)} of {len(records)})")
        if all(isinstance(v, bool | np.bool_) for v in values):
            hits = int(sum(bool(v) for v in values))
            out[name] = {"mean": hits / len(values), "ci": wilson_interval(hits, len(values)),
                         "n": len(values), "kind": "rate"}
        else:
            arr = np.asarray(values, dtype=np.float64)
            out[name] = {"mean": float(arr.mean()), "ci": mean_interval(arr), "n": len(values), "kind": "mean"}
    return out


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars and arrays turned into plain Python values (anything else as its repr)."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, str | int | float | bool) or obj is None:
        return obj
    return repr(obj)


def merge_records(name: str, env_id: str, seeds: Sequence[int], parts: Sequence[Sequence[EpisodeRecord]],
                  num_envs: int, env_kwargs: Mapping[str, Any], wall: float) -> EvalResult:
    """One :class:`EvalResult` from records evaluated in pieces, in the order of ``seeds``."""
    by_seed = {r.seed: r for part in parts for r in part}
    missing = [s for s in seeds if s not in by_seed]
    if missing:
        raise RuntimeError(f"no record came back for seeds {missing[:5]}{'...' if len(missing) > 5 else ''}")
    ordered = [EpisodeRecord(episode=i, seed=s, episode_return=by_seed[s].episode_return, length=by_seed[s].length,
                             terminated=by_seed[s].terminated, truncated=by_seed[s].truncated,
                             metrics=by_seed[s].metrics)
               for i, s in enumerate(seeds)]
    return EvalResult(env_id=env_id, agent=name, seeds=list(seeds), num_envs=num_envs, episodes=ordered,
                      metrics=aggregate(ordered), wall_time_s=wall, env_steps=sum(r.length for r in ordered),
                      env_kwargs=dict(env_kwargs))
