"""One place that writes metrics: TensorBoard events and ``metrics.csv`` in the run dir."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

from torch.utils.tensorboard import SummaryWriter

from robust_ac.run_dir import METRICS


def hparams_markdown(flat: dict[str, Any]) -> str:
    """The hyperparameters as a markdown table (CleanRL's ``add_text`` at step 0)."""
    rows = "\n".join(f"|{k}|{v}|" for k, v in flat.items())
    return f"|param|value|\n|-|-|\n{rows}"


class RunLogger:
    """Writes scalar metric dicts to TensorBoard and to ``metrics.csv`` (one row per call).

    A metric that first appears after the first row adds a column (the file is rewritten
    once, earlier rows leave it empty). Appends when resuming, so a continued run keeps one
    file.
    """

    def __init__(self, out_dir: Path, resume_from: int | None = None) -> None:
        self.out_dir = Path(out_dir)
        # purge_step drops events logged after the checkpoint a resumed run restarts from
        # (those at steps >= purge_step; the checkpoint's own step was logged before it)
        purge = None if resume_from is None else resume_from + 1
        self.writer = SummaryWriter(log_dir=str(self.out_dir / "tb"), purge_step=purge)
        self.csv_path = self.out_dir / METRICS
        self._fields: list[str] | None = None
        if resume_from is not None and self.csv_path.exists():
            with self.csv_path.open() as f:
                header = f.readline().strip()
            self._fields = header.split(",") if header else None

    def hparams(self, flat: dict[str, Any]) -> None:
        self.writer.add_text("hyperparameters", hparams_markdown(flat), 0)

    def log(self, step: int, metrics: dict[str, float]) -> None:
        for key, value in metrics.items():
            self.writer.add_scalar(key, value, step)
        row = {"iteration": step, **{k: (v if math.isfinite(v) else repr(v))
                                     for k, v in metrics.items()}}
        if self._fields is None or not set(row) <= set(self._fields):
            self._extend_columns(list(row))
        with self.csv_path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=self._fields or []).writerow(row)

    def _extend_columns(self, keys: list[str]) -> None:
        """(Re)write ``metrics.csv`` with new columns appended (earlier rows leave them empty)."""
        old = self._fields or []
        rows: list[dict[str, str]] = []
        if old and self.csv_path.exists():
            with self.csv_path.open(newline="") as f:
                rows = list(csv.DictReader(f))
        self._fields = old + [k for k in keys if k not in old]
        with self.csv_path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self._fields)
            w.writeheader()
            w.writerows(rows)

    def close(self) -> None:
        self.writer.flush()
        self.writer.close()
