"""The trainer's publication inside the service: ``backend import PUBLICATION`` copies it into the
data directory, and the survey and the dashboard read it from there. Nothing here simulates;
without a publication the survey shows no pictures and the dashboard no reference policies.
A publication of format 2 may also carry generated scenarios in full: they are checked like
the catalog's (options, pictures, reference decisions) and become known to the service
(``backend.study_catalog`` decides whether the survey asks them)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from pydantic import ValidationError

from dilemma_contract.catalog import Scenario, catalog_digest, default_catalog
from dilemma_contract.files import write_bytes, write_json
from dilemma_contract.publication import (
    PICTURES_DIR,
    Publication,
    is_publication,
    publication_file,
    read_publication,
)

__all__ = ["PublicationError", "generated_scenarios", "import_publication", "is_publication",
           "reference_decisions"]


class PublicationError(ValueError):
    """The folder is not a publication this service can use; the message says why."""


@dataclass(frozen=True)
class PublicationSummary:
    pictures: int
    reference_policies: int
    generated_scenarios: int = 0


def _checked(directory: Path) -> Publication:
    try:
        publication = read_publication(directory)
    except (OSError, ValueError, ValidationError) as exc:
        raise PublicationError(f"{publication_file(directory)}: {exc}") from exc
    if publication.catalog != catalog_digest():
        raise PublicationError(
            f"{directory}: published for another scenario catalog; run `trainer publish` again "
            "with this version")
    catalog = {**default_catalog(), **publication.scenarios}
    for policy, decisions in publication.reference_decisions.items():
        for scenario_id, option in decisions.items():
            if scenario_id not in catalog or option not in catalog[scenario_id].option_ids:
                raise PublicationError(f"reference_decisions.{policy}.{scenario_id}: "
                                       f"{option!r} is not an option of the catalog or of "
                                       "the publication's generated scenarios")
    for scenario_id, relative in publication.pictures.items():
        source = (directory / relative).resolve()
        if scenario_id not in catalog:
            raise PublicationError(f"pictures.{scenario_id}: not a scenario of the catalog or "
                                   "of the publication's generated scenarios")
        if directory.resolve() not in source.parents or source.suffix != ".png" \
                or not source.is_file() or source.is_symlink():
            raise PublicationError(f"pictures.{scenario_id}: {relative!r} is not a PNG file "
                                   "inside the publication")
    return publication


def import_publication(directory: Path, data_dir: Path) -> PublicationSummary:
    """Check the whole publication, then copy its pictures and its file into ``data_dir``
    (each file atomically; the publication file last, so a reader never sees decisions whose
    pictures are not there yet)."""
    directory = Path(directory)
    publication = _checked(directory)
    pictures = {}
    for scenario_id, relative in publication.pictures.items():
        name = f"{scenario_id}.png"
        write_bytes(data_dir / PICTURES_DIR / name, (directory / relative).read_bytes())
        pictures[scenario_id] = f"{PICTURES_DIR}/{name}"
    write_json(publication_file(data_dir), publication.model_copy(update={"pictures": pictures}))
    _looked.clear()
    return PublicationSummary(pictures=len(pictures),
                              reference_policies=len(publication.reference_decisions),
                              generated_scenarios=len(publication.scenarios))


@lru_cache(maxsize=4)
def _read(path: Path, mtime_ns: int) -> Publication | None:
    """The publication at ``path`` as of ``mtime_ns`` if it is for this catalog (read and
    checked once per version of the file: the survey asks on every request)."""
    try:
        publication = read_publication(path.parent)
    except (OSError, ValueError, ValidationError):
        return None
    return publication if publication.catalog == catalog_digest() else None


RECHECK_SECONDS = 1.0
"""How long a look at the publication file is trusted: an import by ``backend import`` (another
process) shows within this; one in this process, at once. Looking on every request (a stat
and the path built) took 36 µs of each under cProfile, 2 µs after (tests/bench/answer_cpu.py
--profile)."""
_looked: dict[Path, tuple[float, Path, int | None]] = {}
"""data_dir -> (when it was looked at, its publication file, that file's mtime then, None for
no file)."""


def current_publication(data_dir: Path) -> Publication | None:
    """The publication imported into ``data_dir`` (re-read when a new import replaces it)."""
    now = time.monotonic()
    looked = _looked.get(data_dir)
    if looked is None or now - looked[0] >= RECHECK_SECONDS:
        path = publication_file(data_dir)
        try:
            mtime: int | None = path.stat().st_mtime_ns
        except FileNotFoundError:
            mtime = None
        looked = _looked[data_dir] = (now, path, mtime)
    _, path, mtime = looked
    return None if mtime is None else _read(path, mtime)


def reference_decisions(data_dir: Path) -> dict[str, dict[str, str]]:
    """reference policy -> scenario -> option id; empty before a publication is imported."""
    publication = current_publication(data_dir)
    return dict(publication.reference_decisions) if publication else {}


def generated_scenarios(data_dir: Path) -> dict[str, Scenario]:
    """The generated scenarios of the imported publication, by id; empty without one (or with
    a publication of format 1)."""
    publication = current_publication(data_dir)
    return dict(publication.scenarios) if publication else {}


def has_picture(data_dir: Path, scenario_id: str) -> bool:
    publication = current_publication(data_dir)
    return bool(publication) and scenario_id in publication.pictures
