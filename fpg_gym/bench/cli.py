"""``fpg-gym bench cli``: start-up time of ``fpg-gym --help`` beside a bare interpreter, and what it imports.

Each sample is a fresh interpreter (``python -c``) building the parser and formatting the help, as
``fpg-gym --help`` does; the bare-interpreter samples are interleaved with them, so the ratio is
measured under the same load. The target is under 1 s on 2 cores, with no torch imported.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from typing import Any

__all__ = ["bench_cli"]

_HELP = ("import sys; from fpg_gym.cli.main import build_parser; build_parser().format_help(); "
         "print(int('torch' in sys.modules), len([m for m in sys.modules if m.startswith('fpg_gym')]))")
_BARE = "pass"


def _run(code: str) -> tuple[float, str]:
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return time.perf_counter() - start, out.strip()


def bench_cli(repeats: int = 10) -> dict[str, Any]:
    """Median wall time of ``fpg-gym --help`` and of a bare interpreter over ``repeats`` interleaved runs."""
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    help_s, bare_s, probe = [], [], ""
    for _ in range(repeats):
        seconds, probe = _run(_HELP)
        help_s.append(seconds)
        bare_s.append(_run(_BARE)[0])
    torch_loaded, fpg_modules = (int(x) for x in probe.split())
    return {
        "what": "fpg-gym --help (fresh interpreter: build the parser, format the help)",
        "repeats": repeats,
        "help_median_s": statistics.median(help_s),
        "bare_interpreter_median_s": statistics.median(bare_s),
        "help_minus_bare_s": statistics.median(h - b for h, b in zip(help_s, bare_s, strict=True)),
        "torch_imported": bool(torch_loaded),
        "fpg_gym_modules_imported": fpg_modules,
        "target_s": 1.0,
        "python": sys.version.split()[0],
    }
