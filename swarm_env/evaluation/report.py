"""Reports across training runs: what the SB3 seed table and the MARL benchmark share.

Both report a learned policy trained with several seeds (runs) next to deterministic
references: per-run rows, then across-run point estimates with rliable's
stratified-bootstrap 95 % intervals (:func:`bootstrap_interval`) and the probability of
improvement over the reference (:func:`~swarm_env.evaluation.stats.
mean_probability_of_improvement`), as markdown tables (:func:`markdown_table`,
:func:`format_interval`).
:mod:`swarm_env.evaluation.seed_report` builds the per-seed report of
``agents/evaluate.py`` JSONs, :mod:`swarm_env.training.benchmarl.report` the MARL
benchmark's. :func:`write_json` writes any evaluation report where a CLI's ``--json`` says.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from swarm_env.evaluation import stats


def bootstrap_interval(scores: np.ndarray, statistic: Callable, seed: int = 0) -> dict:
    """``{"point", "low", "high"}`` of ``statistic`` over the (runs, tasks) ``scores``
    with a 95 % stratified-bootstrap interval (:func:`~swarm_env.evaluation.stats.
    stratified_bootstrap`); a single run gives the point alone (``low = high = None``)."""
    if scores.shape[0] < 2:
        return {"point": float(statistic(scores.reshape(-1))), "low": None, "high": None}
    point, low, high = stats.stratified_bootstrap(scores, statistic, seed=seed)
    return {"point": point, "low": low, "high": high}


def format_interval(interval: Mapping | Sequence, fmt: str = "{:.3g}") -> str:
    """``point [low, high]`` of a ``{"point", "low", "high"}`` dict or a ``(point, low,
    high)`` triple, each with ``fmt`` (``-`` for None or non-finite); the point alone
    when there is no interval."""
    if isinstance(interval, Mapping):
        point, low, high = interval["point"], interval["low"], interval["high"]
    else:
        point, low, high = interval
    if low is None:
        return stats.format_number(point, fmt)
    return (f"{stats.format_number(point, fmt)} [{stats.format_number(low, fmt)}, "
            f"{stats.format_number(high, fmt)}]")


def markdown_table(head: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    """The lines of a markdown table: the header, the rule, one line per row."""
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def write_json(path: str | Path, report, indent: int = 2) -> None:
    """Write ``report`` as JSON at ``path`` (its folder made if missing) and print
    ``wrote <path>``."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(report, indent=indent))
    print(f"wrote {path}")


__all__ = ["bootstrap_interval", "format_interval", "markdown_table", "write_json"]
