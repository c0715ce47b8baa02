"""What a benchmark script leaves in its output folder: its table as Markdown and its rows as CSV."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["write_report"]


def write_report(out: Path, stem: str, text: str, rows: Sequence[dict[str, Any]]) -> None:
    """Write ``text`` to ``out/stem.md`` and ``rows`` to ``out/stem.csv`` (the columns: the first row's keys),
    creating ``out``.

    Parameters
    ----------
    out : Path
        The output folder.
    stem : str
        The files' name without its suffix.
    text : str
        The table as printed.
    rows : sequence of dict
        One dict per row, all with the first row's keys.
    """
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{stem}.md").write_text(text + "\n")
    with open(out / f"{stem}.csv", "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
