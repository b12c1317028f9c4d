"""The benchmark of issue 5 (not part of the installed package): ``scripts/bench.sh``."""
