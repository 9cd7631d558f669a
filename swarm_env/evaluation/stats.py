"""Statistics of evaluation results: one definition of a mean and its interval, used everywhere.

Every report of the project (CCC's evaluation, the Fig. 13 comparison, learned policies,
RLlib checkpoints, the MARL benchmark) summarises a list of per-episode (or per-run)
numbers with :func:`estimate`: ``{"mean", "low", "high", "n"}``.

Rules:

- ``None`` and non-finite values are left out (an episode without a restored strike has no
  reconfiguration time); ``n`` counts what is left.
- ``n = 0``: every entry is None. ``n = 1``: the mean, no interval (``low = high = None``):
  one value says nothing about the spread. ``n >= 2``: the Student-t interval of the mean
  at ``confidence`` (95 % by default).
- :func:`format_estimate` prints ``mean [low, high]`` from ``n >= 3`` on and
  ``mean (n = k)`` below: a t-interval from two values is too wide to read.

For learning curves over training seeds, :func:`iqm` (interquartile mean) and
:func:`stratified_bootstrap` give rliable's point estimates and percentile intervals over
runs, :func:`probability_of_improvement` its P(X > Y) and
:func:`mean_probability_of_improvement` its average over tasks (with a bootstrap interval,
:func:`probability_of_improvement_interval`); the tests check them against known values.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence

import numpy as np


def finite_values(values: Iterable) -> np.ndarray:
    """The finite numbers among ``values`` (None, NaN and inf dropped), float64."""
    out = [float(v) for v in values
           if v is not None and not isinstance(v, bool) and math.isfinite(float(v))]
    return np.asarray(out, dtype=float)


def estimate(values: Iterable, confidence: float = 0.95) -> dict:
    """Mean and Student-t interval of the finite ``values``: ``{mean, low, high, n}``."""
    x = finite_values(values)
    n = int(x.size)
    if n == 0:
        return {"mean": None, "low": None, "high": None, "n": 0}
    mean = float(x.mean())
    if n == 1:
        return {"mean": mean, "low": None, "high": None, "n": 1}
    from scipy import stats

    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return {"mean": mean, "low": mean - half, "high": mean + half, "n": n}


def summarize(records: Sequence[Mapping], keys: Iterable[str]) -> dict[str, dict]:
    """``{key: estimate([record[key] for record in records])}`` (missing keys count as None)."""
    return {key: estimate(r.get(key) for r in records) for key in keys}


def format_number(value, fmt: str = "{:.4g}") -> str:
    """``value`` formatted with ``fmt``, or ``-`` for None / non-finite."""
    if value is None or not math.isfinite(float(value)):
        return "-"
    return fmt.format(float(value))


def format_estimate(est: Mapping, fmt: str = "{:.4g}", scale: float = 1.0) -> str:
    """``mean [low, high]`` (n >= 3), ``mean (n = k)`` (n = 1, 2) or ``n/a`` (n = 0)."""
    if est.get("mean") is None:
        return "n/a"
    mean = fmt.format(est["mean"] * scale)
    if est["n"] < 3 or est["low"] is None:
        return f"{mean} (n = {est['n']})"
    return f"{mean} [{fmt.format(est['low'] * scale)}, {fmt.format(est['high'] * scale)}]"


# ------------------------------------------------------------- learning statistics
def iqm(values: Iterable) -> float:
    """Interquartile mean: the mean of the middle 50 % of the values (rliable's IQM).

    Like ``scipy.stats.trim_mean(x, 0.25)``: a quarter of the sorted values is cut from
    each end (``floor(0.25 n)``), the rest averaged. NaN when there is no finite value.
    """
    x = np.sort(finite_values(values))
    if x.size == 0:
        return float("nan")
    cut = int(math.floor(0.25 * x.size))
    return float(x[cut:x.size - cut].mean())


def stratified_bootstrap(scores: np.ndarray, statistic: Callable[[np.ndarray], float],
                         reps: int = 2000, confidence: float = 0.95,
                         seed: int = 0) -> tuple[float, float, float]:
    """Point estimate and percentile bootstrap interval of ``statistic`` over runs.

    ``scores`` (runs, tasks): one number per training run and task (scenario). Each
    bootstrap replicate resamples the runs with replacement *within every task*
    (rliable's stratified bootstrap), then applies ``statistic`` to the flattened
    replicate. Returns ``(point, low, high)``.
    """
    scores = np.asarray(scores, dtype=float)
    if scores.ndim == 1:
        scores = scores[:, None]
    runs, tasks = scores.shape
    rng = np.random.default_rng(seed)
    point = float(statistic(scores.reshape(-1)))
    picks = rng.integers(0, runs, size=(reps, runs, tasks))
    replicates = np.array([statistic(np.take_along_axis(scores, picks[r], axis=0).reshape(-1))
                           for r in range(reps)])
    alpha = (1.0 - confidence) / 2
    low, high = np.quantile(replicates, [alpha, 1.0 - alpha])
    return point, float(low), float(high)


def probability_of_improvement(x: Sequence[float], y: Sequence[float]) -> float:
    """P(X > Y) of one score drawn from ``x`` against one from ``y``, ties counting half
    (the Mann-Whitney U statistic over |x| |y|, rliable's probability of improvement)."""
    x, y = finite_values(x), finite_values(y)
    if x.size == 0 or y.size == 0:
        return float("nan")
    greater = (x[:, None] > y[None, :]).sum()
    ties = (x[:, None] == y[None, :]).sum()
    return float((greater + 0.5 * ties) / (x.size * y.size))


def mean_probability_of_improvement(x: np.ndarray, y: np.ndarray,
                                    lower_is_better: bool = True) -> float:
    """Mean over tasks (columns of the (runs, tasks) ``x`` and ``y``) of the
    :func:`probability_of_improvement` that a run of ``x`` beats a run of ``y`` (rliable's
    average probability of improvement); with ``lower_is_better`` a lower score wins."""
    sign = -1.0 if lower_is_better else 1.0
    return float(np.mean([probability_of_improvement(sign * x[:, k], sign * y[:, k])
                          for k in range(x.shape[1])]))


def probability_of_improvement_interval(x: np.ndarray, y: np.ndarray,
                                        lower_is_better: bool = True, reps: int = 2000,
                                        seed: int = 0) -> dict:
    """:func:`mean_probability_of_improvement` of ``x`` over ``y`` with a stratified
    bootstrap 95 % interval (the runs of each resampled within each task):
    ``{"point", "low", "high"}``, the point alone (``low = high = None``) for one run."""
    point = mean_probability_of_improvement(x, y, lower_is_better)
    if x.shape[0] < 2:
        return {"point": point, "low": None, "high": None}
    rng = np.random.default_rng(seed)
    reps_values = []
    for _ in range(reps):
        xi = np.take_along_axis(x, rng.integers(0, x.shape[0], size=x.shape), axis=0)
        yi = np.take_along_axis(y, rng.integers(0, y.shape[0], size=y.shape), axis=0)
        reps_values.append(mean_probability_of_improvement(xi, yi, lower_is_better))
    low, high = np.quantile(reps_values, [0.025, 0.975])
    return {"point": point, "low": float(low), "high": float(high)}


__all__ = ["estimate", "finite_values", "format_estimate", "format_number", "iqm",
           "mean_probability_of_improvement", "probability_of_improvement",
           "probability_of_improvement_interval", "stratified_bootstrap", "summarize"]
