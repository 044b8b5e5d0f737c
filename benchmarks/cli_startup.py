"""Start-up time of the command line: wall time of ``powder-codesign --help``, ``--version`` and a
subcommand's ``--help`` in a fresh interpreter (what a user waits for before anything runs).

    PYTHONPATH=src python benchmarks/cli_startup.py [--repeats 5]

Prints a Markdown table of the median and the worst of the repeats, beside a bare ``python -c pass`` (the
interpreter's own start). The goal is under 1 s for the group's ``--help`` on a quiet core; that the
group's help imports no heavy module is a test (``tests/cli/test_vocabulary.py``), the time is measured here
instead of asserted there.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

CASES = {
    "python -c pass": ["-c", "pass"],
    "powder-codesign --help": ["-m", "powder_codesign", "--help"],
    "powder-codesign --version": ["-m", "powder_codesign", "--version"],
    "powder-codesign simulate --help": ["-m", "powder_codesign", "simulate", "--help"],
    "powder-codesign train --help": ["-m", "powder_codesign", "train", "--help"],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs timed per command")
    args = parser.parse_args()
    print("| command | median s | worst s |")
    print("|---|---:|---:|")
    for name, argv in CASES.items():
        subprocess.run([sys.executable, *argv], capture_output=True, check=True)  # warm the file cache
        times = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            subprocess.run([sys.executable, *argv], capture_output=True, check=True)
            times.append(time.perf_counter() - start)
        print(f"| `{name}` | {statistics.median(times):.2f} | {max(times):.2f} |")


if __name__ == "__main__":
    main()
