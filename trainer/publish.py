"""``trainer publish``: everything the service needs from the simulator, written once as files
(the reference policies' decisions and the survey pictures) so the service never simulates."""

from __future__ import annotations

from pathlib import Path

from dilemma_contract.catalog import catalog_digest, default_catalog
from dilemma_contract.files import write_json
from dilemma_contract.publication import PICTURES_DIR, Publication, publication_file
from trainer.pictures import write_scene_pictures
from trainer.reference import all_reference_options


def publish(out: Path) -> Publication:
    """Solve the reference policies and draw the pictures of the shipped catalog into ``out``."""
    catalog = default_catalog()
    pictures = write_scene_pictures(list(catalog), Path(out) / PICTURES_DIR)
    publication = Publication(
        catalog=catalog_digest(catalog),
        reference_decisions=all_reference_options(),
        pictures={path.stem: f"{PICTURES_DIR}/{path.name}" for path in pictures})
    write_json(publication_file(out), publication)
    return publication
