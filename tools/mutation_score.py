# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The mutation score of a finished ``mutmut run`` (scripts/mutation.sh).

``python tools/mutation_score.py [--target PERCENT] [--diffs] PATTERN ...`` reads
``mutmut results --all true`` in the repository root, keeps the mutants whose names match one of
the fnmatch PATTERNs, and prints per file the mutants killed (a test failed, or the mutant hung
past mutmut's timeout) out of those run, the total score, and each mutant not killed (with its
diff under ``--diffs``). Exit status 1 if the score is below ``--target``.
"""
from __future__ import annotations

import argparse
import fnmatch
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Dict, List, Sequence

ROOT = Path(__file__).resolve().parents[1]
#: mutmut's statuses that count as killed: a test failed, or the mutant ran past the timeout.
KILLED = ("killed", "timeout", "segfault", "caught by type check")


def results(mutmut: str) -> Dict[str, str]:
    """Mutant name -> status, from ``mutmut results --all true``."""
    out = subprocess.run([mutmut, "results", "--all", "true"], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    found = {}
    for line in out.splitlines():
        name, sep, status = line.strip().partition(": ")
        if sep:
            found[name] = status
    return found


def module_of(name: str) -> str:
    """``deepc_ros.bags.kpi.x_bag_kpis__mutmut_3`` -> ``deepc_ros.bags.kpi``."""
    head = name.split("__mutmut_")[0]
    parts = head.split(".")
    while parts and (parts[-1].startswith("x_") or parts[-1].startswith("xǁ")):
        parts.pop()
    return ".".join(parts)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the score of the mutants matching the patterns; 1 below the target."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("patterns", nargs="+", help="fnmatch patterns of mutant names")
    p.add_argument("--target", type=float, default=90.0, help="percent killed required")
    p.add_argument("--diffs", action="store_true", help="print each surviving mutant's diff")
    p.add_argument("--mutmut", default=str(Path(sys.executable).with_name("mutmut")))
    args = p.parse_args(argv)
    found = {n: s for n, s in results(args.mutmut).items()
             if any(fnmatch.fnmatch(n, pat) for pat in args.patterns)}
    ran = {n: s for n, s in found.items() if s not in ("not checked", "skipped")}
    if not ran:
        print("mutation_score: no mutant of the patterns was run", file=sys.stderr)
        return 1
    by_module: Dict[str, Counter] = {}
    for n, s in ran.items():
        by_module.setdefault(module_of(n), Counter())["killed" if s in KILLED else "alive"] += 1
    for mod, c in sorted(by_module.items()):
        total = c["killed"] + c["alive"]
        print(f"{mod}: {c['killed']} of {total} killed ({100.0 * c['killed'] / total:.1f} %)")
    killed = sum(c["killed"] for c in by_module.values())
    score = 100.0 * killed / len(ran)
    print(f"total: {killed} of {len(ran)} killed ({score:.1f} %), target {args.target:g} %")
    alive: List[str] = sorted(n for n, s in ran.items() if s not in KILLED)
    if alive:
        print("not killed:")
    for n in alive:
        print(f"  {n}: {ran[n]}")
        if args.diffs:
            diff = subprocess.run([args.mutmut, "show", n], cwd=ROOT, capture_output=True,
                                  text=True).stdout
            print("\n".join("    " + line for line in diff.splitlines()))
    return 0 if score >= args.target else 1


if __name__ == "__main__":
    sys.exit(main())
