"""Write the ``training.json`` that sits beside a shipped checkpoint's model card, from its training run folder.

The record says how the checkpoint was made: the collection and training commands, the data (episodes, frames,
collection seeds, training windows), the run's planned length (``run_steps``, the learning-rate schedule's) and
the step it is shipped at (``steps``), the wall time, the final losses and the loss curve up to that step. It
reads only files the trainer wrote: ``checkpoints/step_NNNNNN/train_summary.json`` (or the run folder's own
``train_summary.json`` for the last step) and ``trainer_state.pt`` for the loss curve, loaded with
``weights_only=True``. It refuses a trainer state that stops before the shipped step, and never overwrites a
record (``--force`` to replace one on purpose).

Usage (from the repository root)::

    python tools/write_training_record.py --run vint_v3 --step 6000 \\
        --collect-command "fpg-gym collect imagenav ..." --train-command "OMP_NUM_THREADS=2 fpg-gym train ..." \\
        --out policies/builtin/imagenav_vint/training.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def training_record(run: Path, step: int, collect_command: str, train_command: str, cores: int = 2,
                    torch_threads: int = 2) -> dict[str, Any]:
    """The record of ``run`` shipped at ``step`` (see the module docstring). Raises ``ValueError`` on a mismatch."""
    import torch

    kept = run / "checkpoints" / f"step_{step:06d}" / "train_summary.json"
    summary_file = kept if kept.is_file() else run / "train_summary.json"
    if not summary_file.is_file():
        raise ValueError(f"no train_summary.json for step {step} in {run} (expected {kept})")
    summary = json.loads(summary_file.read_text())
    if summary["step"] != step:
        raise ValueError(f"{summary_file} is for step {summary['step']}, expected {step}")
    state = torch.load(run / "trainer_state.pt", weights_only=True, map_location="cpu")
    history = [[int(h[0]), *(round(float(v), 6 if i <= 2 else 4) for i, v in enumerate(h[1:], start=1))]
               for h in state["history"] if int(h[0]) <= step]
    if not history or history[-1][0] != step:
        raise ValueError(f"the trainer state's loss history does not reach step {step} "
                         f"(last entry: {history[-1][0] if history else None})")
    cfg = summary["train_config"]
    columns = ["step", "loss"] + [k[len("final_"):] for k in summary if k.startswith("final_") and k != "final_loss"]
    finals = dict(zip(columns[1:], history[-1][1:], strict=True))
    return {
        "collect_command": collect_command, "train_command": train_command,
        "episodes": summary["episodes"], "frames": summary["frames"], "data_seeds": [0, summary["episodes"] - 1],
        "target_windows": summary["target_windows"], "window_frames": summary["window_frames"],
        "steps": step, "run_steps": cfg["steps"], "train_config": cfg,
        "torch_threads": torch_threads, "cores": cores,
        "wall_time_s": round(float(summary["elapsed_s"]), 1), "step_time_s": round(float(summary["step_time_s"]), 4),
        **{f"final_{k}": v for k, v in finals.items()},
        "loss_history_columns": columns, "loss_history": history,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="the training run folder")
    parser.add_argument("--step", type=int, required=True, help="the step the checkpoint is shipped at")
    parser.add_argument("--collect-command", required=True)
    parser.add_argument("--train-command", required=True)
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--torch-threads", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--force", action="store_true", help="replace an existing record")
    args = parser.parse_args(argv)
    if args.out.exists() and not args.force:
        print(f"error: {args.out} exists; pass --force to replace it", file=sys.stderr)
        return 2
    try:
        record = training_record(args.run, args.step, args.collect_command, args.train_command, args.cores,
                                 args.torch_threads)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    args.out.write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
