"""Typed reports: the committed benchmark JSON files read back and re-written key for key, tables, plots,
and the output checks made before any evaluation."""

from __future__ import annotations

import io
import json

import pytest
from paths import REPO
from PIL import Image
from rich.console import Console

from gsdit.errors import InputError
from gsdit.eval.report import (
    NovelViewReport,
    TrackingReport,
    check_outputs,
    plot_tracking,
    read_report,
)

RESULTS = REPO / "benchmarks" / "results"
TRACKING = sorted(RESULTS.glob("tracking-*-*.json")) + sorted(RESULTS.glob("track-runs/tracking-*.json"))
NOVEL_VIEW = sorted(RESULTS.glob("novel-view-*.json"))


def _table_text(table) -> str:
    con = Console(file=io.StringIO(), width=160)
    con.print(table)
    return con.file.getvalue()


def test_committed_results_round_trip_key_for_key():
    assert TRACKING and NOVEL_VIEW
    for path in TRACKING + NOVEL_VIEW:
        doc = json.loads(path.read_text())
        rep = read_report(path)
        assert isinstance(rep, TrackingReport if doc["format"] == "gsdit-eval-tracking" else NovelViewReport)
        again = rep.to_json()
        assert again == doc, path.name
        assert json.dumps(again, indent=1) == json.dumps(doc, indent=1), path.name  # same key order


def test_tracking_report_write_table_and_plot(tmp_path):
    rep = read_report(RESULTS / "tracking-synth-dis.json")
    png = rep.write(tmp_path / "r.json")
    back = json.loads((tmp_path / "r.json").read_text())
    assert png == tmp_path / "r.png" and back["plot"] == "r.png"
    assert back["metrics"] == rep.to_json()["metrics"] and back["videos"] == rep.to_json()["videos"]
    assert png.exists() and Image.open(png).size[0] > 400
    rep.write(tmp_path / "s.json", tmp_path / "plots" / "s.svg")
    assert json.loads((tmp_path / "s.json").read_text())["plot"] == str(tmp_path / "plots" / "s.svg")
    text = _table_text(rep.table())
    assert "synth-1" in text and "2D AJ" in text and "3D APD" in text and "without rescaling" in text
    plot_tracking([rep, read_report(RESULTS / "tracking-synth-init.json")], tmp_path / "both.png")
    assert (tmp_path / "both.png").exists()


def test_novel_view_report_write_and_tables(tmp_path):
    syn = read_report(RESULTS / "novel-view-synth.json")
    png = syn.write(tmp_path / "nv.json")
    assert png.exists() and json.loads((tmp_path / "nv.json").read_text())["summary"] == syn.summary
    assert "up-left" in _table_text(syn.table())
    rgbd = read_report(RESULTS / "novel-view-rgbd.json")
    assert "last frame" in _table_text(rgbd.table())
    rgbd.save_plot(tmp_path / "rgbd.png")
    assert (tmp_path / "rgbd.png").exists()


def test_read_report_refuses_other_files(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_report(tmp_path / "none.json")
    (tmp_path / "a.json").write_text("{not json")
    with pytest.raises(InputError, match="cannot read report"):
        read_report(tmp_path / "a.json")
    (tmp_path / "b.json").write_text(json.dumps({"format": "gsdit-bench-track"}))
    with pytest.raises(InputError, match="not a gsdit evaluation report"):
        read_report(tmp_path / "b.json")
    doc = json.loads((RESULTS / "tracking-synth-dis.json").read_text())
    with pytest.raises(InputError, match="version"):
        TrackingReport.from_json(dict(doc, version=7))
    with pytest.raises(InputError, match="not a gsdit-eval-novel-view"):
        NovelViewReport.from_json(doc)


def test_check_outputs(tmp_path):
    assert check_outputs(None, None) == (None, None)
    new = tmp_path / "new"
    assert check_outputs(new / "r.json", None) == (new / "r.json", new / "r.png")
    assert check_outputs(None, tmp_path / "p.pdf") == (None, tmp_path / "p.pdf")
    assert not (tmp_path / "new").exists()
    (tmp_path / "file").write_text("x")
    for js, plot, needle in [
        (tmp_path / "file" / "r.json", None, "not a folder"),
        (tmp_path / "file" / "a" / "r.json", None, "not a folder"),
        (tmp_path, None, "is a folder"),
        (tmp_path / "r.json", tmp_path / "r.json", "plot's suffix"),
        (tmp_path / "r.png", None, "same file"),
        (tmp_path / "r.json", tmp_path / "p.txt", "--plot"),
        (None, tmp_path / "file" / "p.png", "--plot"),
    ]:
        with pytest.raises(InputError, match=needle):
            check_outputs(js, plot)
