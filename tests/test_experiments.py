"""The experiment framework (issue 5, items 1 and 6): verdicts computed from measured values and tolerances, the
registry, the artefacts and their order, the CLI. The experiments themselves are tested in the robots' test
files; the slow ones in tests/test_experiments_all.py (marked slow, run by scripts/run_slow_tests.py)."""

import json
import math

import pytest

from cubli_mj import experiments as ex
from cubli_mj.cli import main
from cubli_mj.robots import ROBOTS


def test_close_to_judges_absolute_and_relative_tolerances():
    c = ex.close_to("c", "q [s]", 0.7, 0.75, 0.1, if_differs="why")
    assert c.verdict == ex.AGREES and "0.05" in c.reason
    c = ex.close_to("c", "q [s]", 0.7, 0.32, 0.1, if_differs="the plant differs")
    assert c.verdict == ex.DIFFERS and c.reason.endswith("the plant differs")
    assert ex.close_to("c", "q", 100.0, 104.0, 0.05, relative=True, if_differs="x").verdict == ex.AGREES
    assert ex.close_to("c", "q", 100.0, 106.0, 0.05, relative=True, if_differs="x").verdict == ex.DIFFERS
    assert ex.close_to("c", "q", 1.0, None, 0.1, if_differs="never settled").verdict == ex.DIFFERS
    with pytest.raises(ValueError):
        ex.close_to("c", "q", 1.0, math.nan, 0.1, if_differs="x")


def test_within_holds_and_not_comparable():
    assert ex.within("c", "q", 0.5, upper=1.0, if_differs="x").verdict == ex.AGREES
    assert ex.within("c", "q", 1.5, upper=1.0, if_differs="slow").verdict == ex.DIFFERS
    assert ex.within("c", "q", 0.5, lower=0.6, upper=1.0, if_differs="x").verdict == ex.DIFFERS
    assert ex.within("c", "q", None, upper=1.0, if_differs="never").verdict == ex.DIFFERS
    with pytest.raises(ValueError):
        ex.within("c", "q", 0.5, if_differs="x")
    assert ex.holds("c", "q", True, if_differs="x").verdict == ex.AGREES
    assert ex.holds("c", "q", True, expected=False, if_differs="it recovered").verdict == ex.DIFFERS
    assert ex.not_comparable("c", "q", 1.0, 2.0, "hardware only").verdict == ex.NOT_COMPARABLE
    with pytest.raises(ValueError):
        ex.not_comparable("c", "q", 1.0, 2.0, "")


def test_registry_names_are_unique_and_belong_to_robots():
    found = ex.all_experiments()
    assert found, "no experiments registered"
    for name, e in found.items():
        assert name == e.name and e.robot in ROBOTS and e.source and e.title
    with pytest.raises(ex.ParamError, match="unknown experiment"):
        ex.get_experiment("no-such-experiment")


def test_write_puts_summary_last_and_removes_stale_files(tmp_path):
    e = ex.get_experiment("mirante-4.5.2")
    outcome = e.run()
    earlier = ex.Outcome(outcome.claims, {"old-figure": outcome.figures[next(iter(outcome.figures))]}, outcome.runs)
    ex.write(e, earlier, tmp_path, 1.0)  # an earlier experiment here wrote old-figure.png (its manifest says so)
    assert (tmp_path / "old-figure.png").exists()
    (tmp_path / "summary.json").write_text(json.dumps({"figures": ["photo.png", "../outside.png"]}))  # not ours
    (tmp_path / "photo.png").write_bytes(b"the user's")
    (tmp_path / "notes.txt").write_text("the user's")
    written = ex.write(e, outcome, tmp_path, 1.0)
    assert written[-1] == "summary.json" and "run.rrd" in written
    assert not (tmp_path / "old-figure.png").exists()
    assert (tmp_path / "photo.png").read_bytes() == b"the user's" and (tmp_path / "notes.txt").exists()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["verdicts"] == ex.verdict_counts(outcome.claims)
    for claim in summary["claims"]:
        assert claim["verdict"] in ex.VERDICTS and claim["reason"]
    for name in summary["figures"] + ["run.rrd"]:
        assert (tmp_path / name).stat().st_size > 1000
    # an outcome without a simulation cannot write a run.rrd: nothing claims to be complete
    (tmp_path / "summary.json").unlink()
    with pytest.raises(ValueError):
        ex.write(e, ex.Outcome(outcome.claims, {}, []), tmp_path, 1.0)
    assert not (tmp_path / "summary.json").exists()


def test_cli_lists_runs_and_rejects_bad_names(tmp_path, capsys):
    assert main(["experiment", "--list"]) == 0
    listed = capsys.readouterr().out
    assert all(name in listed for name in ex.all_experiments())
    assert main(["experiment", "--list", "--json"]) == 0
    assert {x["name"] for x in json.loads(capsys.readouterr().out)} == set(ex.all_experiments())
    assert main(["experiment", "nope", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown experiment 'nope'" in err and not (tmp_path / "x").exists()
    assert main(["experiment"]) == 2
    assert "needs a NAME" in capsys.readouterr().err
    assert main(["experiment", "mirante-4.5.2", "--out", str(tmp_path / "m")]) == 0
    out = capsys.readouterr().out
    assert "mirante-4.5.2" in out and "[agrees]" in out
    visible = {p.name for p in (tmp_path / "m").iterdir() if not p.name.startswith(".")}  # not the lock, manifest
    assert visible == {"summary.json", "run.rrd", "scenario-4.5.2.png"}


def test_view_says_how_without_a_display(tmp_path, capsys, monkeypatch):
    assert main(["view", str(tmp_path)]) == 2
    assert "no run.rrd" in capsys.readouterr().err
    (tmp_path / "run.rrd").write_bytes(b"x")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    assert main(["view", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "no display" in out and str(tmp_path / "run.rrd") in out
    from cubli_mj import view

    monkeypatch.setenv("DISPLAY", ":0")
    status, command = view.view(tmp_path, dry_run=True)
    assert status == 0 and command.endswith(str(tmp_path / "run.rrd"))
    monkeypatch.setattr(view, "viewer_executable", lambda: None)
    status, message = view.view(tmp_path)
    assert "pip install rerun-sdk==0.41.0" in message


def test_the_doc_lists_every_experiment_and_its_claims():
    """The committed docs/experiments.md covers the registry (its numbers are compared with fresh summaries in
    the slow tests/test_experiments_all.py)."""
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "experiments.md").read_text()
    for name in ex.all_experiments():
        assert f"\n## {name}\n" in doc, f"docs/experiments.md lacks {name}: rerun scripts/run_experiments.py"


def test_markdown_report_counts_and_escapes():
    claims = [ex.close_to("max |x| small", "|x| [m]", 1.0, 1.05, 0.1, if_differs="x").as_dict(),
              ex.not_comparable("shape", "q", None, [1, 2], "figure lost").as_dict()]
    summary = {"experiment": "e-1.2", "source": "S", "title": "T", "claims": claims,
               "verdicts": {ex.AGREES: 1, ex.DIFFERS: 0, ex.NOT_COMPARABLE: 1}}
    text = ex.markdown_report([summary])
    assert "1 experiments, 2 claims: 1 agree, 0 differ, 1 not comparable." in text
    assert "max \\|x\\| small" in text and "| **agrees** |" in text and "[1, 2]" in text


def test_the_readme_quotes_the_docs_totals():
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    totals = re.search(r"\d+ experiments, \d+ claims: \d+ agree, \d+ differ, \d+ not comparable",
                       (root / "docs" / "experiments.md").read_text()).group(0)
    assert totals in (root / "README.md").read_text(), f"README.md should quote docs/experiments.md's '{totals}'"
