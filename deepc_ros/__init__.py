# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""deepc_ros: data-driven predictive control of buildings (ARX-MPC, OP/BL/IV DeePC), ROS 2 nodes."""
import os as _os

__version__ = "0.1.0"

# One BLAS thread unless the user says otherwise (set before numpy is first imported, which the
# console scripts and nodes do through this package). The matrices here are small, and on a busy
# 2-core machine (the three nodes of the loop, or other jobs) OpenBLAS's spinning threads made
# the one-off builds ~100x slower: DataModel + OP QP at T = 720 took 6.3 s instead of 0.05 s.
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
