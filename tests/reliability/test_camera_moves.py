"""Reliability of keyframed camera moves, the arcball pivot and re-timing: every bad string or moves file is
answered in one line naming the part that is wrong (exit 2 from the CLI), and nothing is written.

gsdit 0.1 had none of these (``move:``, ``@PIVOT``, ``|freeze``/``|slow``/``|reverse``, ``gsdit-moves``
JSON): each case is marked "(defect before)".
"""

import json

import pytest
from harness import assert_refused

from gsdit.camera import default_K, make_trajectory
from gsdit.errors import InputError

K = default_K(64, 48)


def _preview(tmp_path, capsys, spec, *needles):
    argv = ["trajectory", "preview", spec, "--frames", "9", "--out", tmp_path / "p.png"]
    return assert_refused(argv, tmp_path, capsys, *needles)


def _one_line(spec, *needles, subject_depth=2.0, frames=9):
    with pytest.raises(InputError) as e:
        make_trajectory(spec, frames, K, 64, 48, subject_depth=subject_depth)
    msg = str(e.value)
    assert "\n" not in msg, msg
    for n in needles:
        assert n in msg, msg
    return msg


def _moves(tmp_path, **doc):
    base = {"format": "gsdit-moves", "version": 1, "keyframes": [{"frame": 0, "moves": ["pan-left:10"]}]}
    base.update(doc)
    path = tmp_path / "moves.json"
    path.write_text(json.dumps(base))
    return path


# -- move strings -----------------------------------------------------------------------------------------


def test_moves_unknown_name(tmp_path, capsys):
    """move:pan-lft:20, a misspelt move (defect before)."""
    _preview(tmp_path, capsys, "move:pan-lft:20", "unknown move 'pan-lft'", "pan-left")


def test_moves_missing_amount(tmp_path, capsys):
    """move:dolly-in without its distance (defect before)."""
    _preview(tmp_path, capsys, "move:dolly-in", "move 'dolly-in' needs an amount", "dolly-in:0.2")


def test_moves_amount_not_a_number(tmp_path, capsys):
    """move:tilt-up:ten (defect before)."""
    _preview(tmp_path, capsys, "move:tilt-up:ten", "'tilt-up:ten': amount must be a number")


def test_moves_amount_nan():
    """move:pan-left:nan (defect before)."""
    _one_line("move:pan-left:nan", "amount must be a finite number")


def test_moves_zoom_not_positive():
    """move:zoom:0 (defect before)."""
    _one_line("move:zoom:0", "zoom factor must be positive")


def test_moves_static_with_amount():
    """move:static:3 (defect before)."""
    _one_line("move:static:3", "'static' takes no amount")


def test_moves_keys_not_increasing(tmp_path, capsys):
    """move:5=pan-left:20,0=static, keys out of order (defect before)."""
    _preview(tmp_path, capsys, "move:5=pan-left:20,0=static", "key frames must increase strictly")


def test_moves_key_past_the_end(tmp_path, capsys):
    """move:0=static,60=pan-left:20 on 9 frames (defect before)."""
    spec = "move:0=static,60=pan-left:20"
    _preview(tmp_path, capsys, spec, "key frame 60 lies outside the 9 output frames")


def test_moves_key_not_an_index():
    """move:0=static,x=pan-left:20 (defect before)."""
    _one_line("move:0=static,x=pan-left:20", "key frame must be an index, 'end' or 'P%', got 'x'")


def test_moves_item_without_frame():
    """move:0=static,pan-left:20, a keyframe list item without FRAME= (defect before)."""
    _one_line("move:0=static,pan-left:20", "'pan-left:20' is not FRAME=MOVES")


def test_moves_percent_out_of_range():
    """move:0=static,150%=pan-left:20 (defect before)."""
    _one_line("move:0=static,150%=pan-left:20", "150% must lie between 0% and 100%")


def test_moves_empty_body():
    """move: with nothing after it (defect before)."""
    _one_line("move:", "expected MOVES or FRAME=MOVES")


def test_moves_translation_needs_subject_depth():
    """move:dolly-in:0.3 without a subject depth (a clip without depth) (defect before)."""
    _one_line("move:dolly-in:0.3", "subject-distance units", "subject depth", subject_depth=None)


# -- pivot -----------------------------------------------------------------------------------------------


def test_pivot_subject_without_depth():
    """arcball:left@subject for a clip without depth (defect before)."""
    _one_line("arcball:left@subject", "@subject needs the subject depth", subject_depth=None)


def test_pivot_negative(tmp_path, capsys):
    """arcball:left@-3 (defect before)."""
    _preview(tmp_path, capsys, "arcball:left@-3", "the pivot depth must be positive")


def test_pivot_not_a_number(tmp_path, capsys):
    """arcball:left@far (defect before)."""
    _preview(tmp_path, capsys, "arcball:left@far", "pivot depth @PIVOT", "got 'far'")


def test_pivot_on_a_preset_without_one():
    """zoom:2@3 (defect before)."""
    _one_line("zoom:2@3", "only arcball, orbit and move take @PIVOT")


def test_pivot_all_unexpanded():
    """arcball:all passed to make_trajectory directly, not through expand_spec (defect before)."""
    _one_line("arcball:all", "'arcball:all' stands for 8 cameras", "expand_spec")


# -- re-timing -------------------------------------------------------------------------------------------


def test_retime_freeze_outside_the_clip(tmp_path, capsys):
    """arcball:left|freeze:60 on a 9-frame clip (defect before)."""
    _preview(tmp_path, capsys, "arcball:left|freeze:60", "T must lie within the clip [0, 8]")


def test_retime_slow_zero(tmp_path, capsys):
    """static|slow:0 (defect before)."""
    _preview(tmp_path, capsys, "static|slow:0", "FACTOR must be positive")


def test_retime_unknown(tmp_path, capsys):
    """static|rewind (defect before)."""
    _preview(tmp_path, capsys, "static|rewind", "unknown re-timing 'rewind'", "freeze:T")


def test_retime_freeze_without_time():
    """static|freeze (defect before)."""
    _one_line("static|freeze", "unknown re-timing 'freeze'")


def test_retime_no_camera():
    """|slow:2 (defect before)."""
    _one_line("|slow:2", "no camera before '|'")


# -- gsdit-moves JSON ------------------------------------------------------------------------------------


def test_movesjson_unknown_move(tmp_path):
    """A moves file with a misspelt move: file and key named (defect before)."""
    path = _moves(tmp_path, keyframes=[{"frame": 0, "moves": ["dolly-inn:0.2"]}])
    _one_line(str(path), str(path), "keyframes[0].moves[0]", "unknown move 'dolly-inn'")


def test_movesjson_missing_keyframes(tmp_path):
    """A moves file without keyframes (defect before)."""
    path = tmp_path / "m.json"
    path.write_text(json.dumps({"format": "gsdit-moves", "version": 1}))
    _one_line(str(path), str(path), "'keyframes' must be a non-empty list")


def test_movesjson_bad_version(tmp_path):
    """A moves file of version 2 (defect before)."""
    _one_line(str(_moves(tmp_path, version=2)), "unsupported version 2")


def test_movesjson_unknown_key(tmp_path):
    """A moves file with a misspelt top-level key (defect before)."""
    _one_line(str(_moves(tmp_path, interpolaton="linear")), "unknown key 'interpolaton'")


def test_movesjson_bad_interpolation(tmp_path):
    """A moves file asking for cubic interpolation (defect before)."""
    _one_line(str(_moves(tmp_path, interpolation="cubic")), "interpolation 'cubic' is not one of spline")


def test_movesjson_nan_amount(tmp_path):
    """A moves file with "amount": NaN (defect before)."""
    path = tmp_path / "m.json"
    path.write_text(
        '{"format": "gsdit-moves", "version": 1, "keyframes": '
        '[{"frame": 0, "moves": [{"move": "pan-left", "amount": NaN}]}]}'
    )
    _one_line(str(path), "keyframes[0].moves[0]", "amount must be a finite number")


def test_movesjson_bad_frame(tmp_path):
    """A moves file with "frame": 2.5 (defect before)."""
    path = _moves(tmp_path, keyframes=[{"frame": 2.5, "moves": []}])
    _one_line(str(path), "keyframes[0].frame", "key frame must be an integer")


def test_movesjson_bad_pivot(tmp_path):
    """A moves file with "pivot": -1 (defect before)."""
    _one_line(str(_moves(tmp_path, pivot=-1)), 'pivot must be "subject" or a positive depth')


def test_movesjson_bad_retime(tmp_path):
    """A moves file with "retime": "freeze:99" on a 9-frame clip (defect before)."""
    _one_line(str(_moves(tmp_path, retime="freeze:99")), "retime:", "T must lie within the clip")


def test_movesjson_keyframe_not_an_object(tmp_path):
    """A moves file whose keyframe is a bare string (defect before)."""
    path = _moves(tmp_path, keyframes=["0=static"])
    _one_line(str(path), "keyframes[0] must be an object with 'frame' and 'moves'")
