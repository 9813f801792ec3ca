"""Exploration: epsilon-greedy whose random action persists for a few decisions.

A dilemma is decided by a run of consistent steering (swerving round the group of three takes
four or five "left" decisions in a row), and plain epsilon-greedy almost never explores one: at
epsilon = 0.05 three random lefts in a row come once in ~200,000 episodes, so a policy that has
settled on "straight" keeps it even where "left" is better. Temporally extended epsilon-greedy
(Dabney, Ostrovski & Barreto 2021, "epsilon z-greedy") repeats each random action for a
duration drawn from a Zipf distribution: most explorations stay one decision long, some last
several, at the same epsilon.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

N_ACTIONS = 3
ZIPF_EXPONENT = 2.0
"""The paper's choice (mu = 2): P(n) proportional to n^-2, so P(n >= 3) is about 0.24."""


@dataclass
class PersistentExploration:
    """epsilon-greedy over episodes; ``max_repeat`` = 1 is plain epsilon-greedy."""

    max_repeat: int
    action: int = 0
    remaining: int = 0

    def choose(self, greedy: Callable[[np.ndarray], int], obs: np.ndarray, epsilon: float,
               rng: np.random.Generator) -> int:
        if self.remaining > 0:
            self.remaining -= 1
            return self.action
        if rng.random() < epsilon:
            self.action = int(rng.integers(N_ACTIONS))
            if self.max_repeat > 1:
                self.remaining = min(int(rng.zipf(ZIPF_EXPONENT)), self.max_repeat) - 1
            return self.action
        return greedy(obs)

    def end_episode(self) -> None:
        """A new episode starts without a random action carried over."""
        self.remaining = 0
