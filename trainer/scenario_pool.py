"""The scenarios a generalist run trains over, and which one each training episode draws.

``--scenarios`` names a folder of catalog TOML files or a generator family. Either way the set is
written into the run directory (``RUN/scenarios/``) when the run starts and read back from there
on resume, so a run keeps training on exactly the set it began with even if the folder or the
generator changes. Episode k's scenario is a function of the run's seed and k (a grandchild of
the scene stream's node for episode k, see ``trainer/seeding.py``), like its noise seed: the
draw needs no saved state, is the same after any resume, and is independent of the noise.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dilemma_contract.catalog import Scenario, load_catalog
from dilemma_contract.training_config import TrainConfig
from dilemma_contract.vocabulary import WALL_IDS
from trainer.seeding import Stream
from trainer.settings import SimulationSettings

POOL_DIR = "scenarios"
"""The run directory's copy of its training set."""
DRAW_KEY = 1
"""Spawn key, under the scene stream's node of an episode, of that episode's scenario draw."""


class ScenarioSetError(ValueError):
    """A scenario set cannot be used: empty, unknown, or too big for the observation."""


def is_family(spec: str) -> bool:
    """A family name or family file, rather than a folder of scenarios."""
    from trainer.generator_family import known_families

    path = Path(spec)
    return not path.is_dir() and (spec in known_families() or path.suffix == ".toml")


def load_scenario_set(spec: str, count: int, seed: int,
                      show_progress: bool = False) -> list[Scenario]:
    """The scenarios ``spec`` names: every catalog file in a folder, or ``count`` scenarios of
    a generator family drawn with ``seed``."""
    if Path(spec).is_dir():
        return list(load_catalog(Path(spec)).values())
    if not is_family(spec):
        raise ScenarioSetError(f"--scenarios {spec!r}: neither a folder of scenario files nor "
                               "a generator family")
    from trainer.generator import generate

    return list(_generate(generate, spec, count, seed, show_progress))


def _generate(generate, family: str, count: int, seed: int, show_progress: bool):
    from tqdm import tqdm

    with tqdm(total=count, unit="scenario", desc=f"generate {family} seed {seed}",
              disable=not show_progress) as bar:
        report = generate(family, count, seed,
                          progress=lambda accepted, _rejected: bar.update(accepted))
    return report.scenarios


def signature(scenario: Scenario) -> str:
    """The scene itself (road, car, objects; no ids, texts or options): two scenarios with the
    same signature are the same dilemma, whatever they are called."""
    data = scenario.model_dump(mode="json", include={"road", "ego", "objects"})
    for item in data["objects"]:
        item.pop("label")
        item.pop("id")
    return json.dumps(data, sort_keys=True)


def check_fits(scenarios: list[Scenario], settings: SimulationSettings) -> None:
    """Refuse a scenario whose objects (with the two walls) do not all get a row."""
    rows = settings.max_objects
    over = [s.id for s in scenarios if len(s.objects) + len(WALL_IDS) > rows]
    if over:
        raise ScenarioSetError(f"{', '.join(over[:3])}: more objects than the observation's "
                               f"{rows} rows (settings.max_objects) hold with the walls")


@dataclass(frozen=True)
class ScenarioPool:
    """A run's training set and its seeded per-episode draw."""

    scenarios: tuple[Scenario, ...]
    seed: int

    def index_for(self, episode: int) -> int:
        seq = np.random.SeedSequence(self.seed, spawn_key=(int(Stream.SCENE), episode, DRAW_KEY))
        return int(np.random.default_rng(seq).integers(len(self.scenarios)))

    def for_episode(self, episode: int) -> Scenario:
        """The scenario training episode ``episode`` (0-based) is played in."""
        return self.scenarios[self.index_for(episode)]

    def by_id(self) -> dict[str, Scenario]:
        return {s.id: s for s in self.scenarios}


def write_pool(scenarios: list[Scenario], directory: Path) -> None:
    """Each scenario as a catalog file (loadable by ``load_catalog``)."""
    from trainer.generator_toml import scenario_toml

    directory.mkdir(parents=True, exist_ok=True)
    for scenario in scenarios:
        text = scenario_toml(scenario.model_dump(mode="json", exclude_defaults=True),
                             "A generalist run's training scenario (copied when it started).")
        (directory / f"{scenario.id}.toml").write_text(text, encoding="utf-8")


def run_pool(config: TrainConfig, run_root: Path, show_progress: bool = False) -> ScenarioPool:
    """The run's training set: read from ``RUN/scenarios/`` when there, else drawn from
    ``config.scenarios`` and written there first."""
    if config.scenarios is None:
        raise ScenarioSetError("not a generalist run (no --scenarios)")
    directory = Path(run_root) / POOL_DIR
    if directory.is_dir() and any(directory.glob("*.toml")):
        scenarios = list(load_catalog(directory).values())
    else:
        scenarios = load_scenario_set(config.scenarios, config.scenario_count,
                                      config.scenario_seed, show_progress)
        if not scenarios:
            raise ScenarioSetError(f"--scenarios {config.scenarios!r}: no scenarios")
        tmp = directory.with_name(POOL_DIR + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        if Path(config.scenarios).is_dir():  # the files as they are, comments included
            tmp.mkdir(parents=True)
            for scenario in scenarios:
                shutil.copyfile(Path(config.scenarios) / f"{scenario.id}.toml",
                                tmp / f"{scenario.id}.toml")
        else:
            write_pool(scenarios, tmp)
        tmp.rename(directory)
    return ScenarioPool(tuple(scenarios), config.seed)
