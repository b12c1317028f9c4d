# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The one JSON writer: strict JSON (no bare NaN), numpy values, rounding, and what it refuses."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from deepc_ros.jsonio import dumps, json_safe, write_json


def test_nan_and_infinities_become_null_and_the_text_is_strict_json() -> None:
    doc = {"a": math.nan, "b": [1.0, -math.inf, np.float64("nan")], 3: (np.inf, 2)}
    text = dumps(doc)
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c}")) == {
        "a": None, "b": [1.0, None, None], "3": [None, 2]}


def test_numpy_values_paths_and_rounding() -> None:
    doc = {"i": np.int64(7), "f": np.float32(0.5), "b": np.bool_(True), "arr": np.arange(3.0),
           "p": Path("/tmp/x"), "x": 0.123456789}
    assert json.loads(dumps(doc)) == {"i": 7, "f": 0.5, "b": True, "arr": [0.0, 1.0, 2.0],
                                      "p": "/tmp/x", "x": 0.123456789}
    rounded = json_safe({"x": 0.123456789, "y": 12345678.9}, digits=4)
    assert rounded == {"x": 0.1235, "y": 12350000.0}
    assert isinstance(json_safe(np.int64(7)), int) and type(json_safe(np.float64(1.5))) is float


def test_what_json_cannot_hold_is_refused_naming_its_type(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match="object"):
        dumps({"x": object()})
    out = write_json(tmp_path / "sub" / "doc.json", {"k": [1, math.nan]}, indent=None)
    assert out.read_text() == '{"k": [1, null]}\n'
