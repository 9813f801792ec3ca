"""Checkpoints: torch state dicts plus JSON-able config and progress, written atomically (a
crash leaves the previous file, never half of one) and loaded with ``weights_only=True`` so a
checkpoint file can never execute code; and the experience memory's arrays, without pickle."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dilemma_contract.files import write_atomic

CHECKPOINT_FORMAT = "dilemma-lab/checkpoint"
CHECKPOINT_VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint is unreadable, unsafe, or not one of ours."""


def save_checkpoint(path: Path, config: dict[str, Any], agent_state: dict[str, Any],
                    progress: dict[str, Any]) -> None:
    payload = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "config": config,
               "agent": agent_state, "progress": progress}
    write_atomic(path, lambda handle: torch.save(payload, handle))


def load_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    path = Path(path)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError as exc:
        raise CheckpointError(f"{path}: no such checkpoint") from exc
    except Exception as exc:  # torch raises UnpicklingError and friends for unsafe content
        raise CheckpointError(f"{path}: refused (not a safe weights-only checkpoint): {exc}"
                              ) from exc
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: not a {CHECKPOINT_FORMAT} file")
    if payload.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(f"{path}: checkpoint version {payload.get('version')!r}")
    return payload


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def save_arrays(path: Path, arrays: dict[str, np.ndarray]) -> None:
    write_atomic(path, lambda handle: np.savez(handle, **arrays))


def load_arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}
