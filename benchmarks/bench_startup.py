"""Start-up time of the light library, against ``python -c "import numpy"`` in the same run.

Times, in fresh interpreters (each command run ``--repeats`` times, interleaved, median):

- baseline: ``python -c "import numpy"``;
- ``python -c "from egocp import PoseCP"`` (target: within 1.5x the baseline);
- ``egocp calibrate --help`` through the installed console script (target: within 2x);
- ``python -c "from egocp.data import read_tum"`` and ``import egocp.conformal`` (reported).

Each line prints the median seconds and the ratio to the baseline; the script exits 1 when a
target is missed, so ``make bench`` fails loudly. Python's own bytecode cache is warmed first
(one untimed run of each command).

Usage: python benchmarks/bench_startup.py [--repeats 15]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

#: (label, command, target ratio or None)
def commands() -> list[tuple[str, list[str], float | None]]:
    py = sys.executable
    script = Path(py).with_name("egocp")
    cli = [str(script)] if script.is_file() else ([shutil.which("egocp")] if shutil.which("egocp")
                                                  else [py, "-m", "egocp"])
    return [
        ('python -c "import numpy"', [py, "-c", "import numpy"], None),
        ('python -c "from egocp import PoseCP"', [py, "-c", "from egocp import PoseCP"], 1.5),
        ("egocp calibrate --help", [*cli, "calibrate", "--help"], 2.0),
        ('python -c "from egocp.data import read_tum"', [py, "-c", "from egocp.data import read_tum"], None),
        ('python -c "import egocp.conformal"', [py, "-c", "import egocp.conformal; egocp.conformal.SplitCP"], None),
    ]


def run_once(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15, help="runs of each command (interleaved)")
    args = ap.parse_args(argv)
    cmds = commands()
    for _, cmd, _ in cmds:                       # warm the bytecode caches
        run_once(cmd)
    times = {label: [] for label, _, _ in cmds}
    for _ in range(args.repeats):                # interleaved, so load changes hit every command alike
        for label, cmd, _ in cmds:
            times[label].append(run_once(cmd))
    base = statistics.median(times[cmds[0][0]])
    ok = True
    print(f"start-up, median of {args.repeats} fresh interpreters ({sys.executable}):")
    for label, _, target in cmds:
        t = statistics.median(times[label])
        ratio = t / base
        verdict = "" if target is None else (f"  target <= {target:g}x: " + ("met" if ratio <= target else "MISSED"))
        ok &= target is None or ratio <= target
        print(f"  {label:46s} {t * 1000:7.1f} ms  {ratio:5.2f}x{verdict}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
