"""The moving scene's keys (issue 23): motion, cloth.pin_motion, simulation.wind, and their one-line errors."""
from __future__ import annotations

import json

import pytest

from schemas.scene import SceneError, load_scene, validate_scene

CLOTH = {"width": 1.0, "height": 1.0, "num_width_points": 8, "num_height_points": 8, "thickness": 0.0095,
         "orientation": 0, "enable_structural": True, "enable_shearing": True, "enable_bending": True,
         "damping": 0.2, "density": 150.0, "ks": 5000.0, "pinned": [[0, 0], [7, 0]]}
PATH = {"keyframes": [{"t": 0.0}, {"t": 1.0, "offset": [0.5, 0, 0], "rotation": [0, 90, 0]}],
        "pivot": [0.5, 0.5, 0.5], "repeat": False}


def _scene(**extra):
    return {"cloth": dict(CLOTH), "sphere": [{"origin": [0.5, 0.2, 0.5], "radius": 0.2, "friction": 0.3}], **extra}


def _error(raw) -> str:
    with pytest.raises(SceneError) as info:
        validate_scene(raw, "scene.json")
    message = str(info.value)
    assert "\n" not in message and message.startswith("scene.json: ")
    return message


def test_the_issue_keys_load():
    raw = _scene(simulation={"wind": {"velocity": [1, 0, 0], "drag": 0.5,
                                      "gust": {"amplitude": 0.3, "period": 2.0, "seed": 7}}})
    raw["sphere"][0]["motion"] = PATH
    raw["cloth"]["pin_motion"] = [{"pins": [[0, 0]], "keyframes": PATH["keyframes"]}, {"pins": [[7, 0]],
                                                                                        "keyframes": [{"t": 0}]}]
    scene = validate_scene(raw, "scene.json")
    assert scene["sphere"][0]["motion"] == PATH and scene["simulation"]["wind"]["drag"] == 0.5


def test_a_scene_without_wind_is_normalised_as_before():
    assert "wind" not in validate_scene(_scene(), "scene.json")["simulation"]


def test_wind_speed_scales_the_velocitys_direction():
    scene = validate_scene(_scene(simulation={"wind": {"velocity": [3, 0, 4], "speed": 10, "drag": 1}}), "s")
    assert scene["simulation"]["wind"]["velocity"] == pytest.approx([6, 0, 8])


def test_keyframes_that_go_back_in_time():
    raw = _scene()
    raw["sphere"][0]["motion"] = {"keyframes": [{"t": 0.0}, {"t": 1.0}, {"t": 0.5}]}
    assert _error(raw) == ("scene.json: sphere[0].motion.keyframes[2].t: 0.5 goes back in time "
                           "(keyframes[1].t is 1.0)")
    raw = _scene()
    raw["cloth"]["pin_motion"] = [{"keyframes": [{"t": 2.0}, {"t": 1.0}]}]
    assert "cloth.pin_motion[0].keyframes[1].t: 1.0 goes back in time" in _error(raw)


def test_a_non_finite_offset_is_named_by_its_key_path():
    raw = _scene(plane=[{"point": [0, 0, 0], "normal": [0, 1, 0], "friction": 0.5,
                         "motion": {"keyframes": [{"t": 0.0, "offset": [0, float("inf"), 0]}]}}])
    assert _error(raw) == "scene.json: plane[0].motion.keyframes[0].offset[1]: inf is not a finite number"


def test_an_unknown_pin():
    raw = _scene()
    raw["cloth"]["pin_motion"] = [{"pins": [[0, 0], [3, 3]], "keyframes": [{"t": 0}]}]
    assert _error(raw) == "scene.json: cloth.pin_motion[0].pins[1]: [3, 3] is not a pinned mass (not in cloth.pinned)"
    raw["cloth"]["pin_motion"] = [{"pins": [[0, 0]], "keyframes": [{"t": 0}]}, {"keyframes": [{"t": 0}]}]
    assert "already moves with cloth.pin_motion[0]" in _error(raw)


def test_wind_needs_its_drag_and_a_known_key():
    assert "'drag' is a required property" in _error(_scene(simulation={"wind": {"velocity": [1, 0, 0]}}))
    assert "simulation.wind" in _error(_scene(simulation={"wind": {"velocity": [1, 0, 0], "drag": 1, "gusts": {}}}))


@pytest.mark.parametrize("case", ["back", "nan", "pin"])
def test_cli_says_one_line_and_exits_2(case, tmp_path, run_cli):
    raw = _scene()
    if case == "back":
        raw["sphere"][0]["motion"] = {"keyframes": [{"t": 1.0}, {"t": 0.0}]}
    elif case == "pin":
        raw["cloth"]["pin_motion"] = [{"pins": [[1, 1]], "keyframes": [{"t": 0}]}]
    path = tmp_path / "moving.json"
    text = json.dumps(raw)
    if case == "nan":
        raw["sphere"][0]["motion"] = {"keyframes": [{"t": 0.0, "offset": [0, 0, 12345.5]}]}
        text = json.dumps(raw).replace("12345.5", "NaN")
    path.write_text(text)
    out = tmp_path / "out.mcap"
    result = run_cli("simulate", str(path), "--out", str(out), "--frames", "2")
    assert result.returncode == 2 and not out.exists()
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
    assert str(path) in result.stderr and ("sphere" in result.stderr or "pin_motion" in result.stderr)


def test_sweepable_wind_speed_override():
    scene, _ = load_scene("pinned2", ['simulation.wind={"velocity": [0, 0, 1], "drag": 1}',
                                      "simulation.wind.speed=4"])
    assert scene["simulation"]["wind"]["velocity"] == pytest.approx([0, 0, 4])
