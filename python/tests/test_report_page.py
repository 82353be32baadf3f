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


def _table(claim, verdicts):
    """The claims table of one study with `claim`, judged `verdicts` by regime tag."""
    from types import SimpleNamespace

    from sabb_studies.report import claims_table

    study = SimpleNamespace(name="s", figure="Fig. 0", claims=[claim],
                            regimes=[SimpleNamespace(tag=t) for t in verdicts])
    written = [{"study": study, "verdicts": [{"claim": claim, "regime": t, "verdict": v, "detail": "d"}
                                              for t, v in verdicts.items()]}]
    return "\n".join(claims_table(written))


def test_a_row_that_passes_still_shows_its_caveat():
    claim = {"section": "4.3", "paper": "It rises.", "explanation": "Only on a beat in the light regime."}
    table = _table(claim, {"stiff": True, "light": True})
    assert "Only on a beat in the light regime." in table
    assert "not reproduced" not in table


def test_a_control_row_is_printed_as_a_control_not_as_a_failure():
    claim = {"section": "4.2", "paper": "(Control, not the paper's words.) A line grows.", "control": True}
    table = _table(claim, {"stiff": False, "light": True})
    assert "control does not hold" in table and "control holds" in table
    assert "class='no'" not in table and "not reproduced" not in table
    # Every control row of the study files is marked as one.
    import tomllib

    from sabb_studies import ROOT

    for path in sorted((ROOT / "python" / "sabb_studies" / "studies").glob("*.toml")):
        for c in tomllib.loads(path.read_text()).get("claim", []):
            if c.get("paper", "").startswith("(Control"):
                assert c.get("control") is True, f"{path.name}: {c['paper'][:40]}… is a control row"
