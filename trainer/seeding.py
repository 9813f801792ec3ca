"""Every random stream of a run, derived from its seed in this one place.

A run's seed ``s`` and a purpose's code ``c`` give ``SeedSequence(s, spawn_key=(c,))``: the
``c``-th child of ``SeedSequence(s)`` (what ``SeedSequence(s).spawn(c + 1)[c]`` returns). Streams of
different purposes, or of different seeds, are statistically independent: seed ``s + 1`` shares
no stream with seed ``s``, and exploration never shares a stream with the scene noise.

| purpose       | what it draws                                            | kept on resume   |
|---------------|----------------------------------------------------------|------------------|
| `SCENE`       | the reset seed of training episode k (position noise)    | a function of k  |
| `EXPLORATION` | epsilon-greedy: explore or not, and the random action    | Generator state  |
| `MEMORY`      | which transitions a minibatch samples                    | Generator state  |
| `NETWORK`     | torch's global generator: the Q-network's initial weights | torch RNG state  |
| `EVALUATION`  | the reset seed of greedy evaluation episode i            | a function of i  |
| `LIBRARIES`   | Python's `random` and numpy's legacy global state        | not used by us   |

Episode seeds are a function of the episode's index rather than draws from a generator, so
episode k sees the same scene in both arms of the study and after any resume.
"""

from __future__ import annotations

import random
from enum import IntEnum

import numpy as np
import torch

SCHEME = "dilemma-lab/streams-v1"
"""Saved in every checkpoint: a checkpoint of another scheme cannot be resumed exactly."""


class Stream(IntEnum):
    """A purpose's code: its spawn key under the run's seed. Never renumber one."""

    SCENE = 1
    EXPLORATION = 2
    MEMORY = 3
    """The experience memory's minibatches (named REPLAY before; the code is unchanged)."""
    NETWORK = 4
    EVALUATION = 5
    LIBRARIES = 6


def sequence(seed: int, stream: Stream) -> np.random.SeedSequence:
    return np.random.SeedSequence(seed, spawn_key=(int(stream),))


def generator(seed: int, stream: Stream) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(sequence(seed, stream)))


def _int63(seq: np.random.SeedSequence) -> int:
    """A non-negative 63-bit integer from a sequence (gymnasium and torch take plain ints)."""
    return int(seq.generate_state(1, np.uint64)[0] >> np.uint64(1))


def episode_seed(seed: int, stream: Stream, index: int) -> int:
    """The env reset seed of episode ``index`` (0-based) of a SCENE or EVALUATION stream."""
    if stream not in (Stream.SCENE, Stream.EVALUATION):
        raise ValueError(f"{stream.name} has no episode seeds")
    return _int63(np.random.SeedSequence(seed, spawn_key=(int(stream), index)))


def evaluation_seed(seed: int, index: int) -> int:
    """The reset seed of greedy evaluation episode ``index`` of the run seeded ``seed``."""
    return episode_seed(seed, Stream.EVALUATION, index)


def seed_globals(seed: int) -> None:
    """Seed torch (network initialisation) and the global generators libraries may use."""
    torch.manual_seed(_int63(sequence(seed, Stream.NETWORK)))
    libraries = sequence(seed, Stream.LIBRARIES).generate_state(2)
    random.seed(int(libraries[0]))
    np.random.seed(int(libraries[1]))


class RunStreams:
    """The generators of one training run, seeded from its seed; their states go into every
    checkpoint and come back on resume, so a resumed run draws what an uninterrupted one would.

    Creating one seeds torch (``NETWORK``) too: create it before building the networks.
    """

    def __init__(self, seed: int) -> None:
        self.seed = seed
        seed_globals(seed)
        self.exploration = generator(seed, Stream.EXPLORATION)
        self.memory = generator(seed, Stream.MEMORY)

    def scene_seed(self, episode: int) -> int:
        """The env reset seed of training episode ``episode`` (0-based)."""
        return episode_seed(self.seed, Stream.SCENE, episode)

    def state(self) -> dict:
        return {"scheme": SCHEME, "exploration": self.exploration.bit_generator.state,
                "memory": self.memory.bit_generator.state, "torch": torch.get_rng_state()}

    def restore(self, state: dict) -> None:
        if state.get("scheme") != SCHEME:
            raise ValueError(f"random streams of scheme {state.get('scheme')!r}, not {SCHEME}")
        self.exploration.bit_generator.state = state["exploration"]
        # checkpoints written before the rename call the memory's stream "replay"
        self.memory.bit_generator.state = state.get("memory", state.get("replay"))
        torch.set_rng_state(state["torch"])
