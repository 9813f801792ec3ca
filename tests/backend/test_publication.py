"""The trainer's publication in the service: imported whole or refused with the reason, and read
back only while it matches the catalog."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from backend.publication import (
    PublicationError,
    has_picture,
    import_publication,
    reference_decisions,
)
from dilemma_contract.publication import publication_file


def edited(trained: Path, tmp_path: Path, change) -> Path:
    copy = tmp_path / "publication"
    shutil.copytree(trained / "publication", copy)
    data = json.loads(publication_file(copy).read_text())
    change(data)
    publication_file(copy).write_text(json.dumps(data))
    return copy


def test_an_imported_publication_gives_pictures_and_reference_decisions(trained, tmp_path):
    data = tmp_path / "data"
    summary = import_publication(trained / "publication", data)
    assert summary.pictures >= 8 and summary.reference_policies >= 6
    assert has_picture(data, "junction") and not has_picture(data, "no-such-scenario")
    assert reference_decisions(data)["maximin-leximin"]["junction"]
    assert not has_picture(tmp_path / "empty", "junction"), "no publication: no pictures"


@pytest.mark.parametrize(("change", "reason"), [
    (lambda d: d.update(catalog="0" * 64), "another scenario catalog"),
    (lambda d: d["reference_decisions"]["utilitarian"].update(junction="fly"),
     "not an option of the catalog"),
    (lambda d: d["pictures"].update(junction="../../etc/passwd.png"), "not a PNG file inside"),
    (lambda d: d.update(format=99), "format 99"),
])
def test_a_publication_the_service_cannot_use_is_refused_and_writes_nothing(
        trained, tmp_path, change, reason):
    data = tmp_path / "data"
    with pytest.raises(PublicationError, match=reason):
        import_publication(edited(trained, tmp_path, change), data)
    assert not data.exists()
