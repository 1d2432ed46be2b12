"""One place that writes metrics: TensorBoard events and ``metrics.csv`` in the run dir."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

from torch.utils.tensorboard import SummaryWriter


def hparams_markdown(flat: dict[str, Any]) -> str:
    """The hyperparameters as a markdown table (CleanRL's ``add_text`` at step 0)."""
    rows = "\n".join(f"|{k}|{v}|" for k, v in flat.items())
    return f"|param|value|\n|-|-|\n{rows}"


class RunLogger:
    """Writes scalar metric dicts to TensorBoard and to ``metrics.csv`` (one row per call).

    The CSV columns are fixed by the first row; later keys outside them are TensorBoard-only.
    Appends when resuming, so a continued run keeps one file.
    """

    def __init__(self, out_dir: Path, resume_from: int | None = None) -> None:
        self.out_dir = Path(out_dir)
        # purge_step drops events logged after the checkpoint a resumed run restarts from
        self.writer = SummaryWriter(log_dir=str(self.out_dir / "tb"), purge_step=resume_from)
        self.csv_path = self.out_dir / "metrics.csv"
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
        row = {"iteration": step, **metrics}
        new = self._fields is None
        if new:
            self._fields = list(row)
        with self.csv_path.open("a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self._fields, extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerow({k: (v if not isinstance(v, float) or math.isfinite(v) else repr(v))
                        for k, v in row.items()})

    def close(self) -> None:
        self.writer.flush()
        self.writer.close()
