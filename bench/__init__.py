# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The benchmark (not part of the installed package): ``scripts/bench.sh``."""
import deepc_ros  # noqa: F401  first, as the entry points do: its BLAS default precedes numpy
