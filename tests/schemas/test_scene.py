"""The scene format: the reference files load unchanged; every bad input is one clear line, exit 2."""
from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from schemas.scene import SceneError, builtin_scene_names, load_scene, resize_overrides, resolve_scene, validate_scene

REFERENCE_NAMES = ["pinned2", "pinned4", "plane", "selfCollision", "sphere"]


def test_builtin_scenes_are_the_reference_files_byte_for_byte(reference_data, repo):
    """Against the SHA-256 of the reference's own files, committed in tests/reference (see its README); clothsim's
    own demos stand beside them."""
    import hashlib
    assert builtin_scene_names() == sorted(REFERENCE_NAMES + ["table", "flag", "rollingSphere", "tablecloth"])
    expected = dict(line.split()[::-1] for line in (reference_data / "scenes.sha256").read_text().splitlines())
    assert sorted(expected) == [f"{name}.json" for name in sorted(REFERENCE_NAMES)]
    for name in REFERENCE_NAMES:
        digest = hashlib.sha256((repo / "scenes" / f"{name}.json").read_bytes()).hexdigest()
        assert digest == expected[f"{name}.json"], name


@pytest.mark.parametrize("name", REFERENCE_NAMES)
def test_reference_scenes_load_with_defaults_filled(name):
    scene, path = load_scene(name)
    assert path.name == f"{name}.json"
    sim = scene["simulation"]
    assert (sim["frames_per_sec"], sim["simulation_steps"], sim["gravity"]) == (90, 30, [0, -9.8, 0])
    assert sim["self_collision"] == "reference" and isinstance(sim["seed"], int)
    assert isinstance(scene["sphere"], list) and isinstance(scene["plane"], list)


def test_overrides_reach_any_key_and_parse_json_values():
    scene, _ = load_scene("pinned2", ["cloth.ks=50000", "simulation.self_collision=false",
                                      "simulation.gravity=[0, -1, 0]"])
    assert scene["cloth"]["ks"] == 50000
    assert scene["simulation"]["self_collision"] is False
    assert scene["simulation"]["gravity"] == [0, -1, 0]


@pytest.mark.parametrize("overrides, blamed, field", [
    (["cloth.ks=-5"], "with cloth.ks=-5", "cloth.ks"),
    (["cloth.ks=NaN"], "with cloth.ks=NaN", "not a finite number"),
    (["cloth.num_width_points=10"], "with cloth.num_width_points=10", "cloth.pinned[1]"),  # shrinks the grid
    (["cloth.ks=1", "simulation.frames_per_sec=0"], "with simulation.frames_per_sec=0", "frames_per_sec"),
])
def test_a_bad_override_is_named_rather_than_the_file(overrides, blamed, field, repo):
    with pytest.raises(SceneError) as caught:
        load_scene("pinned2", overrides)
    message = str(caught.value)
    assert message.startswith(str(repo / "scenes" / "pinned2.json")) and blamed in message and field in message
    assert message.count("with ") == 1  # the one override to blame, not every override given


def test_a_bad_file_value_is_not_blamed_on_an_override(tmp_path):
    raw = _reference_raw()
    raw["cloth"]["density"] = -1
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(SceneError, match=r"^.*bad\.json: cloth\.density: -1 is less than"):
        load_scene(path, ["cloth.ks=500"])


def test_plane_normal_is_normalised_and_a_single_object_becomes_a_list(make_scene):
    scene = make_scene(plane={"point": [0, 0, 0], "normal": [0, 3, 4], "friction": 0.5})
    assert scene["plane"] == [{"point": [0, 0, 0], "normal": [0, 0.6, 0.8], "friction": 0.5}]


def test_a_list_of_objects_is_kept(make_scene):
    several = make_scene(sphere=[{"origin": [0, 0, 0], "radius": 1, "friction": 0},
                                 {"origin": [1, 0, 0], "radius": 2, "friction": 1}])
    assert len(several["sphere"]) == 2


def _reference_raw():
    return json.loads(resolve_scene("sphere").read_text())


def _bad(mutate):
    raw = _reference_raw()
    mutate(raw)
    return raw


BAD_SCENES = {
    "unknown top-level key": (lambda r: r.update(wind=[1, 0, 0]), "(top level)"),
    "unknown cloth key": (lambda r: r["cloth"].update(stiffness=1), "cloth"),
    "missing key": (lambda r: r["cloth"].pop("ks"), "cloth"),
    "wrong type": (lambda r: r["cloth"].update(ks="stiff"), "cloth.ks"),
    "boolean as number": (lambda r: r["cloth"].update(width=True), "cloth.width"),
    "too few points": (lambda r: r["cloth"].update(num_width_points=1), "cloth.num_width_points"),
    "non-integer points": (lambda r: r["cloth"].update(num_height_points=2.5), "cloth.num_height_points"),
    "zero width": (lambda r: r["cloth"].update(width=0), "cloth.width"),
    "negative height": (lambda r: r["cloth"].update(height=-1), "cloth.height"),
    "zero density": (lambda r: r["cloth"].update(density=0), "cloth.density"),
    "zero thickness": (lambda r: r["cloth"].update(thickness=0), "cloth.thickness"),
    "negative ks": (lambda r: r["cloth"].update(ks=-5), "cloth.ks"),
    "damping 100": (lambda r: r["cloth"].update(damping=100), "cloth.damping"),
    "negative damping": (lambda r: r["cloth"].update(damping=-1), "cloth.damping"),
    "bad orientation": (lambda r: r["cloth"].update(orientation=2), "cloth.orientation"),
    "pinned off grid": (lambda r: r["cloth"].update(pinned=[[0, 0], [50, 3]]), "cloth.pinned[1]"),
    "pinned not a pair": (lambda r: r["cloth"].update(pinned=[[1, 2, 3]]), "cloth.pinned[0]"),
    "zero plane normal": (lambda r: r.update(plane={"point": [0, 0, 0], "normal": [0, 0, 0], "friction": 0}),
                          "plane[0].normal"),
    "non-positive radius": (lambda r: r["sphere"].update(radius=0), "sphere"),
    "friction above 1": (lambda r: r["sphere"].update(friction=1.5), "sphere"),
    "friction below 0": (lambda r: r.update(plane={"point": [0, 0, 0], "normal": [0, 1, 0], "friction": -0.1}),
                         "plane"),
    "short vector": (lambda r: r["sphere"].update(origin=[0, 1]), "sphere"),
    "unknown simulation key": (lambda r: r.update(simulation={"substeps": 3}), "simulation"),
    "bad self-collision mode": (lambda r: r.update(simulation={"self_collision": "maybe"}),
                                "simulation.self_collision"),
    "zero substeps": (lambda r: r.update(simulation={"simulation_steps": 0}), "simulation.simulation_steps"),
    "not an object": (lambda r: r.update(cloth=[1, 2]), "cloth"),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENES))
def test_bad_scene_is_one_line_naming_the_file_and_key(case, tmp_path):
    mutate, key = BAD_SCENES[case]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(_bad(mutate)))
    with pytest.raises(SceneError) as info:
        load_scene(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ")
    assert key in message, message


@pytest.mark.parametrize("good, bad, key", [('"ks": 5000.0', '"ks": NaN', "cloth.ks"),
                                            ('"density": 150.0', '"density": Infinity', "cloth.density")])
def test_non_finite_numbers_are_rejected(tmp_path, good, bad, key):
    path = tmp_path / "nan.json"
    path.write_text(json.dumps(_reference_raw()).replace(good, bad))
    with pytest.raises(SceneError, match=key):
        load_scene(path)


@pytest.mark.parametrize("text, expected", [
    ("", "not valid JSON"), ("{", "not valid JSON"), ("[]", "(top level)"), ("{}", "(top level)"),
    ("null", "(top level)"), ("\x00\xff", "cannot read: UnicodeDecodeError"),
])
def test_malformed_files(tmp_path, text, expected):
    path = tmp_path / "broken.json"
    path.write_text(text, errors="surrogateescape") if "\xff" not in text else path.write_bytes(b"\x00\xff")
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert str(info.value).startswith(f"{path}: {expected}"), info.value


def test_a_missing_scene_file():
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene("/nonexistent/scene.json")


def test_an_unknown_builtin_name():
    with pytest.raises(SceneError, match="not a built-in scene"):
        load_scene("pinned3")


def test_cli_reports_bad_scene_without_traceback_and_exit_2(tmp_path, run_cli):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(_bad(lambda r: r["cloth"].update(ks=-1))))
    out = tmp_path / "never.mcap"
    result = run_cli("simulate", str(path), "--out", str(out), "--frames", "2")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "cloth.ks" in lines[0]
    assert not out.exists()


def test_cli_bad_override_names_the_key(tmp_path, run_cli):
    result = run_cli("simulate", "pinned2", "--set", "cloth.num_width_points=1", "--out", str(tmp_path / "x.mcap"))
    assert result.returncode == 2 and "cloth.num_width_points" in result.stderr
    assert "Traceback" not in result.stderr


def test_cli_override_without_equals_shows_the_form(tmp_path, run_cli):
    result = run_cli("simulate", "pinned2", "--set", "nonsense", "--out", str(tmp_path / "x.mcap"))
    assert result.returncode == 2 and "KEY.PATH=VALUE" in result.stderr
    assert "Traceback" not in result.stderr


def _resized(name, *size):
    return load_scene(name, resize_overrides(name, *size))[0]["cloth"]


def test_resize_keeps_pinned2s_pins_on_the_top_corners():
    cloth = _resized("pinned2", 16)
    assert (cloth["num_width_points"], cloth["num_height_points"]) == (16, 16)
    assert cloth["pinned"] == [[0, 0], [15, 0]]


def test_resize_keeps_pinned4s_corners_corners():
    assert _resized("pinned4", 10)["pinned"] == [[0, 0], [0, 9], [9, 0], [9, 9]]


def test_resize_to_a_non_square_grid():
    cloth = _resized("pinned4", 10, 6)
    assert (cloth["num_width_points"], cloth["num_height_points"]) == (10, 6)
    assert cloth["pinned"] == [[0, 0], [0, 5], [9, 0], [9, 5]]


def test_resize_gives_set_overrides():
    assert resize_overrides("pinned2", 16) == ["cloth.num_width_points=16", "cloth.num_height_points=16",
                                               "cloth.pinned=[[0, 0], [15, 0]]"]


def test_validate_scene_rejects_non_objects():
    with pytest.raises(SceneError):
        validate_scene([1, 2, 3])


_json = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=True) | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=20)
_keys = st.sampled_from(["cloth", "sphere", "plane", "simulation", "width", "ks", "pinned", "origin", "normal",
                         "num_width_points", "friction", "radius", "self_collision"])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(_keys, _json, max_size=4), st.data())
def test_fuzzed_scenes_load_or_fail_cleanly(top, data):
    """Any JSON document, or the reference scene with any one value replaced, is a scene or a SceneError."""
    raw = _reference_raw()
    section = data.draw(st.sampled_from(["cloth", "sphere"]))
    key = data.draw(st.sampled_from(sorted(raw[section])))
    raw[section][key] = data.draw(_json)
    for candidate in (top, raw):
        try:
            scene = validate_scene(candidate, "fuzz.json")
        except SceneError as exc:
            assert str(exc).startswith("fuzz.json: ") and "\n" not in str(exc)
        else:
            assert scene["cloth"]["num_width_points"] >= 2
