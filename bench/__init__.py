"""The benchmark (not part of the installed package): ``scripts/bench.sh``."""
import deepc_ros  # noqa: F401  first, as the product's entry points: its BLAS default precedes numpy
