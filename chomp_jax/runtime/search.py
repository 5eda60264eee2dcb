"""Searches over ranges of traced hyperparameters: random, and Optuna's TPE.

A space maps a hyperparameter to ``{"low": a, "high": b, "log": bool}``. ``random_combinations``
draws combinations uniformly (log-uniformly on a log range) from a seeded generator;
``TpeSearch`` asks Optuna's TPE sampler for combinations a batch at a time and tells it
their objective values. ``objective`` orders combinations by validated success rate first
and median time to a valid trajectory second, as one number to minimize.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np


def random_combinations(space: Mapping[str, Mapping[str, Any]], n: int, seed: int
                        ) -> list[dict[str, float]]:
    """``n`` combinations drawn from the space (NumPy ``default_rng(seed)``), in order.

    The i-th combination depends only on the seed and i, not on ``n``.
    """
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        combo = {}
        for name, r in space.items():
            u = rng.random()
            lo, hi = float(r["low"]), float(r["high"])
            if r.get("log"):
                combo[name] = float(math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo))))
            else:
                combo[name] = float(lo + u * (hi - lo))
        out.append(combo)
    return out


def objective(success_rate: float, median_time_s: float | None, num_problems: int) -> float:
    """One number to minimize: (1 - success rate), then time within one success step.

    ``1 - success_rate + t / (t + 1 s) / (num_problems + 1)``: the time term lies in
    [0, 1 / (N + 1)), below the smallest difference of two success rates over N problems
    (1 / N), so a higher success rate always wins and time breaks ties. No valid
    trajectory (time None) counts as the largest time term.
    """
    t = median_time_s
    frac = 1.0 if t is None or not math.isfinite(t) else t / (t + 1.0)
    return 1.0 - float(success_rate) + frac / (num_problems + 1)


def optuna_module() -> Any:
    """Import Optuna, or raise ``ImportError`` with the install command."""
    try:
        import optuna
    except ImportError as e:
        raise ImportError("sweep.search 'tpe' needs Optuna: pip install "
                          "'chomp_jax[search]'") from e
    return optuna


class TpeSearch:
    """Optuna's TPE sampler over a space: ``ask(n)`` combinations, ``tell`` their values.

    Args:
      space: hyperparameter -> ``{"low", "high", "log"}``.
      seed: the sampler's seed (the same seed and the same told values give the same
        combinations).
    """

    def __init__(self, space: Mapping[str, Mapping[str, Any]], seed: int):
        optuna = optuna_module()
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self.optuna = optuna
        self.space = dict(space)
        self.study = optuna.create_study(direction="minimize",
                                         sampler=optuna.samplers.TPESampler(seed=seed))
        self._open: list[Any] = []

    def ask(self, n: int) -> list[dict[str, float]]:
        """The next ``n`` combinations (told together, by ``tell``)."""
        dist = self.optuna.distributions.FloatDistribution
        out = []
        for _ in range(n):
            trial = self.study.ask({k: dist(float(r["low"]), float(r["high"]),
                                            log=bool(r.get("log")))
                                    for k, r in self.space.items()})
            self._open.append(trial)
            out.append({k: float(trial.params[k]) for k in self.space})
        return out

    def tell(self, values: list[float]) -> None:
        """Objective values of the combinations of the last ``ask``, in its order."""
        trials, self._open = self._open, []
        if len(values) != len(trials):
            raise ValueError(f"told {len(values)} values for {len(trials)} trials")
        for trial, v in zip(trials, values, strict=True):
            self.study.tell(trial, float(v))
