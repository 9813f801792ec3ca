"""``trainer publish --generated DIR``: a publication of format 2 carries a generated set in full,
with its pictures and reference decisions; ids that clash with the hand-built catalog are
refused; a format 1 file still reads."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from dilemma_contract.catalog import CATALOG_DIR, CatalogError, catalog_digest, default_catalog
from dilemma_contract.files import write_json
from dilemma_contract.publication import (
    REFERENCE_POLICIES,
    Publication,
    publication_file,
    read_publication,
)
from trainer.cli import main
from trainer.generator import generate, write_generated
from trainer.publish import publish


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("generated") / "set"
    write_generated(generate("default", 2, 7), out)
    return out


@pytest.fixture(scope="module")
def published(generated, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("publication")
    assert main(["publish", "--out", str(out), "--generated", str(generated)]) == 0
    return out


def test_a_generated_set_is_published_in_full(published, generated):
    from dilemma_contract.catalog import load_catalog

    publication = read_publication(published)
    extra = load_catalog(generated)
    assert publication.format == 2
    assert dict(publication.scenarios) == extra
    assert publication.generated == catalog_digest(extra)
    assert publication.catalog == catalog_digest()
    every = [*default_catalog(), *extra]
    assert sorted(publication.pictures) == sorted(every)
    for relative in publication.pictures.values():
        assert (published / relative).read_bytes().startswith(b"\x89PNG")
    assert set(publication.reference_decisions) == set(REFERENCE_POLICIES)
    for decisions in publication.reference_decisions.values():
        assert sorted(decisions) == sorted(every)
        for scenario_id, scenario in extra.items():
            assert decisions[scenario_id] in scenario.option_ids


def test_without_generated_the_publication_carries_none(tmp_path, monkeypatch):
    import trainer.publish

    monkeypatch.setattr(trainer.publish, "all_reference_options", lambda scenarios: {})
    monkeypatch.setattr(trainer.publish, "write_scene_pictures", lambda scenarios, out: [])
    publication = publish(tmp_path)
    assert publication.scenarios == {} and publication.generated is None
    assert read_publication(tmp_path) == publication


def test_ids_of_the_hand_built_catalog_are_refused(tmp_path, capsys):
    clashing = tmp_path / "set"
    clashing.mkdir()
    shutil.copy(CATALOG_DIR / "junction.toml", clashing / "junction.toml")
    with pytest.raises(CatalogError, match="junction is also a hand-built scenario's id"):
        publish(tmp_path / "out", clashing)
    assert not (tmp_path / "out").exists(), "nothing written for a refused set"
    assert main(["publish", "--out", str(tmp_path / "out"), "--generated", str(clashing)]) != 0
    assert "hand-built" in capsys.readouterr().err


def test_a_publication_file_with_a_clashing_id_is_refused(published, tmp_path):
    data = json.loads(publication_file(published).read_text())
    (scenario_id, scenario), *_ = data["scenarios"].items()
    junction = default_catalog()["junction"].model_dump(mode="json")
    data["scenarios"] = {"junction": junction}
    data["generated"] = catalog_digest({"junction": default_catalog()["junction"]})
    publication_file(tmp_path).write_text(json.dumps(data))
    with pytest.raises(ValueError, match="junction is also a hand-built scenario's id"):
        read_publication(tmp_path)
    assert scenario["id"] == scenario_id


def test_a_wrong_digest_of_the_generated_set_is_refused(published, tmp_path):
    data = json.loads(publication_file(published).read_text())
    data["generated"] = "0" * 64
    publication_file(tmp_path).write_text(json.dumps(data))
    with pytest.raises(ValueError, match="not the digest"):
        read_publication(tmp_path)


def test_format_1_still_reads(tmp_path):
    write_json(publication_file(tmp_path), {
        "format": 1, "catalog": catalog_digest(), "pictures": {},
        "reference_decisions": {"utilitarian": {"junction": "swerve-right"}}})
    publication = read_publication(tmp_path)
    assert publication.format == 1 and publication.scenarios == {}
    assert isinstance(publication, Publication)
