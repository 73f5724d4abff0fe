"""`clothsim render`: outputs where promised, the log's arrays reach the renderer, bad input is one line."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.cli.main import build_parser
from pipeline.errors import UserError
from schemas.log import open_log

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
PINNED2, SPHERE = GOLDEN / "pinned2.mcap", GOLDEN / "sphere.mcap"


@pytest.fixture(scope="module", autouse=True)
def needs_egl():
    from render.context import RenderContextError, create_context
    try:
        create_context().release()
    except RenderContextError as exc:
        pytest.skip(f"no EGL OpenGL here: {exc}")


def clothsim_render(*argv) -> int:
    """The sub-command as the CLI parses it, run in this process."""
    args = build_parser(["render"]).parse_args(["render", *map(str, argv)])
    return args.func(args)


def png(path: Path) -> np.ndarray:
    from PIL import Image
    return np.asarray(Image.open(path).convert("RGB"))


@pytest.mark.gl
def test_default_output_is_numbered_pngs_under_out_renders(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert clothsim_render(PINNED2.resolve(), "--frames", "0:6:2", "--size", "64x48", "--quiet") == 0
    folder = tmp_path / "out" / "renders" / "pinned2" / "phong"
    assert sorted(p.name for p in folder.iterdir()) == ["frame_00000.png", "frame_00002.png", "frame_00004.png"]
    assert png(folder / "frame_00002.png").shape == (48, 64, 3)
    out = capsys.readouterr().out.strip()
    assert len(out.splitlines()) == 1 and "out/renders/pinned2/phong" in out and "3 frames" in out


@pytest.mark.gl
def test_the_log_frame_reaches_the_renderer_unchanged(tmp_path):
    from render.camera import reference_camera
    from render.renderer import Renderer
    assert clothsim_render(SPHERE, "--shader", "normal", "--frames", "60", "--size", "96x72", "--out", tmp_path,
                           "--quiet") == 0
    log = open_log(SPHERE)
    frame = log.frame(60)
    renderer = Renderer(96, 72, msaa=4)
    renderer.set_cloth(log.topology.num_width_points, log.topology.num_height_points, log.topology.triangles,
                       log.topology.uvs)
    renderer.set_objects([(s["origin"], s["radius"]) for s in log.scene["sphere"]], [])
    direct = renderer.render(frame.positions, frame.normals, "normal", reference_camera(frame.positions, 1.0))
    assert np.array_equal(png(tmp_path / "frame_00060.png"), direct)


@pytest.mark.gl
def test_all_shaders_sheet_and_videos(tmp_path, capsys):
    from PIL import Image
    assert clothsim_render(SPHERE, "--shader", "all", "--frames", "0:75:37", "--size", "80x60", "--out",
                           tmp_path / "r", "--sheet", "--video", tmp_path / "v.gif", "--quiet") == 0
    from render.renderer import SHADERS
    for shader in SHADERS:
        assert len(list((tmp_path / "r" / shader).glob("frame_*.png"))) == 3
        with Image.open(tmp_path / f"v_{shader}.gif") as gif:
            assert gif.n_frames == 3 and gif.size == (80, 60)
    sheet = png(tmp_path / "r" / "sheet.png")
    assert sheet.shape[1] > 8 * 80 and sheet.shape[0] > 3 * 60  # eight columns of shaders, three rows of frames
    assert clothsim_render(SPHERE, "--frames", "0:4", "--size", "64x48", "--no-png", "--video", tmp_path / "v.mp4",
                           "--quiet") == 0
    import imageio.v2 as imageio
    with imageio.get_reader(tmp_path / "v.mp4") as reader:
        assert sum(1 for _ in reader) == 4


@pytest.mark.gl
def test_uniform_overrides_reach_the_shader(tmp_path):
    common = ["--frames", "74", "--size", "64x48", "--quiet", "--phong-part", "diffuse"]
    clothsim_render(SPHERE, *common, "--out", tmp_path / "a")
    clothsim_render(SPHERE, *common, "--out", tmp_path / "b", "--uniform", "u_light_intensity=0,0,0")
    assert png(tmp_path / "a" / "frame_00074.png").max() > 120
    assert png(tmp_path / "b" / "frame_00074.png").max() <= 64  # no light: only the background is left


@pytest.mark.gl
def test_wireframe_shows_only_the_springs_asked_for(tmp_path):
    common = ["--shader", "wireframe", "--frames", "0", "--size", "120x90", "--view", "top", "--msaa", "0", "--quiet"]
    clothsim_render(PINNED2, *common, "--out", tmp_path / "all")
    clothsim_render(PINNED2, *common, "--out", tmp_path / "bend", "--springs", "bending")
    everything, bending = png(tmp_path / "all" / "frame_00000.png"), png(tmp_path / "bend" / "frame_00000.png")
    background = np.array([64, 64, 64])
    drawn_all = np.any(everything != background, -1).sum()
    drawn_bending = np.any(bending != background, -1).sum()
    assert 0 < drawn_bending < drawn_all
    assert np.all(np.abs(bending[np.any(bending != background, -1)].astype(int) - [255, 115, 64]).max(-1) <= 1)


@pytest.mark.parametrize("argv, message", [
    (["--shader", "toon"], "--shader: unknown shader 'toon'"),
    (["--size", "64by48"], "--size"),
    (["--size", "0x48"], "--size"),
    (["--frames", "0:100"], "frames 0..74"),
    (["--frames", "75"], "frame 75 is outside"),
    (["--frames", "0:10:0"], "step"),
    (["--view", "diagonal"], "--view"),
    (["--springs", "diagonal"], "--springs"),
    (["--phong-part", "rim"], "--phong-part"),
    (["--light-pos", "1,2"], "--light-pos"),
    (["--uniform", "u_nothing=1"], "u_nothing"),
    (["--uniform", "u_light_pos=1,2"], "takes 3 numbers"),
    (["--uniform", "shininess=3"], "NAME=VALUE"),
    (["--texture", "/no/such.png"], "/no/such.png"),
    (["--video", "out.avi"], "out.avi"),
])
def test_bad_input_is_one_line_naming_the_option(tmp_path, argv, message):
    with pytest.raises(UserError) as info:
        clothsim_render(PINNED2, "--size", "32x24", "--out", tmp_path, "--quiet", *argv)
    assert message in str(info.value) and "\n" not in str(info.value) and info.value.code == 2


@pytest.mark.parametrize("content", [b"", b"not a log at all", b"\x89MCAP0\r\n" + b"\0" * 40])
def test_unreadable_log_is_a_user_error(tmp_path, content):
    log = tmp_path / "broken.mcap"
    log.write_bytes(content)
    with pytest.raises(UserError) as info:
        clothsim_render(log, "--out", tmp_path, "--quiet")
    assert "broken.mcap" in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(UserError, match="no such log"):
        clothsim_render(tmp_path / "missing.mcap", "--quiet")


@pytest.mark.gl
def test_unreadable_later_frames_render_what_is_readable_and_warn(tmp_path, capsys, rechunked_copy):
    log_path = rechunked_copy(SPHERE, tmp_path / "damaged.mcap")
    chunks = open_log(log_path)._chunks
    assert len(chunks) > 3
    data = bytearray(log_path.read_bytes())
    middle = (chunks[-2].offset + chunks[-1].offset) // 2  # inside the second-to-last chunk
    data[middle:middle + 64] = b"\xff" * 64
    log_path.write_bytes(bytes(data))
    assert clothsim_render(log_path, "--size", "32x24", "--out", tmp_path / "r", "--quiet") == 0
    rendered = len(list((tmp_path / "r").glob("frame_*.png")))
    assert 0 < rendered < 75
    err = capsys.readouterr().err
    assert "warning" in err and "unreadable" in err and f"rendered the {rendered} readable frames" in err


@pytest.mark.gl
def test_a_truncated_log_renders_its_recovered_frames_with_the_readers_warning(tmp_path, capsys, rechunked_copy):
    log_path = rechunked_copy(SPHERE, tmp_path / "cut.mcap")
    log_path.write_bytes(log_path.read_bytes()[: int(log_path.stat().st_size * 0.6)])
    recovered = open_log(log_path).frame_count
    assert 0 < recovered < 75
    assert clothsim_render(log_path, "--size", "32x24", "--out", tmp_path / "r", "--quiet") == 0
    assert len(list((tmp_path / "r").glob("frame_*.png"))) == recovered
    assert "warning" in capsys.readouterr().err


@pytest.mark.gl
def test_more_samples_than_opengl_offers_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="msaa"):
        clothsim_render(PINNED2, "--msaa", "512", "--size", "32x24", "--out", tmp_path, "--quiet")


@pytest.mark.gl
def test_fit_frames_the_whole_motion(tmp_path):
    # the reference camera, aimed at the flat start, loses the draped cloth's lower edge; --fit keeps it
    clothsim_render(SPHERE, "--shader", "normal", "--frames", "0:75:74", "--size", "96x72", "--fit",
                    "--out", tmp_path, "--quiet")
    for name in ("frame_00000.png", "frame_00074.png"):
        image = png(tmp_path / name)
        drawn = np.any(image != [64, 64, 64], -1)
        assert drawn.sum() > 50
        assert not (drawn[0].any() or drawn[-1].any() or drawn[:, 0].any() or drawn[:, -1].any()), name


def test_no_egl_is_one_line_naming_the_packages(tmp_path, monkeypatch):
    import moderngl

    def no_egl(**_):
        raise Exception("libEGL.so.1: cannot open shared object file")
    monkeypatch.setattr(moderngl, "create_context", no_egl)
    with pytest.raises(UserError) as info:
        clothsim_render(PINNED2, "--frames", "0", "--size", "32x24", "--out", tmp_path, "--quiet")
    assert "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri" in str(info.value) and info.value.code == 1


@pytest.mark.gl
def test_bump_at_the_default_scalings_shows_the_height_map_and_flat_regions_stay_phong(tmp_path):
    """The draped sphere cloth (frame 74) under a height map that is flat where u < 0.5 and bricks beyond.
    Threshold: the golden images call two pictures the same when no more than 0.5 % of pixels differ by over 8
    levels; in the brick region bump must differ from phong by over 8 levels on at least 20 % of the pixels and
    by over 4 levels on average. Measured: 30 % and 16.8 at the defaults (100, 0.03); 8.3 % and 2.1 at the
    reference's 2 and 0.1, where the bump and phong panels of a sheet looked the same (with cobblestone, 1.6 % and
    1.4 against 58 % and 17.6). Where the height map is flat the normal is not tilted: bump is phong to within a
    level on all but 1 % of those pixels (measured: every one)."""
    from PIL import Image

    from render.textures import brick_height
    side = 256
    u = np.arange(side) / (side - 1)
    heights = np.where(u < 0.5, 0.5, brick_height(side)) * 255
    Image.fromarray(heights.astype(np.uint8)).save(tmp_path / "height.png")
    regions = np.tile(np.where(u < 0.45, 0, np.where(u > 0.55, 255, 128)), (side, 1)).astype(np.uint8)
    Image.fromarray(regions).convert("RGB").save(tmp_path / "regions.png")
    assert clothsim_render(SPHERE, "--shader", "phong,bump,texture", "--frames", "74", "--size", "320x240", "--fit",
                           "--texture", tmp_path / "regions.png", "--height-map", tmp_path / "height.png",
                           "--out", tmp_path / "r", "--quiet") == 0
    phong, bump, where = (png(tmp_path / "r" / s / "frame_00074.png").astype(int) for s in ("phong", "bump", "texture"))
    gap = np.abs(bump - phong).max(axis=-1)
    bricks, flat = np.all(where >= 250, axis=-1), np.all(where <= 5, axis=-1)
    assert bricks.sum() > 1000 and flat.sum() > 1000  # both regions are well in view
    assert np.mean(gap[bricks] > 8) > 0.20 and gap[bricks].mean() > 4, (np.mean(gap[bricks] > 8), gap[bricks].mean())
    assert np.mean(gap[flat] <= 1) > 0.99, np.mean(gap[flat] <= 1)
