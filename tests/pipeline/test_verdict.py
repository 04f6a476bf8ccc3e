"""The run's verdict, separate from whether the pipeline ran (funart.pipeline.report), and its exit code."""

from __future__ import annotations

import pytest

from funart.exit_codes import VERDICT_EXIT
from funart.pipeline.report import FLAG_LEGEND, headline, report_html, verdict
from funart.sim_check import FLAGS


def _row(name: str, sim: dict | None) -> dict:
    return {"name": name, "label": "door", "kind": "rotational", "fies": [], "scores": None, "free_range": None,
            "joint": {"type": "revolute", "axis": [0, 0, 1], "origin": [0, 0, 0], "lower": 0.0, "upper": 1.5},
            "simulation": sim or {}}


def _report(rows: list[dict] | None, error: str | None = None, objects: int = 1) -> dict:
    objs = [{"name": f"o{i}", "gt_name": None, "num_voxels": 1, "frames_seen": 3, "prediction": {}, "preview": "p.png",
             "parts": rows if i == 0 else []} for i in range(objects)]
    return {"error": error, "failed_stage": "predict" if error else None, "objects": objs, "sequence": "seq", "stages": [],
            "num_objects": objects, "num_movable_parts": len(rows or []), "notes": [], "status": "failed" if error else "ok"}


VERIFIED = {"confidence": 0.9, "flags": []}
FLAGGED = {"confidence": 0.2, "flags": ["blocked_near_rest", "wrong_direction"]}


@pytest.mark.parametrize(
    "report, status, code, words",
    [
        (_report([_row("a", VERIFIED), _row("b", VERIFIED)]), "verified", 0, "VERIFIED: 2 of 2 joints verified"),
        (_report([_row("a", VERIFIED), _row("b", FLAGGED)]), "flagged", 3, "NOT VERIFIED: 1 of 2 joints verified, 1 flagged"),
        (_report([_row("a", VERIFIED), _row("b", None)]), "not checked", 5, "NOT CHECKED: 1 of 2 joints verified, 0 flagged, 1 not checked"),
        (_report([], objects=0), "empty", 4, "EMPTY RESULT: no objects were found"),
        (_report([], objects=2), "empty", 4, "2 objects were found but no movable part"),
        (_report([_row("a", VERIFIED)], error="weights unreadable"), "failed", 2, "FAILED: the run stopped at stage predict"),
    ],
)
def test_verdict_headline_and_exit_code(report, status, code, words):
    v = verdict(report)
    assert v["status"] == status and VERDICT_EXIT[status] == code
    assert words in headline(v)
    page = report_html({**report, "verdict": v}, {})
    assert headline(v).split(":")[0] in page and "Legend" in page


def test_every_flag_has_a_legend_and_the_page_explains_the_flags_it_shows():
    assert set(FLAG_LEGEND) == set(FLAGS)
    report = _report([_row("a", FLAGGED)])
    page = report_html({**report, "verdict": verdict(report)}, {})
    assert FLAG_LEGEND["wrong_direction"] in page and FLAG_LEGEND["blocked_near_rest"] in page
    assert FLAG_LEGEND["small_motion"] not in page  # only the flags it shows


def test_a_part_moving_below_the_resolution_is_not_checked_as_a_jointed_fie_is():
    small = {"confidence": 0.5, "flags": ["small_motion"]}
    v = verdict(_report([_row("a", VERIFIED), _row("button", small)]))
    assert (v["status"], v["verified"], v["flagged"], v["not_checked"]) == ("not checked", 1, 0, 1)
    v = verdict(_report([_row("button", {"confidence": 0.5, "flags": ["small_motion", "kind_label_mismatch"]})]))
    assert v["not_checked"] == 1  # the sweep says nothing either way; the label's hint is in the flags


def _fie_row(name: str, sim: dict) -> dict:
    return {"name": name, "label": "knob", "owner": "base", "scores": None, "simulation": sim,
            "joint": {"type": "continuous", "axis": [0, -1, 0], "origin": [0, 0, 0], "lower": None, "upper": None}}


def test_jointed_fie_joints_count_in_the_verdict_and_show_why_not_checked():
    report = _report([_row("a", VERIFIED)])
    report["objects"][0]["fie_joints"] = [_fie_row("knob0", VERIFIED), _fie_row("button0", {"not_checked": "travels 2.0 mm, below 10 mm"})]
    v = verdict(report)
    assert (v["status"], v["joints"], v["verified"], v["not_checked"]) == ("not checked", 3, 2, 1)
    page = report_html({**report, "verdict": v}, {})
    assert "button0" in page and "travels 2.0 mm, below 10 mm" in page
    only_fies = _report([])
    only_fies["objects"][0]["fie_joints"] = [_fie_row("knob0", FLAGGED)]
    assert verdict(only_fies)["status"] == "flagged"  # an object with only a knob is not 'empty'
