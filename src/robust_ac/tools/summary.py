"""What a finished run prints: its run dir, what it was, how long it took, its headline
numbers (``summary_block``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

HEADLINE = ("worst_case_J", "worst_case_J_ci", "normalized_score", "relative_gap",
            "greedy_relative_gap", "nominal_return_mean", "greedy_return_mean")
# the time split of summary.json (set-up, training, evaluation: they sum to elapsed_s)
SPLIT = (("set-up", "time_setup_s"), ("training", "time_train_s"),
         ("evaluation", "time_eval_s"))


def format_number(value: Any) -> str:
    """A summary value as the block shows it (floats to 6 significant digits)."""
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(format_number(v) for v in value) + "]"
    return str(value)


def duration(seconds: float) -> str:
    """A duration as a person reads it: ``8.3 s``, ``19 min 25 s``, ``1 h 02 min``."""
    if seconds < 59.95:
        return f"{seconds:.2g} s" if seconds < 9.95 else f"{seconds:.1f} s"
    if seconds < 3600 - 0.5:
        minutes, secs = divmod(round(seconds), 60)
        return f"{minutes} min {secs:02d} s"
    hours, minutes = divmod(round(seconds / 60), 60)
    return f"{hours} h {minutes:02d} min"


def summary_block(title: str, out_dir: Path, summary: dict[str, Any]) -> str:
    """The readable end-of-run block: where the run is, what it was, how long it took
    (``elapsed``: the whole run, set-up and the first evaluation included; ``training loop``:
    the iterations alone, ``wall_s``; ``time split``: set-up, training and evaluation, which
    sum to ``elapsed``), its headline numbers (the nominal return of the sampled policy and
    the greedy return of its arg-max where Monte Carlo scores the run)."""
    rows = [("run dir", str(out_dir))]
    rows += [(k, format_number(summary[k])) for k in ("algo", "env", "R", "seed", "iterations")
             if k in summary]
    stopped = summary.get("stopped_at_target")
    if isinstance(stopped, dict):
        rows.append(("stopped at target",
                     f"{stopped['metric']} = {format_number(stopped['value'])} >= "
                     f"{format_number(stopped['target'])} at iteration {stopped['iteration']} "
                     f"(of {stopped['budget']})"))
    if "elapsed_s" in summary:
        rows.append(("elapsed", duration(float(summary["elapsed_s"]))))
    if "wall_s" in summary:
        rows.append(("training loop", duration(float(summary["wall_s"]))))
    if all(key in summary for _, key in SPLIT):
        rows.append(("time split", ", ".join(f"{name} {duration(float(summary[key]))}"
                                             for name, key in SPLIT)))
    rows += [(k, format_number(summary[k])) for k in HEADLINE if k in summary]
    width = max(len(k) for k, _ in rows)
    return "\n".join([title, *(f"  {k:<{width}}  {v}" for k, v in rows)])
