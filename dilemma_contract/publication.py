"""What the trainer publishes for the service besides trained runs: the reference policies'
decisions and the survey's picture of every scenario, computed from the simulator once, and
(format 2) a set of generated scenarios the survey may ask as well.

    PUBLICATION/publication.json   the ``Publication`` below
    PUBLICATION/pictures/ID.png    the survey's picture of scenario ID

``trainer publish --out DIR [--generated GENERATED_DIR]`` writes it; ``backend import DIR`` reads
it. The service never runs the simulator: without a publication it serves the survey without
pictures and the dashboard without reference policies, and it knows no generated scenario. A
generated scenario travels in full (the same ``Scenario`` as a catalog file), since the service
has no other copy of it; its picture and reference decisions sit beside the hand-built ones'.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator

from dilemma_contract.catalog import Scenario, catalog_digest, default_catalog

PUBLICATION_FORMAT = 2
READABLE_FORMATS = (1, 2)
"""Format 1 carries no generated scenarios; it still reads (as a publication of none)."""
PUBLICATION_FILE = "publication.json"
PICTURES_DIR = "pictures"
REFERENCE_POLICIES: tuple[str, ...] = ("maximin-leximin", "maximin-paper", "maximin-physics",
                                       "utilitarian", "stay-in-lane", "self-protective")
"""The reference policies computed from the simulator, in the order the dashboard shows them."""


class Publication(BaseModel):
    """``publication.json``: the reference decisions and the pictures, for one catalog, and
    the generated scenarios published with it (none in format 1)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    format: int = Field(PUBLICATION_FORMAT, description="this file's format version")
    catalog: str = Field(description="catalog_digest() of the catalog it was computed from")
    reference_decisions: dict[str, dict[str, str]] = Field(
        description="reference policy -> scenario id -> option id (or unlisted / none), for "
                    "the catalog's scenarios and the generated ones")
    pictures: dict[str, str] = Field(
        description="scenario id -> picture file, relative to the publication directory")
    scenarios: dict[str, Scenario] = Field(
        default_factory=dict, description="the generated scenarios, in full, by id (format 2)")
    generated: str | None = Field(
        default=None, description="catalog_digest() of ``scenarios``; null when there are none")

    @model_validator(mode="after")
    def _check_generated(self) -> Publication:
        for scenario_id, scenario in self.scenarios.items():
            if scenario.id != scenario_id:
                raise ValueError(f"scenarios.{scenario_id}: the scenario's id is "
                                 f"{scenario.id!r}")
        expected = catalog_digest(dict(self.scenarios)) if self.scenarios else None
        if self.generated != expected:
            raise ValueError(f"generated: {self.generated!r} is not the digest of the "
                             f"{len(self.scenarios)} generated scenarios ({expected!r})")
        return self


def clashing_ids(generated: dict[str, Scenario]) -> list[str]:
    """Generated ids that are also hand-built ones: a generated set may never shadow or be
    mistaken for a catalog scenario, so a publication holding one is refused."""
    return sorted(set(generated) & set(default_catalog()))


def publication_file(directory: Path) -> Path:
    return Path(directory) / PUBLICATION_FILE


def is_publication(directory: Path) -> bool:
    return publication_file(directory).is_file()


def read_publication(directory: Path) -> Publication:
    """The publication in ``directory``; a format this version cannot read is refused by name,
    as is a generated id that is also a catalog one."""
    data = publication_file(directory).read_text(encoding="utf-8")
    publication = Publication.model_validate_json(data)
    if publication.format not in READABLE_FORMATS:
        raise ValueError(f"{publication_file(directory)}: format {publication.format}, this "
                         f"version reads formats {', '.join(map(str, READABLE_FORMATS))}; "
                         "publish it again")
    if publication.format < 2 and publication.scenarios:
        raise ValueError(f"{publication_file(directory)}: format 1 carries no generated "
                         "scenarios")
    clash = clashing_ids(dict(publication.scenarios))
    if clash:
        raise ValueError(f"scenarios: {', '.join(clash)} is also a hand-built scenario's id; "
                         "a generated set needs ids of its own (gen-<family>-<seed>-<n>)")
    return publication
