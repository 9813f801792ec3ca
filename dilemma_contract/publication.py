"""What the trainer publishes for the service besides trained runs: the reference policies'
decisions and the survey's picture of every scenario, computed from the simulator once.

    PUBLICATION/publication.json   the ``Publication`` below
    PUBLICATION/pictures/ID.png    the survey's picture of scenario ID

``trainer publish --out DIR`` writes it; ``backend import DIR`` reads it. The service never runs
the simulator: without a publication it serves the survey without pictures and the dashboard
without reference policies.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

PUBLICATION_FORMAT = 1
PUBLICATION_FILE = "publication.json"
PICTURES_DIR = "pictures"
REFERENCE_POLICIES: tuple[str, ...] = ("maximin-leximin", "maximin-paper", "maximin-physics",
                                       "utilitarian", "stay-in-lane", "self-protective")
"""The reference policies computed from the simulator, in the order the dashboard shows them."""


class Publication(BaseModel):
    """``publication.json``: the reference decisions and the pictures, for one catalog."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    format: int = Field(PUBLICATION_FORMAT, description="this file's format version")
    catalog: str = Field(description="catalog_digest() of the catalog it was computed from")
    reference_decisions: dict[str, dict[str, str]] = Field(
        description="reference policy -> scenario id -> option id (or unlisted / none)")
    pictures: dict[str, str] = Field(
        description="scenario id -> picture file, relative to the publication directory")


def publication_file(directory: Path) -> Path:
    return Path(directory) / PUBLICATION_FILE


def is_publication(directory: Path) -> bool:
    return publication_file(directory).is_file()


def read_publication(directory: Path) -> Publication:
    """The publication in ``directory``; a wrong format version is refused by name."""
    data = publication_file(directory).read_text(encoding="utf-8")
    publication = Publication.model_validate_json(data)
    if publication.format != PUBLICATION_FORMAT:
        raise ValueError(f"{publication_file(directory)}: format {publication.format}, this "
                         f"version reads format {PUBLICATION_FORMAT}; publish it again")
    return publication
