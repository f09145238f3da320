"""The results JSON of an evaluation and its printed table.

Rates in the JSON are fractions in [0, 1] under the field's names (``success``, ``spl``,
``GreaterThan/5/success``, …) and ours (``ssr``, ``nsnpl``, ``rep``, ``rep_path``, ``cp``): the rates of
:mod:`mtnav.contracts.metrics`; the table shows them ×100 as the paper does. An undefined figure (NaN: no episode to average) is written as ``null``, never as a number.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from mtnav.contracts import LONG_PREFIX, RATES, columns
from mtnav.fileio import atomic_write_text

RESULTS_FORMAT = "mtnav-eval"
RESULTS_VERSION = 1
TABLE_COLUMNS: tuple[tuple[str, str], ...] = columns(RATES)


def jsonable(obj: Any) -> Any:
    """Plain JSON types: numpy scalars and arrays converted, NaN and infinities as None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return None if not math.isfinite(float(obj)) else float(obj)
    return obj


def write_results(path: str | Path, results: dict) -> Path:
    """Write the results JSON atomically (an interrupted write never leaves half a file)."""
    path = Path(path)
    atomic_write_text(path, json.dumps(jsonable(results), indent=1, allow_nan=False) + "\n")
    return path


def _cell(value: float | None, key: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{100 * value:.2f}" if key in RATES else f"{value:.2f}"


def format_table(results: dict) -> str:
    """ALL and L≥5 rows of the summary, then one row per room type, in the paper's columns (percent)."""
    head = f"{'':<22}{'N':>6}" + "".join(f"{name:>9}" for name, _ in TABLE_COLUMNS) + f"{'len':>8}"
    lines = [head, "-" * len(head)]

    def row(label: str, summary: dict, prefix: str = "") -> str:
        cells = "".join(f"{_cell(summary.get(prefix + key), key):>9}" for _, key in TABLE_COLUMNS)
        return (f"{label:<22}{summary.get(prefix + 'count', 0):>6}" + cells
                + f"{_cell(summary.get(prefix + 'ep_length'), 'ep_length'):>8}")

    s = results["summary"]
    lines += [row("ALL", s), row("L>=5", s, LONG_PREFIX)]
    rooms = results.get("breakdown", {}).get("room_type", {})
    if len(rooms) > 1:
        lines.append("")
        for room, rs in rooms.items():
            lines += [row(room, rs), row(f"{room} L>=5", rs, LONG_PREFIX)]
    skipped = sum(results.get("skipped", {}).values())
    if skipped:
        lines.append(f"skipped {skipped} episode(s): " + ", ".join(f"{k} {v}" for k, v in results["skipped"].items()))
    return "\n".join(lines)
