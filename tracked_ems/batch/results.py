"""The batch's rows: saved as JSON (``rows[]``) and CSV after every task, read back by ``--resume``,
and summed up per setting and strategy for the terminal."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from tracked_ems.batch.tasks import COLUMNS, DONE, FAILED, WORKER_DIED, Row, Task
from tracked_ems.errors import InputError


def done_rows(json_path: str | Path) -> list[Row]:
    """The finished rows of an earlier run's JSON (none when the file does not exist): done, or failed
    for a reason of its own (a corrupt bag stays corrupt); not those whose worker died, which a
    resumed run tries again."""
    path = Path(json_path)
    if not path.exists():
        return []
    try:
        rows = json.loads(path.read_text())["rows"]
        if not isinstance(rows, list) or not all(isinstance(r, dict) and set(COLUMNS) <= set(r) for r in rows):
            raise TypeError("rows")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"--resume: {path} is not the JSON of a batch ({type(exc).__name__})") from None
    return [r for r in rows if r["status"] == DONE or not str(r["error"]).startswith(WORKER_DIED)]


def pending(tasks: Sequence[Task], done: Iterable[Row]) -> list[Task]:
    """The tasks with no finished row (:func:`done_rows`) of their (input, setting)."""
    finished = {(r["input"], r["setting"]) for r in done}
    return [t for t in tasks if t.key not in finished]


def _atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _cell(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def save(json_path: str | Path, csv_path: str | Path | None, rows: Sequence[Row], meta: Mapping[str, Any]) -> None:
    """Both files, replaced whole (a batch killed between tasks leaves the last complete ones)."""
    clean = [{k: _cell(r[k]) for k in COLUMNS} for r in rows]
    counts = {"tasks_done": len({(r["input"], r["setting"]) for r in clean if r["status"] == DONE}),
              "rows_failed": sum(r["status"] == FAILED for r in clean)}
    _atomic(Path(json_path), json.dumps({**meta, **counts, "columns": list(COLUMNS), "rows": clean}, indent=1,
                                        allow_nan=False) + "\n")
    if csv_path is not None:
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=COLUMNS, lineterminator="\n")
        writer.writeheader()
        for r in clean:
            writer.writerow({k: "" if r[k] is None else (repr(r[k]) if isinstance(r[k], float) else r[k])
                             for k in COLUMNS})
        _atomic(Path(csv_path), text.getvalue())


def summary_table(rows: Sequence[Row]) -> str:
    """Per setting and strategy: done inputs, total fuel, mean gap to DP and share of the gap closed;
    then the failed rows, one line each."""
    groups: dict[tuple[str, str], list[Row]] = defaultdict(list)
    for r in rows:
        if r["status"] == DONE:
            groups[(r["setting"], r["strategy"])].append(r)
    head = f"{'setting':<34}{'strategy':<22}{'inputs':>7}{'fuel g':>11}{'gap DP %':>10}{'closed %':>10}{'steps':>9}"
    lines = [head, "-" * len(head)]
    for (setting, strategy), group in sorted(groups.items()):
        lines.append(f"{setting[:33]:<34}{strategy[:21]:<22}{len(group):>7}{_sum(group, 'fuel_g'):>11}"
                     f"{_mean(group, 'gap_to_dp_exact_pct'):>10}{_mean(group, 'gap_closed_pct'):>10}"
                     f"{sum(int(r['setpoints'] or 0) for r in group):>9}")
    failed = [r for r in rows if r["status"] == FAILED]
    if failed:
        lines.append(f"failed: {len(failed)}")
        lines += [f"  {r['input']} [{r['setting']}]: {r['error']}" for r in failed]
    return "\n".join(lines)


def _values(group: Sequence[Row], key: str) -> list[float]:
    return [float(r[key]) for r in group if isinstance(r[key], int | float) and math.isfinite(float(r[key]))]


def _sum(group: Sequence[Row], key: str) -> str:
    values = _values(group, key)
    return f"{sum(values):.1f}" if values else "-"


def _mean(group: Sequence[Row], key: str) -> str:
    values = _values(group, key)
    return f"{sum(values) / len(values):.2f}" if values else "-"
