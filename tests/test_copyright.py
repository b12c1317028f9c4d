# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Every source file names its copyright holder and its licence (SPDX), the licence of package.xml.

The role of ament_copyright in a ROS 2 package (no wheel of it exists for these machines): Python
files, shell scripts, CMake files and the CI entry point carry
``SPDX-FileCopyrightText: <year> deepc_ros developers`` and
``SPDX-License-Identifier: BSD-3-Clause`` within their first lines (after a shebang). Message
definitions (.msg) are left without: their text is the interface that bags embed.
"""
from __future__ import annotations

import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEAD_LINES = 4  # the header must stand in the first lines
COPYRIGHT = re.compile(r"^# SPDX-FileCopyrightText: \d{4} deepc_ros developers$", re.M)


def source_files() -> list[Path]:
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    return [ROOT / f for f in files
            if (f.endswith((".py", ".sh")) or Path(f).name == "CMakeLists.txt"
                or f == ".ci/run") and (ROOT / f).is_file()]


def test_every_source_file_has_the_spdx_header_of_the_package_licence() -> None:
    licence = {e.text for e in ET.parse(ROOT / "package.xml").getroot().iter("license")}
    assert licence == {"BSD-3-Clause"}
    files = source_files()
    assert len(files) > 100  # the check really looks at the tree
    bad = []
    for path in files:
        head = "\n".join(path.read_text().splitlines()[:HEAD_LINES])
        if not COPYRIGHT.search(head) or "# SPDX-License-Identifier: BSD-3-Clause" not in head:
            bad.append(str(path.relative_to(ROOT)))
    assert not bad, "missing SPDX header (copyright and BSD-3-Clause): " + ", ".join(bad)


def test_the_check_rejects_a_file_without_a_header(tmp_path: Path) -> None:
    head = "#!/usr/bin/env bash\n# just a script\n"
    assert not COPYRIGHT.search(head)
    assert COPYRIGHT.search("#!/bin/sh\n# SPDX-FileCopyrightText: 2026 deepc_ros developers\n")
