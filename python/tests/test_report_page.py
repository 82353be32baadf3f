"""The report's page can be moved: it names no absolute path, and every link and image is a
file in its own folder (issue 32, section 4)."""

import re
from pathlib import Path

from sabb_studies import ROOT
from sabb_studies.report import shown_path, write_index


def test_paths_are_shown_relative_to_the_repository_or_by_name():
    assert shown_path(ROOT / "target" / "fmu" / "sabb.fmu") == "target/fmu/sabb.fmu"
    assert shown_path("/elsewhere/builds/sabb.fmu") == "sabb.fmu"
    assert shown_path("examples/flexible_rotor/report.toml") == "examples/flexible_rotor/report.toml"


def test_the_page_names_no_absolute_path_and_links_only_into_its_folder(tmp_path):
    elsewhere = tmp_path / "builds" / "target" / "fmu" / "sabb.fmu"
    system = {"title": "A coupled system", "description": "Two bearings.", "source": str(ROOT / "examples" / "x.toml"),
              "files": ["rotor.png", "rotor.csv.gz"], "html": ""}
    out = tmp_path / "report"
    out.mkdir()
    page = write_index(out, [], 1.0, str(elsewhere), [system]).read_text()
    for absolute in (str(tmp_path), str(ROOT)):
        assert absolute not in page, f"the page names {absolute}"
    targets = re.findall(r"(?:href|src)='([^']*)'", page)
    assert "rotor.png" in targets and "rotor.csv.gz" in targets
    for target in targets:
        if target.startswith("#") or target.startswith("https://"):
            continue
        assert "/" not in target and ":" not in target and target != "..", f"a link out of the folder: {target}"
