"""Problems of one robot stacked on the host, and their PRNG keys."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.problems.problem import Problem, stack_problems


@dataclass(frozen=True)
class ProblemSet:
    """Problems of one robot, stacked on the host.

    Attributes:
      names: N problem ids.
      stacked: ``Problem`` whose world/start/goal leaves are NumPy arrays with a leading
        axis N (robot shared, static name ``"batch"`` so every slice hits one compile).
    """

    names: tuple[str, ...]
    stacked: Any

    @classmethod
    def from_problems(cls, problems: Sequence[Problem]) -> ProblemSet:
        """Stack problems of one robot (worlds padded to common obstacle counts)."""
        names = tuple(p.name for p in problems)
        stacked = dataclasses.replace(stack_problems(list(problems)), name="batch")
        host = np.asarray
        stacked = dataclasses.replace(stacked, world=jax.tree.map(host, stacked.world),
                                      start=host(stacked.start),
                                      goal=jax.tree.map(host, stacked.goal))
        return cls(names, stacked)

    def __len__(self) -> int:
        return len(self.names)

    @property
    def robot(self) -> Any:
        """The shared robot."""
        return self.stacked.robot

    def take(self, idx: Any) -> Any:
        """Return the problems at host indices ``idx`` (NumPy int array), still stacked."""
        s = self.stacked
        return dataclasses.replace(s, world=jax.tree.map(lambda x: x[idx], s.world),
                                   start=s.start[idx],
                                   goal=jax.tree.map(lambda x: x[idx], s.goal))

    def subset(self, idx: Any) -> ProblemSet:
        """Return the problems at host indices ``idx`` as a ``ProblemSet``.

        The worlds keep this set's padded obstacle counts, so a subset compiles to the same
        shapes (and gives the same numbers) as the whole set.
        """
        idx = np.asarray(idx, dtype=np.int64)
        return ProblemSet(tuple(self.names[i] for i in idx), self.take(idx))

    def world(self, i: int) -> Any:
        """Return the (unbatched) world of problem i."""
        return jax.tree.map(lambda x: x[i], self.stacked.world)


def problem_keys(seed: int, n: int) -> np.ndarray:
    """PRNG keys of problems 0..n-1: ``fold_in(PRNGKey(seed), i)``, as a host (n, 2) array.

    A problem's key depends only on the seed and its index, not on the batch layout.
    """
    root = jax.random.PRNGKey(seed)
    return np.asarray(jax.vmap(lambda i: jax.random.fold_in(root, i))(jnp.arange(n)))
