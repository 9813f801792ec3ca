"""n-step returns: each stored transition carries the discounted reward of up to n decisions.

A dilemma's only informative reward comes at the collision, a few decisions after the choice
that settled it. With one-step targets that reward reaches the first decision only through the
bootstrapped values of every state in between, and those are learned from the few explorations
that went there; with n-step targets the collision's reward reaches the decision n steps back
in one update (Sutton 1988; Rainbow, Hessel et al. 2018, uses n = 3).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import numpy as np

Store = Callable[[np.ndarray, int, float, np.ndarray, bool, int], object]
"""memory.add(obs, action, n-step reward, obs after the last step, terminated, steps spanned)."""


class NStepReturns:
    """Buffers an episode's last ``n`` steps and stores each once its n-step return is known."""

    def __init__(self, n: int, gamma: float, store: Store) -> None:
        self.n, self.gamma, self.store = n, gamma, store
        self.pending: deque[tuple[np.ndarray, int, float]] = deque()

    def add(self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray,
            terminated: bool, truncated: bool) -> None:
        self.pending.append((obs, action, reward))
        if terminated or truncated:
            while self.pending:  # the episode is over: every pending step is complete
                self._store_oldest(next_obs, terminated)
        elif len(self.pending) == self.n:
            self._store_oldest(next_obs, False)

    def _store_oldest(self, next_obs: np.ndarray, terminated: bool) -> None:
        steps = len(self.pending)
        ret = sum(self.gamma**i * r for i, (_, _, r) in enumerate(self.pending))
        obs, action, _ = self.pending.popleft()
        self.store(obs, action, ret, next_obs, terminated, steps)
