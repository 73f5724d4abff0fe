"""Stage 3 renderer: shading properties that cannot pass by accident, golden images, geometry and camera."""
from __future__ import annotations

import json

import numpy as np
import pytest

from render import geometry, textures
from render.camera import Camera, reference_camera
from tests import make_golden_images as scenes

BACKGROUND = np.array([64, 64, 64])  # ShadingSettings' default clear colour, 0.25 * 255 rounded


@pytest.fixture(scope="module")
def ctx():
    from render.context import RenderContextError, create_context
    try:
        context = create_context()
    except RenderContextError as exc:
        pytest.skip(f"no EGL OpenGL here: {exc}")
    yield context
    context.release()


def make_renderer(ctx, positions_normals, size=(160, 120), msaa=4, spheres=(), planes=()):
    from render.renderer import Renderer
    positions, normals = positions_normals
    n = int(round(np.sqrt(len(positions))))
    tris, uvs = scenes.grid_topology(n, n)
    renderer = Renderer(*size, msaa=msaa, ctx=ctx)
    renderer.set_cloth(n, n, tris, uvs)
    renderer.set_objects(spheres, planes)
    renderer.update_cloth(positions, normals)
    return renderer


def settings(**kw):
    from render.renderer import ShadingSettings
    return ShadingSettings(**kw)


def top_camera(positions):
    return reference_camera(positions, 1.0, view="top")


def non_background(image) -> np.ndarray:
    return np.any(image.astype(int) != BACKGROUND, axis=-1)


# --- shading properties -------------------------------------------------------------------------------------
@pytest.mark.gl
def test_flat_cloth_normal_shader_is_half_one_half_at_the_centre(ctx):
    cloth = scenes.flat_cloth()
    image = make_renderer(ctx, cloth).draw("normal", top_camera(cloth[0]))
    centre = image[60, 80].astype(int)
    assert np.abs(centre - [128, 255, 128]).max() <= 1, centre
    # and the cloth fills the middle of a top view, while the corners past its edge are not cloth-coloured
    assert np.all(np.abs(image[40:80, 50:110].astype(int) - [128, 255, 128]).max(axis=-1) <= 1)


@pytest.mark.gl
def test_diffuse_falls_off_with_the_square_of_the_light_distance(ctx):
    cloth = scenes.flat_cloth()
    renderer = make_renderer(ctx, cloth)
    camera = top_camera(cloth[0])
    centre = np.array(camera.target) * [1, 0, 1] + [0, 1, 0]  # the cloth point at the image centre
    values = {}
    for distance in (1.0, 2.0):
        light = tuple(centre + [0, distance, 0])
        image = renderer.draw("diffuse", camera, settings(light_pos=light, light_intensity=(0.5, 0.5, 0.5)))
        values[distance] = image[60, 80].astype(float)
    assert np.allclose(values[1.0], 0.5 * 255, atol=2)  # kd * I / r^2 * (n.l = 1)
    assert np.allclose(values[1.0] / values[2.0], 4.0, rtol=0.05)


@pytest.mark.gl
@pytest.mark.parametrize("light", [(0.3, 2.0, 0.7), (0.7, 1.6, 0.3)])
def test_specular_peaks_where_the_half_vector_meets_the_normal(ctx, light):
    cloth = scenes.flat_cloth(33, 33)
    renderer = make_renderer(ctx, cloth, size=(200, 200))
    camera = top_camera(cloth[0])
    dimmed = 0.8 * (light[1] - 1.0) ** 2  # ks I / r^2 stays below 1: a saturated plateau has no single peak
    dim = settings(phong_part="specular", light_pos=light, light_intensity=(dimmed,) * 3)
    image = renderer.draw("phong", camera, dim).astype(int)
    brightness = image.sum(axis=-1)
    row, col = np.unravel_index(np.argmax(brightness), brightness.shape)
    # the same formula on the CPU, on the plane y = 1 under every pixel centre: where does it peak?
    inverse = np.linalg.inv(camera.view_projection(1.0))
    ys, xs = np.mgrid[0:200, 0:200] + 0.5
    ndc = np.stack([xs / 100 - 1, 1 - ys / 100, np.ones_like(xs), np.ones_like(xs)], -1) @ inverse.T
    eye = camera.position()
    rays = ndc[..., :3] / ndc[..., 3:] - eye
    points = eye + rays * ((1.0 - eye[1]) / rays[..., 1])[..., None]
    to_light, to_eye = np.array(light) - points, eye - points
    half = to_light / np.linalg.norm(to_light, axis=-1, keepdims=True) + \
        to_eye / np.linalg.norm(to_eye, axis=-1, keepdims=True)
    n_dot_h = half[..., 1] / np.linalg.norm(half, axis=-1)
    predicted = n_dot_h ** 80 / (to_light ** 2).sum(-1)
    expected = np.unravel_index(np.argmax(predicted), predicted.shape)
    assert n_dot_h[expected] > 0.99  # the peak is where the half vector meets the normal
    assert np.hypot(row - expected[0], col - expected[1]) <= 3, ((row, col), expected)
    assert brightness[row, col] < 3 * 255 and np.percentile(brightness, 50) < brightness[row, col] / 4


@pytest.mark.gl
def test_phong_parts_add_up_to_the_whole(ctx):
    cloth = scenes.draped_cloth()
    renderer = make_renderer(ctx, cloth)
    camera = scenes.golden_camera()
    parts = {p: renderer.draw("phong", camera, settings(phong_part=p, background=(0, 0, 0))).astype(int)
             for p in ("all", "ambient", "diffuse", "specular")}
    unsaturated = parts["all"].max(axis=-1) < 250
    total = parts["ambient"] + parts["diffuse"] + parts["specular"]
    assert np.abs(total - parts["all"])[unsaturated].max() <= 3
    lit = parts["ambient"].sum(-1) > 0
    assert np.mean(np.all(parts["ambient"][lit] == 26, axis=-1)) > 0.9  # ka * Ia everywhere but the edges


@pytest.mark.gl
def test_displacement_changes_the_silhouette_where_bump_does_not(ctx):
    cloth = scenes.flat_cloth(33, 33)
    renderer = make_renderer(ctx, cloth, size=(200, 150))
    camera = reference_camera(cloth[0], 1.0)  # the reference's front view, just below the cloth
    look = settings(height_scaling=0.1, normal_scaling=2.0)
    phong, bump, displaced = (non_background(renderer.draw(s, camera, look)) for s in ("phong", "bump", "displacement"))
    assert phong.sum() > 500
    assert np.array_equal(bump, phong)
    assert np.count_nonzero(displaced != phong) > 0.05 * phong.sum()


@pytest.mark.gl
def test_bump_shading_follows_the_height_map(ctx):
    cloth = scenes.flat_cloth(33, 33)
    renderer = make_renderer(ctx, cloth, size=(200, 150))
    camera = top_camera(cloth[0])
    flat = renderer.draw("phong", camera).astype(int)
    renderer.set_textures(height=np.zeros((64, 64), np.float32))
    assert np.array_equal(renderer.draw("bump", camera), flat)  # a flat height map changes nothing
    renderer.set_textures(height=textures.brick_height(128))
    bumped = renderer.draw("bump", camera, settings(normal_scaling=100, height_scaling=0.03)).astype(int)
    assert np.count_nonzero(np.abs(bumped - flat).max(-1) > 10) > 0.02 * flat.shape[0] * flat.shape[1]


@pytest.mark.gl
@pytest.mark.parametrize("axis", ["u", "v"])
def test_bump_tilts_the_normal_down_the_height_map_slope(ctx, axis):
    # heights rising along u (+x on this cloth) or v (+z) tilt the normal towards -x or -z
    cloth = scenes.flat_cloth(17, 17)
    renderer = make_renderer(ctx, cloth, msaa=0)
    camera = top_camera(cloth[0])
    ramp = np.linspace(0, 1, 64, dtype=np.float32)
    renderer.set_textures(height=np.tile(ramp, (64, 1)) if axis == "u" else np.tile(ramp[:, None], (1, 64)))
    downhill = np.array([-1.0, 0, 0]) if axis == "u" else np.array([0, 0, -1.0])
    centre = np.array([0.5, 1.0, 0.5])
    brightness = {}
    for side in (1, -1):
        light = tuple(centre + [0, 1, 0] + side * downhill)
        look = settings(phong_part="diffuse", light_pos=light, normal_scaling=600, height_scaling=0.1)
        brightness[side] = renderer.draw("bump", camera, look)[60, 80].astype(int).sum()
        assert renderer.draw("phong", camera, look)[60, 80].sum() > 0
    assert brightness[1] > brightness[-1] * 1.3, brightness


@pytest.mark.gl
def test_turning_the_cube_map_changes_mirror_and_nothing_else(ctx):
    # no plane: a level floor mirrors the zenith, which turning about +y leaves alone
    renderer = make_renderer(ctx, scenes.draped_cloth(), spheres=[scenes.SPHERE])
    camera = scenes.golden_camera()
    for shader in ("normal", "phong", "texture", "bump", "displacement", "wireframe", "diffuse"):
        assert np.array_equal(renderer.draw(shader, camera, settings(cubemap_rotation=0)),
                              renderer.draw(shader, camera, settings(cubemap_rotation=90))), shader
    mirror0 = renderer.draw("mirror", camera, settings(cubemap_rotation=0)).astype(int)
    mirror90 = renderer.draw("mirror", camera, settings(cubemap_rotation=90)).astype(int)
    assert np.count_nonzero(np.abs(mirror0 - mirror90).max(-1) > 8) > 0.05 * non_background(mirror0).sum()


def _cube_lookup(faces, direction):
    """The texel a direction hits, on the CPU: the largest dot with each texel's own direction."""
    dirs = textures.cube_face_directions(faces.shape[1])
    best = np.unravel_index(np.argmax(dirs @ (direction / np.linalg.norm(direction))), dirs.shape[:3])
    return faces[best].astype(int)


@pytest.mark.gl
@pytest.mark.parametrize("rotation", [0.0, 90.0])
def test_mirror_samples_the_cube_map_along_the_reflected_eye_ray(ctx, rotation):
    # a vertical mirror facing +z seen from near the level: its reflections span sky, hills and ground
    n = 17
    vy, vx = np.divmod(np.arange(n * n), n)
    positions = np.stack([vx / (n - 1), vy / (n - 1), np.zeros(n * n)], 1).astype(np.float32)
    normals = np.tile(np.float32([0, 0, 1]), (n * n, 1))
    renderer = make_renderer(ctx, (positions, normals), size=(120, 120), msaa=0)
    camera = Camera(target=(0.5, 0.5, 0.0), distance=1.2, theta=25.0, phi=95.0)
    image = renderer.draw("mirror", camera, settings(cubemap_rotation=rotation)).astype(int)
    inverse = np.linalg.inv(camera.view_projection(1.0))
    ys, xs = np.mgrid[30:90:6, 30:90:6] + 0.5
    ndc = np.stack([xs / 60 - 1, 1 - ys / 60, np.ones_like(xs), np.ones_like(xs)], -1) @ inverse.T
    eye_rays = ndc[..., :3] / ndc[..., 3:] - camera.position()
    reflected = eye_rays * [1, 1, -1]  # reflect(-wo, n) about +z
    cube = textures.sky_cubemap()
    turn = textures.rotation_about_y(-rotation)
    expected = np.array([_cube_lookup(cube, turn @ d) for d in reflected.reshape(-1, 3)])
    actual = image[ys.astype(int), xs.astype(int)].reshape(-1, 3)
    error = np.abs(actual - expected).max(-1)
    assert np.median(error) <= 6 and np.percentile(error, 90) <= 25, np.sort(error)[-10:]
    assert expected.std(axis=0).max() > 20  # the samples span varied parts of the map
    flat = scenes.flat_cloth()
    up = make_renderer(ctx, flat, msaa=0).draw("mirror", top_camera(flat[0]))[60, 80].astype(int)
    assert np.abs(up - _cube_lookup(cube, np.array([0, 1.0, 0]))).max() <= 6


@pytest.mark.gl
def test_wireframe_draws_the_chosen_springs_on_an_empty_background(ctx):
    from render.renderer import ShadingSettings
    cloth = scenes.flat_cloth(9, 9)
    renderer = make_renderer(ctx, cloth, size=(160, 120), msaa=0)
    camera = top_camera(cloth[0])
    colours = {k: np.round(np.array(c[:3]) * 255).astype(int) for k, c in ShadingSettings().spring_colors.items()}
    none = renderer.draw("wireframe", camera, settings(springs=()))
    assert not non_background(none).any()
    for kind in ("structural", "shearing", "bending"):
        image = renderer.draw("wireframe", camera, settings(springs=(kind,))).astype(int)
        drawn = non_background(image)
        assert 0.01 < drawn.mean() < 0.5, kind  # lines, not filled triangles
        assert np.all(np.abs(image[drawn] - colours[kind]).max(-1) <= 1), kind
    # structural lines run along the grid: the middle of a grid cell stays background, its edges do not
    structural = non_background(renderer.draw("wireframe", camera, settings(springs=("structural",))))
    centre_of_cell = camera.project([[0.5 + 1 / 16, 1.0, 0.5 + 1 / 16]], 160, 120)[0].astype(int)
    on_edge = camera.project([[0.5, 1.0, 0.5 + 1 / 16]], 160, 120)[0].astype(int)
    assert not structural[centre_of_cell[1], centre_of_cell[0]]
    assert structural[on_edge[1] - 1:on_edge[1] + 2, on_edge[0] - 1:on_edge[0] + 2].any()


@pytest.mark.gl
def test_the_sphere_is_drawn_where_the_scene_puts_it(ctx):
    cloth = scenes.flat_cloth()
    renderer = make_renderer(ctx, cloth, spheres=[((0.5, 0.2, 0.5), 0.2)])
    camera = reference_camera(cloth[0], 1.0)
    image = renderer.draw("normal", camera)
    front = np.array([0.5, 0.2, 0.5 + 0.2 * 0.92])
    x, y = camera.project([front], 160, 120)[0].astype(int)
    # the colliders' clay (collider.frag) whatever the cloth's shader: the front faces +z
    shading = settings()
    to_light = np.asarray(shading.light_pos) - front
    r2 = to_light @ to_light
    light = 0.3 * np.asarray(shading.ambient_intensity) + 0.9 * np.asarray(shading.light_intensity) / r2 * \
        abs(to_light[2]) / np.sqrt(r2)
    expected = np.asarray(shading.collider_color[:3]) * light * 255
    assert np.abs(image[y, x].astype(int) - expected).max() <= 4
    for shader in ("phong", "texture", "mirror"):
        assert np.abs(renderer.draw(shader, camera)[y, x].astype(int) - expected).max() <= 4, shader


@pytest.mark.gl
def test_one_renderer_serves_many_frames_and_msaa_only_smooths_edges(ctx):
    cloth = scenes.draped_cloth()
    camera = scenes.golden_camera()
    plain = make_renderer(ctx, cloth, msaa=0).draw("normal", camera).astype(int)
    smooth = make_renderer(ctx, cloth, msaa=4).draw("normal", camera).astype(int)
    assert np.count_nonzero(np.abs(plain - smooth).max(-1) > 8) < 0.1 * plain.shape[0] * plain.shape[1]
    renderer = make_renderer(ctx, cloth)
    first = renderer.draw("phong", camera)
    flat = scenes.flat_cloth(scenes.GRID, scenes.GRID, height=0.3)
    renderer.update_cloth(*flat)
    assert not np.array_equal(renderer.draw("phong", camera), first)
    renderer.update_cloth(*cloth)
    assert np.array_equal(renderer.draw("phong", camera), first)


@pytest.mark.gl
def test_a_renderer_refuses_another_thread(ctx):
    import threading
    cloth = scenes.flat_cloth()
    renderer = make_renderer(ctx, cloth)
    errors = []
    worker = threading.Thread(target=lambda: errors.append(_raised(renderer.draw, "normal", top_camera(cloth[0]))))
    worker.start()
    worker.join()
    assert isinstance(errors[0], RuntimeError) and "thread" in str(errors[0])


def _raised(fn, *args):
    try:
        fn(*args)
    except Exception as exc:
        return exc
    return None


# --- golden images ------------------------------------------------------------------------------------------
def _golden_version():
    return json.loads(scenes.VERSION_FILE.read_text())


@pytest.fixture(scope="module")
def golden_rendered(ctx):
    """Drawn here, whatever Mesa this machine has: the tolerance below absorbs rasteriser differences, and a
    failure names both versions (mesa.json records the one that drew the goldens)."""
    return scenes.golden_images(scenes.golden_renderer(ctx))


@pytest.mark.gl
@pytest.mark.parametrize("shader", ["normal", "wireframe", "diffuse", "phong", "texture", "bump",
                                    "displacement", "mirror"])
def test_golden_image(golden_rendered, shader, ctx):
    from PIL import Image
    from render.context import gl_version
    expected = np.asarray(Image.open(scenes.IMAGE_DIR / f"{shader}.png").convert("RGB")).astype(int)
    actual = golden_rendered[shader].astype(int)
    assert actual.shape == expected.shape
    off = np.abs(actual - expected).max(axis=-1) > 8
    assert off.mean() <= 0.005, (f"{shader}: {off.mean():.2%} of pixels differ by more than 8 (goldens drawn by "
                                 f"{_golden_version()['GL_VERSION']!r}, this machine has {gl_version(ctx)!r})")


def test_golden_images_are_small_and_all_there():
    from render.renderer import SHADERS
    pngs = sorted(scenes.IMAGE_DIR.glob("*.png"))
    assert {p.stem for p in pngs} == set(SHADERS)
    assert sum(p.stat().st_size for p in pngs) < 1_000_000
    assert set(_golden_version()) >= {"GL_VERSION", "GL_RENDERER", "size", "msaa"}


# --- geometry, textures, camera (no OpenGL) -----------------------------------------------------------------
@pytest.mark.parametrize("nw,nh", [(5, 4), (16, 16)])
def test_spring_lines_follow_the_reference_stencil(nw, nh):
    spacing = 1.0
    vy, vx = np.divmod(np.arange(nw * nh), nw)
    grid = np.stack([vx, vy], 1) * spacing
    expected_counts = {"structural": (nw - 1) * nh + nw * (nh - 1), "shearing": 2 * (nw - 1) * (nh - 1),
                       "bending": (nw - 2) * nh + nw * (nh - 2)}
    lengths = {"structural": 1.0, "shearing": np.sqrt(2), "bending": 2.0}
    seen = set()
    for kind in geometry.SPRING_KINDS:
        pairs = geometry.spring_lines(nw, nh, kind)
        assert len(pairs) == expected_counts[kind]
        assert np.allclose(np.linalg.norm(grid[pairs[:, 0]] - grid[pairs[:, 1]], axis=1), lengths[kind])
        edges = {tuple(sorted(p)) for p in pairs.tolist()}
        assert len(edges) == len(pairs) and not edges & seen  # no duplicates, no pair in two kinds
        seen |= edges
        assert np.all(pairs[:, 1] < pairs[:, 0]) or kind == "shearing"  # links point back (left or above)


def test_sphere_mesh_is_a_closed_unit_sphere_with_a_consistent_tangent_frame():
    mesh = geometry.sphere_mesh(16, 24)
    assert len(mesh.positions) == 17 * 25 and len(mesh.triangles) == 2 * 16 * 24
    assert np.allclose(np.linalg.norm(mesh.positions, axis=1), 1, atol=1e-6)
    assert np.allclose(mesh.positions, mesh.normals)
    assert np.allclose(np.einsum("ij,ij->i", mesh.tangents[:, :3], mesh.normals), 0, atol=1e-6)
    assert set(np.unique(mesh.tangents[:, 3])) <= {-1.0, 1.0}
    with pytest.raises(ValueError):
        geometry.sphere_mesh(1, 40)


def test_plane_mesh_lies_in_its_plane():
    mesh = geometry.plane_mesh((0, 0.5, 0), (0, 2, 0))
    assert np.allclose(mesh.positions[:, 1], 0.5) and np.allclose(mesh.normals, [0, 1, 0])
    tilted = geometry.plane_mesh((1, 1, 1), (1, 1, 0))
    assert np.allclose((tilted.positions - 1) @ np.array([1, 1, 0]) / np.sqrt(2), 0, atol=1e-6)


def test_cloth_tangents_run_along_u():
    positions, normals = scenes.flat_cloth(5, 4)
    t = geometry.cloth_tangents(positions, normals, 5, 4)
    assert np.allclose(t[:, :3] / np.linalg.norm(t[:, :3], axis=1, keepdims=True), [1, 0, 0])
    assert np.all(t[:, 3] == -1)  # u along +x, v along +z, normal +y: a mirrored uv frame


def test_procedural_textures_tile_and_stay_in_range():
    for height in (textures.cobblestone_height(64), textures.brick_height(64)):
        assert height.dtype == np.float32 and 0 <= height.min() and height.max() <= 1 and height.std() > 0.1
        wrap = np.abs(height[:, 0] - height[:, -1]).mean()
        assert wrap < np.abs(np.diff(height, axis=1)).mean() * 3  # no seam at the edge
    cube = textures.sky_cubemap(16)
    assert cube.shape == (6, 16, 16, 3)
    assert cube[2].mean(axis=(0, 1))[2] > cube[2].mean(axis=(0, 1))[0]  # +y is blue sky
    assert cube[3].mean() < cube[2].mean()  # -y is darker ground


def test_user_images_are_loaded_and_bad_ones_named(tmp_path):
    from PIL import Image
    Image.fromarray(np.full((8, 8, 3), 200, np.uint8)).save(tmp_path / "t.png")
    assert textures.load_color_image(tmp_path / "t.png").shape == (8, 8, 3)
    assert np.allclose(textures.load_height_map(tmp_path / "t.png"), 200 / 255)
    for i, face in enumerate(textures.CUBE_FACES):
        Image.fromarray(np.full((4, 4, 3), i * 40, np.uint8)).save(tmp_path / f"{face}.jpg")
    faces = textures.load_cube_faces(tmp_path)
    assert faces.shape == (6, 4, 4, 3) and abs(int(faces[5].mean()) - 200) <= 3
    (tmp_path / "bad.png").write_text("not an image")
    with pytest.raises(textures.TextureError, match="bad.png"):
        textures.load_color_image(tmp_path / "bad.png")
    with pytest.raises(textures.TextureError, match="six"):
        textures.load_cube_faces([tmp_path / "t.png"] * 5)


def test_reference_camera_looks_from_plus_z_at_the_halved_mean():
    positions, _ = scenes.flat_cloth()
    camera = reference_camera(positions, 1.0)
    assert np.allclose(camera.target, [0.5, 0.5, 0.5])
    assert np.allclose(camera.position(), [0.5, 0.5, 2.3])
    assert np.allclose(camera.project([camera.target], 200, 100)[0], [100, 50])
    # +x is to the right, +y up; from the top, the far edge (z = 0) is up in the image
    right, up = camera.project([[0.6, 0.5, 0.5], [0.5, 0.6, 0.5]], 200, 100)
    assert right[0] > 100 and up[1] < 50
    top = reference_camera(positions, 1.0, view="top")
    far, near = top.project([[0.5, 1.0, 0.0], [0.5, 1.0, 1.0]], 200, 100)
    assert far[1] < near[1] and top.position()[1] > 2.2
    assert np.allclose(reference_camera(positions, 2.0).distance, 3.6)
    with pytest.raises(ValueError):
        reference_camera(positions, 1.0, view="diagonal")


def test_missing_egl_names_the_packages(monkeypatch):
    import moderngl

    from render import context

    def no_egl(**_):
        raise Exception("libEGL.so: cannot open shared object file")
    monkeypatch.setattr(moderngl, "create_context", no_egl)
    with pytest.raises(context.RenderContextError) as info:
        context.create_context()
    message = str(info.value)
    assert "\n" not in message and "libegl1 libegl-mesa0 libgl1-mesa-dri" in message and "libEGL.so" in message
