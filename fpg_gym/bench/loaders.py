"""``fpg-gym bench loaders``: our loaders and sampler beside each checkpoint's own library, on the same file.

For every checkpoint family with a committed fixture (``tests/data``: LeRobot 0.6.1 and 0.5.1 state and
image folders, Diffusion Policy low-dim, image and hybrid ``.ckpt`` files), one row compares

* **load**: :func:`~fpg_gym.policies.load_policy` against the library's own loading (LeRobot:
  ``DiffusionPolicy.from_pretrained`` plus its processor pipelines; Diffusion Policy: ``torch.load`` of the
  workspace payload, ``hydra.utils.instantiate(cfg.policy)``, ``load_state_dict``);
* **one unguided action chunk**, at batch 1 and at K = 4, with the checkpoint's scheduler and step count
  and the same initial noise: ours is what :class:`~fpg_gym.wrappers.FPGPolicyWrapper` runs with
  ``method="none"`` (``encode`` under ``no_grad``, :meth:`GuidedSampler.sample` with ``num_candidates=K``
  and no TFDS tail, ``unnormalize_action``; blending left out); theirs is the library's chunk call on K
  copies of the observation (LeRobot: preprocessor, ``generate_actions``, postprocessor; DP:
  ``predict_action``), under ``torch.no_grad()``. At K = 4 ours encodes the observation once and repeats the
  conditioning, as the wrapper does; theirs encodes the four copies.

The source libraries are never dependencies of fpg-gym and live in scratch environments, so theirs runs in
a worker process (:mod:`fpg_gym.bench.loaders_worker`, which imports only the library and torch) under a
*reference python* (``--reference-python``, repeatable; by default this interpreter). Ours runs in this
process. The two sides alternate call by call, in an order that flips every round, so machine noise hits
both; while one side runs the other waits on a pipe. Both use ``threads`` torch threads. Each fixture is
timed against the first reference python whose library matches the one that wrote it (LeRobot: the same
minor version; Diffusion Policy: importable, with robomimic for the hybrid policy); with none, the row has
``"theirs": null`` and a ``reason``, never a made-up number. ``max_abs_action_diff`` checks that both sides
computed the same executed actions (env units).

Reported per side: medians (ms) of the load and of the chunk (``chunk_ms_b1`` / ``chunk_ms_b4``: the whole call;
``sampler_ms_*``: the sampling alone: our :meth:`GuidedSampler.sample`, LeRobot's ``generate_actions``, DP's
``predict_action``); ``ratio_ours_over_theirs`` is the ratio of the medians (the target: <= 1.0 each), and
``ratio_paired_median`` the median of the per-round ratios (less sensitive to slow drifts of the machine), and
``ratio_paired_quartiles`` their first and third quartiles, per chunk (how far one round's ratio moves).
"""

from __future__ import annotations

import json
import lzma
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["FIXTURES", "BATCHES", "bench_loaders", "summarize"]

#: the batch sizes of a row: batch 1, and K = 4 candidates (ours) / four copies of the observation (theirs)
BATCHES = (1, 4)
SEED = 1234
WORKER = Path(__file__).with_name("loaders_worker.py")
DATA = Path(__file__).resolve().parents[2] / "tests" / "data"


@dataclass(frozen=True)
class Fixture:
    name: str
    family: str
    library: str  # "lerobot" | "diffusion_policy"


FIXTURES = (
    Fixture("lerobot06_state_ddim", "lerobot-state", "lerobot"),
    Fixture("lerobot06_image_sep_bn", "lerobot-image", "lerobot"),
    Fixture("lerobot05_state_ddim", "lerobot-state", "lerobot"),
    Fixture("lerobot05_image_sep_gn", "lerobot-image", "lerobot"),
    Fixture("dp_lowdim_tiny", "dp-lowdim", "diffusion_policy"),
    Fixture("dp_image_tiny", "dp-image", "diffusion_policy"),
    Fixture("dp_hybrid_tiny", "dp-hybrid", "diffusion_policy"),
)


class _WorkerProcess:
    """One reference python running ``loaders_worker.py``: request / answer, one JSON line each."""

    def __init__(self, python: str, threads: int, log: Path) -> None:
        import os

        env = {**os.environ, "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}
        env.pop("PYTHONPATH", None)  # the worker needs the library, not this checkout
        self.python = python
        self.log_path = log
        self._log = log.open("w")
        try:
            self.proc = subprocess.Popen([python, str(WORKER)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=self._log, text=True, env=env, cwd=str(log.parent))
        except OSError as err:
            self._log.close()
            raise ValueError(f"cannot run the reference python {python!r}: {err.strerror or err}") from None

    def ask(self, op: str, **fields: Any) -> dict[str, Any]:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        try:
            self.proc.stdin.write(json.dumps({"op": op, **fields}) + "\n")
            self.proc.stdin.flush()
            line = self.proc.stdout.readline()
        except BrokenPipeError:
            line = ""
        if not line:
            tail = self.log_path.read_text(errors="replace").strip().splitlines()[-3:]
            raise RuntimeError(f"the worker under {self.python} exited: {' | '.join(tail) or 'no output'}")
        answer = json.loads(line)
        if not answer.pop("ok"):
            raise RuntimeError(answer["error"])
        return answer

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.ask("quit")
            except (RuntimeError, OSError, ValueError):
                pass
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()


def _materialize(fixture: Fixture, data: Path, into: Path) -> Path:
    """The checkpoint exactly as its library wrote it (``.xz`` fixtures decompressed into ``into``)."""
    if fixture.library == "lerobot":
        src = data / fixture.name
        if not src.is_dir():
            raise ValueError(f"fixture folder {src} not found")
        dst = into / fixture.name
        shutil.copytree(src, dst)
        packed = dst / "model.safetensors.xz"
        if packed.exists():
            (dst / "model.safetensors").write_bytes(lzma.decompress(packed.read_bytes()))
            packed.unlink()
        return dst
    plain, packed = data / f"{fixture.name}.ckpt", data / f"{fixture.name}.ckpt.xz"
    dst = into / plain.name
    if plain.is_file():
        shutil.copyfile(plain, dst)
    elif packed.is_file():
        dst.write_bytes(lzma.decompress(packed.read_bytes()))
    else:
        raise ValueError(f"fixture {plain} (or .xz) not found")
    return dst


def _observation(fixture: Fixture, data: Path, n_obs_steps: int) -> dict[str, Any]:
    """Row 0 of the fixture's reference observation, ``(1, n_obs_steps, ...)`` float32 (images ``/ 255``)."""
    import numpy as np

    out = {}
    with np.load(data / f"{fixture.name}_reference.npz") as ref:
        for key in ref.files:
            if key != "obs" and not key.startswith("obs/"):
                continue
            value = ref[key][:1, :n_obs_steps]
            value = value.astype(np.float32) / 255.0 if value.dtype == np.uint8 else value.astype(np.float32)
            out["obs" if key == "obs" else key[4:]] = value
    return out


def _writer(fixture: Fixture, data: Path) -> str | None:
    meta = json.loads((data / f"{fixture.name}_reference.json").read_text())
    if fixture.library == "lerobot":
        return meta["versions"]["lerobot"]
    return meta.get("diffusion_policy_commit")


def _match(fixture: Fixture, writer: str | None, probes: list[dict[str, Any]]) -> tuple[int | None, str]:
    """Index of the reference python that can run ``fixture`` with its own library, or None and why not."""
    seen = ", ".join(f"{p['executable']}: {p.get('error') or _libraries(p)}" for p in probes)
    if fixture.library == "lerobot":
        minor = ".".join(str(writer).split(".")[:2])
        for i, p in enumerate(probes):
            if p.get("lerobot") and ".".join(p["lerobot"].split(".")[:2]) == minor:
                return i, ""
        return None, f"lerobot {minor}.x (this checkpoint was written by lerobot {writer}) is not importable in any " \
                     f"reference python ({seen})"
    need_robomimic = fixture.family == "dp-hybrid"
    for i, p in enumerate(probes):
        if p.get("diffusion_policy") and (p.get("robomimic") or not need_robomimic):
            return i, ""
    what = "diffusion_policy" + (" with robomimic" if need_robomimic else "")
    return None, f"{what} is not importable in any reference python ({seen}; --dp-src names the DP sources)"


def _libraries(p: dict[str, Any]) -> str:
    found = [f"lerobot {p['lerobot']}"] if p.get("lerobot") else []
    if p.get("diffusion_policy"):
        found.append("diffusion_policy" + (f" + robomimic {p['robomimic']}" if p.get("robomimic") else ""))
    elif p.get("diffusion_policy_missing") and "diffusion_policy" not in p["diffusion_policy_missing"]:
        found.append(f"diffusion_policy without {', '.join(p['diffusion_policy_missing'])}")
    return ", ".join(found) or "no lerobot, no diffusion_policy"


def _ms(values: list[float]) -> float:
    return round(1000.0 * statistics.median(values), 4)


def bench_loaders(repeats: int = 20, load_repeats: int = 5, warmup: int = 2, threads: int = 1,
                  reference_pythons: list[str] | tuple[str, ...] | None = None, dp_src: str | None = None,
                  checkpoints: list[str] | tuple[str, ...] | None = None, data: str | Path | None = None,
                  progress: bool = True) -> dict[str, Any]:
    """Run the loaders benchmark; returns ``{"rows": [...], ...}`` (see the module docstring)."""
    for name, value, low in (("repeats", repeats, 1), ("load_repeats", load_repeats, 1), ("warmup", warmup, 0),
                             ("threads", threads, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    known = {f.name: f for f in FIXTURES}
    names = list(checkpoints) if checkpoints else list(known)
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise ValueError(f"checkpoints must name some of {list(known)}, got {names}")
    data = Path(data) if data is not None else DATA
    if not data.is_dir():
        raise ValueError(f"fixture folder {data} not found (the fixtures live in the repository's tests/data)")
    pythons = list(reference_pythons) if reference_pythons else [sys.executable]
    dp_src = str(Path(dp_src).expanduser().resolve()) if dp_src else None

    import torch
    from tqdm.auto import tqdm

    previous_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    started = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory(prefix="fpg_bench_loaders_") as tmp:
        tmp_path = Path(tmp)
        workers: list[_WorkerProcess] = []
        try:
            for i, python in enumerate(pythons):
                workers.append(_WorkerProcess(python, threads, tmp_path / f"worker{i}.log"))
            probes = []
            for worker in workers:
                try:
                    probes.append(worker.ask("probe", dp_src=dp_src))
                    worker.ask("setup", threads=threads)
                except RuntimeError as err:
                    probes.append({"executable": worker.python, "error": str(err)})
            for name in tqdm(names, desc="bench loaders", disable=not progress):
                fixture = known[name]
                rows.append(_bench_fixture(fixture, data, tmp_path, workers, probes, repeats, load_repeats,
                                           warmup))
        finally:
            for worker in workers:
                worker.close()
            torch.set_num_threads(previous_threads)
    return {
        "what": "load time and one unguided action chunk: fpg-gym's loaders + GuidedSampler(method='none') vs "
                "each checkpoint's own library, interleaved call by call",
        "device": f"cpu ({platform.processor() or platform.machine()}), {threads} threads, torch {torch.__version__}",
        "python": platform.python_version(),
        "torch_threads": threads,
        "repeats": repeats,
        "load_repeats": load_repeats,
        "warmup": warmup,
        "batch_sizes": list(BATCHES),
        "seed": SEED,
        "ours": {"executable": sys.executable,
                 "versions": {n: _dist_version(n) for n in ("torch", "diffusers", "safetensors", "numpy")}},
        "reference_pythons": probes,
        "target": "ours / theirs <= 1.0 for the chunk at batch 1 and at K = 4, and for the load time",
        "seconds": round(time.perf_counter() - started, 1),
        "rows": rows,
    }


def _dist_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _bench_fixture(fixture: Fixture, data: Path, tmp: Path, workers: list[_WorkerProcess],
                   probes: list[dict[str, Any]], repeats: int, load_repeats: int, warmup: int) -> dict[str, Any]:
    import numpy as np
    import torch

    from fpg_gym.policies.loading import checkpoint_sha256, load_policy
    from fpg_gym.wrappers.sampler import FPGConfig, GuidedSampler

    path = _materialize(fixture, data, tmp)
    writer = _writer(fixture, data)
    index, reason = _match(fixture, writer, probes)
    worker = workers[index] if index is not None else None
    theirs_library = None
    if worker is not None:
        probe = probes[index]
        theirs_library = (f"lerobot {probe['lerobot']}" if fixture.library == "lerobot" else
                          "diffusion_policy" + (f" {probe['diffusion_policy_commit'][:12]}"
                                                if probe.get("diffusion_policy_commit") else "")
                          + (f" + robomimic {probe['robomimic']}" if fixture.family == "dp-hybrid" else ""))

    def theirs(op: str, **fields: Any) -> dict[str, Any] | None:
        nonlocal worker, reason
        if worker is None:
            return None
        try:
            return worker.ask(op, **fields)
        except RuntimeError as err:  # the library cannot run this checkpoint here: say so, time ours alone
            worker, reason = None, f"{theirs_library} failed: {' '.join(str(err).split())[:400]}"
            return None

    # ---- load: one untimed warm-up each (imports, first-touch), then alternating timed loads
    policy = load_policy(path)
    theirs("load", library=fixture.library, path=str(path))
    load_ours, load_theirs = [], []
    for r in range(load_repeats):
        for side in (("ours", "theirs") if r % 2 == 0 else ("theirs", "ours")):
            if side == "ours":
                start = time.perf_counter()
                policy = load_policy(path)
                load_ours.append(time.perf_counter() - start)
            else:
                answer = theirs("load", library=fixture.library, path=str(path))
                if answer is not None:
                    load_theirs.append(answer["load_s"])

    # ---- chunks
    obs_np = _observation(fixture, data, policy.n_obs_steps)
    obs_file = tmp / f"{fixture.name}_obs.npz"
    np.savez(obs_file, **obs_np)
    theirs("obs", path=str(obs_file))
    obs = {k: torch.from_numpy(v) for k, v in obs_np.items()}
    defaults = policy.sampler_defaults()
    samplers = {k: GuidedSampler(policy, FPGConfig(method="none", num_candidates=k, tail_steps=0, seed=0,
                                                   **defaults)) for k in BATCHES}
    lerobot_noise = fixture.library == "lerobot"
    start_index, n_exec = policy.action_start, policy.n_action_steps

    def ours_chunk(k: int) -> tuple[float, float, torch.Tensor]:
        gen = torch.Generator().manual_seed(SEED)
        noise = torch.randn((k, policy.horizon, policy.action_dim), generator=gen)
        step_gen = torch.Generator().manual_seed(SEED + 1) if lerobot_noise else gen
        start = time.perf_counter()
        with torch.no_grad():
            cond = policy.encode(obs)
        core = time.perf_counter()
        result = samplers[k].sample(cond, initial_noise=noise, generator=step_gen)
        core = time.perf_counter() - core
        with torch.no_grad():
            env = policy.unnormalize_action(result.actions.detach())
        seconds = time.perf_counter() - start
        return seconds, core, env[0, :, start_index:start_index + n_exec]

    chunk_ours: dict[int, list[tuple[float, float]]] = {k: [] for k in BATCHES}
    chunk_theirs: dict[int, list[tuple[float, float]]] = {k: [] for k in BATCHES}
    last_ours: dict[int, torch.Tensor] = {}
    last_theirs: dict[int, list] = {}
    for r in range(warmup + repeats):
        for k in BATCHES:
            for side in (("ours", "theirs") if r % 2 == 0 else ("theirs", "ours")):
                if side == "ours":
                    seconds, core, last_ours[k] = ours_chunk(k)
                    if r >= warmup:
                        chunk_ours[k].append((seconds, core))
                else:
                    answer = theirs("chunk", batch=k, seed=SEED)
                    if answer is not None:
                        last_theirs[k] = answer["action"]
                        if r >= warmup:
                            chunk_theirs[k].append((answer["seconds"], answer["core_seconds"]))

    ours_side: dict[str, Any] = {"load_ms": _ms(load_ours)}
    for k in BATCHES:
        ours_side[f"chunk_ms_b{k}"] = _ms([s for s, _ in chunk_ours[k]])
        ours_side[f"sampler_ms_b{k}"] = _ms([c for _, c in chunk_ours[k]])
    theirs_side: dict[str, Any] | None = None
    ratio = paired = spread = diff = None
    if worker is not None and load_theirs and all(chunk_theirs[k] for k in BATCHES):
        theirs_side = {"load_ms": _ms(load_theirs)}
        for k in BATCHES:
            theirs_side[f"chunk_ms_b{k}"] = _ms([s for s, _ in chunk_theirs[k]])
            theirs_side[f"sampler_ms_b{k}"] = _ms([c for _, c in chunk_theirs[k]])
        ratio = {"load": round(ours_side["load_ms"] / theirs_side["load_ms"], 4)}
        for k in BATCHES:
            ratio[f"chunk_b{k}"] = round(ours_side[f"chunk_ms_b{k}"] / theirs_side[f"chunk_ms_b{k}"], 4)
        paired = {"load": round(statistics.median(o / t for o, t in zip(load_ours, load_theirs, strict=False)), 4)}
        spread = {}  # quartiles of the per-round ratios: how far one round's ratio moves
        for k in BATCHES:
            rounds = [o / t for (o, _), (t, _) in zip(chunk_ours[k], chunk_theirs[k], strict=True)]
            paired[f"chunk_b{k}"] = round(statistics.median(rounds), 4)
            spread[f"chunk_b{k}"] = ([round(q, 4) for q in statistics.quantiles(rounds, n=4)[::2]]
                                     if len(rounds) > 1 else [round(rounds[0], 4)] * 2)
        diff = {f"b{k}": float((last_ours[k].double() - torch.tensor(last_theirs[k], dtype=torch.float64))
                               .abs().max()) for k in BATCHES}
        reason = None
    elif not reason:
        reason = "no timings from the reference library"
    return {
        "checkpoint": fixture.name,
        "family": fixture.family,
        "written_by": (f"lerobot {writer}" if fixture.library == "lerobot"
                       else f"diffusion_policy {str(writer)[:12]}"),
        "theirs_library": theirs_library if theirs_side is not None else None,
        "sha256": checkpoint_sha256(path),
        "scheduler": defaults["scheduler"],
        "num_inference_steps": defaults["num_inference_steps"],
        "horizon": policy.horizon,
        "ours": ours_side,
        "theirs": theirs_side,
        "reason": reason,
        "ratio_ours_over_theirs": ratio,
        "ratio_paired_median": paired,
        "ratio_paired_quartiles": spread,
        "max_abs_action_diff": diff,
        "target_met": None if ratio is None else all(v <= 1.0 for v in ratio.values()),
    }


def summarize(result: dict[str, Any]) -> str:
    """Markdown table of a ``bench loaders`` result."""
    lines = ["| checkpoint | theirs | load ms ours / theirs | chunk ms B=1 ours / theirs | "
             "chunk ms K=4 ours / theirs | ratios load, B=1, K=4 |", "|---" * 6 + "|"]
    for r in result["rows"]:
        o, t, q = r["ours"], r["theirs"], r["ratio_ours_over_theirs"]
        if t is None:
            lines.append(f"| {r['checkpoint']} | - | {o['load_ms']:.1f} / - | {o['chunk_ms_b1']:.1f} / - | "
                         f"{o['chunk_ms_b4']:.1f} / - | {r['reason']} |")
            continue
        lines.append(f"| {r['checkpoint']} | {r['theirs_library']} | {o['load_ms']:.1f} / {t['load_ms']:.1f} | "
                     f"{o['chunk_ms_b1']:.1f} / {t['chunk_ms_b1']:.1f} | {o['chunk_ms_b4']:.1f} / "
                     f"{t['chunk_ms_b4']:.1f} | {q['load']:.2f}, {q['chunk_b1']:.2f}, {q['chunk_b4']:.2f} |")
    return "\n".join(lines)
