"""``make test-stress``: the whole suite on a machine that is busy, to catch declare-then-use races.

Every core is kept busy by a burner process running at the suite's own priority, and pytest-xdist
runs twice the workers ``make test`` does, so declarations, process starts and replies all take
longer than on a quiet machine. ``--runs N`` repeats the suite and stops at the first failing run.
Each run's wall time and outcome are printed (stderr) and written to ``--out`` as JSON.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import platform
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# make test's own worker count: this runs twice as many.
TEST_WORKERS = 2


def _burn() -> None:
    while True:
        pass


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=1, help="suite runs in a row (stops at the first failure)")
    parser.add_argument("--burners", type=int, default=os.cpu_count() or 2, help="busy processes (default: one a core)")
    parser.add_argument("--workers", type=int, default=2 * TEST_WORKERS, help="pytest-xdist workers")
    parser.add_argument("--out", type=Path, default=ROOT / "artifacts" / "test_stress.json", help="results file")
    parser.add_argument("pytest_args", nargs="*", help="more pytest arguments (after --)")
    args = parser.parse_args(argv)
    if args.runs < 1 or args.burners < 0 or args.workers < 1:
        parser.error("--runs and --workers must be at least 1, --burners at least 0")

    burners = [multiprocessing.Process(target=_burn, daemon=True) for _ in range(args.burners)]
    for burner in burners:
        burner.start()
    command = [sys.executable, "-m", "pytest", "-q", "-n", str(args.workers), "--dist", "loadfile", *args.pytest_args]
    runs: list[dict] = []
    try:
        for n in range(1, args.runs + 1):
            print(f"test-stress: run {n}/{args.runs}: {' '.join(command[2:])} beside {args.burners} burners",
                  file=sys.stderr)  # fmt: skip
            started = time.monotonic()
            rc = subprocess.run(command, cwd=ROOT).returncode
            wall = time.monotonic() - started
            runs.append({"run": n, "returncode": rc, "wall_s": round(wall, 1), "load_avg_end": os.getloadavg()})
            print(f"test-stress: run {n}: exit {rc} after {wall / 60:.1f} min", file=sys.stderr)
            if rc != 0:
                break
    finally:
        for burner in burners:
            burner.terminate()
    result = {
        "when": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
        "burners": args.burners,
        "workers": args.workers,
        "runs": runs,
        "passed_in_a_row": sum(run["returncode"] == 0 for run in runs),  # runs stop at the first failure
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"test-stress: {result['passed_in_a_row']} of {args.runs} runs passed in a row; {args.out}", file=sys.stderr)
    return 0 if result["passed_in_a_row"] == args.runs else 1


if __name__ == "__main__":
    sys.exit(main())
