"""``trainer publish``: everything the service needs from the simulator, written once as files
(the reference policies' decisions and the survey pictures) so the service never simulates;
with ``--generated DIR`` also a set of generated scenarios in full, with their pictures and
reference decisions, so the survey can ask them (publication format 2)."""

from __future__ import annotations

from pathlib import Path

from dilemma_contract.catalog import (
    CatalogError,
    Scenario,
    catalog_digest,
    default_catalog,
    load_catalog,
)
from dilemma_contract.files import write_json
from dilemma_contract.publication import (
    PICTURES_DIR,
    Publication,
    clashing_ids,
    publication_file,
)
from trainer.pictures import write_scene_pictures
from trainer.reference import all_reference_options


def generated_set(directory: Path) -> dict[str, Scenario]:
    """The catalog files in ``directory`` (as ``trainer generate`` writes them), refused when
    an id is also a hand-built scenario's."""
    scenarios = load_catalog(Path(directory))
    clash = clashing_ids(scenarios)
    if clash:
        raise CatalogError(f"{directory}: {', '.join(clash)} is also a hand-built scenario's "
                           "id; a generated set needs ids of its own (gen-<family>-<seed>-<n>)")
    return scenarios


def publish(out: Path, generated: Path | None = None) -> Publication:
    """Solve the reference policies and draw the pictures of the shipped catalog into ``out``,
    and of the generated scenarios in ``generated`` when given."""
    catalog = default_catalog()
    extra = generated_set(generated) if generated is not None else {}
    scenarios = [*catalog.values(), *extra.values()]
    pictures = write_scene_pictures(scenarios, Path(out) / PICTURES_DIR)
    publication = Publication(
        catalog=catalog_digest(catalog),
        reference_decisions=all_reference_options(scenarios),
        pictures={path.stem: f"{PICTURES_DIR}/{path.name}" for path in pictures},
        scenarios=extra, generated=catalog_digest(extra) if extra else None)
    write_json(publication_file(out), publication)
    return publication
