"""Images the shaders sample, generated in code so the project ships no borrowed pictures: a fabric colour
texture, cobblestone and brick height maps, a sky/horizon/sun cube map; or loaded from the user's files.

Colour images are (H, W, 3) uint8 with row 0 at the top; height maps (H, W) float32 in [0, 1]; a cube map is
(6, N, N, 3) uint8 in OpenGL's face order +x, -x, +y, -y, +z, -z, each face stored as its image file would be.
All procedural maps tile, so uvs outside [0, 1] (the plane) show no seams."""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

CUBE_FACES = ("posx", "negx", "posy", "negy", "posz", "negz")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
SUN_DIRECTION = (0.45, 0.55, 0.70)  # towards the sun: up and in front of the default camera


class TextureError(ValueError):
    """An image that cannot be used; one line naming the file."""


def _pixel_grid(size: int):
    """Texel centres in [0, 1): (u, v) arrays of shape (size, size)."""
    c = (np.arange(size) + 0.5) / size
    return np.meshgrid(c, c)


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)  # shared through the cache
    return a


@functools.lru_cache(maxsize=4)
def fabric_texture(size: int = 256, squares: int = 8) -> np.ndarray:
    """A two-colour gingham check woven from visible threads."""
    u, v = _pixel_grid(size)
    warp = (np.floor(u * squares) % 2).astype(bool)
    weft = (np.floor(v * squares) % 2).astype(bool)
    light, mid, dark = np.array([0.93, 0.90, 0.84]), np.array([0.78, 0.32, 0.30]), np.array([0.55, 0.12, 0.14])
    colour = np.where((warp & weft)[..., None], dark, np.where((warp ^ weft)[..., None], mid, light))
    threads = squares * 12  # threads per texture width; over-under weave shading
    over = (np.floor(u * threads) + np.floor(v * threads)) % 2
    along = np.where(over == 0, np.sin(np.pi * (u * threads % 1)), np.sin(np.pi * (v * threads % 1)))
    shade = 0.80 + 0.20 * along
    return _readonly(np.clip(colour * shade[..., None] * 255, 0, 255).astype(np.uint8))


@functools.lru_cache(maxsize=4)
def checker_texture(size: int = 256, squares: int = 8) -> np.ndarray:
    u, v = _pixel_grid(size)
    odd = ((np.floor(u * squares) + np.floor(v * squares)) % 2).astype(bool)
    return _readonly(np.where(odd[..., None], np.uint8(40), np.uint8(225)).repeat(3, axis=2).astype(np.uint8))


@functools.lru_cache(maxsize=4)
def cobblestone_height(size: int = 256, stones_per_side: int = 7, seed: int = 184) -> np.ndarray:
    """Rounded stones: a jittered grid of centres, periodic Voronoi cells, height rising from the cell border."""
    rng = np.random.default_rng(seed)
    n = stones_per_side
    cells = (np.stack(np.meshgrid(np.arange(n), np.arange(n)), -1).reshape(-1, 2) + 0.5
             + rng.uniform(-0.35, 0.35, size=(n * n, 2))) / n
    u, v = _pixel_grid(size)
    p = np.stack([u.ravel(), v.ravel()], 1)
    d = p[:, None, :] - cells[None, :, :]
    d -= np.round(d)  # nearest periodic copy: the map tiles
    dist = np.sqrt((d ** 2).sum(-1))
    nearest2 = np.partition(dist, 1, axis=1)[:, :2]
    border = (nearest2[:, 1] - nearest2[:, 0]) * n  # 0 on a cell edge, ~1 in the middle of a stone
    height = np.sqrt(np.clip(border / 0.55, 0, 1))  # domed stones; a flat mortar groove at the edges
    return _readonly(height.reshape(size, size).astype(np.float32))


@functools.lru_cache(maxsize=4)
def brick_height(size: int = 256, rows: int = 8, bricks_per_row: int = 4, mortar: float = 0.08) -> np.ndarray:
    """Running-bond bricks, every other row shifted half a brick, with bevelled edges into the mortar."""
    u, v = _pixel_grid(size)
    row = np.floor(v * rows)
    x = u * bricks_per_row + 0.5 * (row % 2)
    across = np.minimum(x % 1, 1 - x % 1) * 2  # 0 at a vertical joint, 1 mid-brick
    up = np.minimum((v * rows) % 1, 1 - (v * rows) % 1) * 2
    edge = np.minimum(across / bricks_per_row * rows, up)  # distance to the nearest joint, in row heights
    height = np.clip((edge - mortar) / 0.12, 0, 1)
    return _readonly(height.astype(np.float32))


def cube_face_directions(size: int) -> np.ndarray:
    """(6, size, size, 3) unit view directions of each texel, by OpenGL's cube-map face conventions."""
    c = 2 * (np.arange(size) + 0.5) / size - 1
    s, t = np.meshgrid(c, c)  # s across a row, t down the rows
    one = np.ones_like(s)
    faces = [(one, -t, -s), (-one, -t, s), (s, one, t), (s, -one, -t), (s, -t, one), (-s, -t, -one)]
    d = np.stack([np.stack(f, -1) for f in faces])
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


@functools.lru_cache(maxsize=4)
def sky_cubemap(size: int = 128, sun_direction: tuple = SUN_DIRECTION) -> np.ndarray:
    """A blue sky fading to a pale horizon, a sun with a glow, a ring of hills and grey-brown ground below.
    The hills vary with azimuth so a turned environment shows in a mirror."""
    d = cube_face_directions(size)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    azimuth = np.arctan2(x, z)
    zenith, horizon = np.array([0.18, 0.38, 0.78]), np.array([0.80, 0.86, 0.92])
    up = np.clip(y, 0, 1)[..., None] ** 0.5
    sky = horizon + (zenith - horizon) * up
    hills = 0.06 + 0.05 * np.sin(3 * azimuth) + 0.03 * np.sin(7 * azimuth + 1.3) + 0.015 * np.sin(17 * azimuth)
    ground_near, ground_far = np.array([0.30, 0.26, 0.20]), np.array([0.45, 0.42, 0.36])
    ground = ground_far + (ground_near - ground_far) * np.clip(-y, 0, 1)[..., None] ** 0.5
    hill_colour = np.array([0.28, 0.40, 0.26]) * (0.8 + 0.2 * np.sin(11 * azimuth))[..., None]
    colour = np.where((y < 0)[..., None], ground, np.where((y < hills)[..., None], hill_colour, sky))
    sun = np.asarray(sun_direction, dtype=np.float64)
    cos_angle = d @ (sun / np.linalg.norm(sun))
    glow = 0.35 * np.clip((cos_angle - 0.9) / 0.1, 0, 1) ** 3
    disc = cos_angle > 0.9985
    colour = colour + glow[..., None] * np.array([1.0, 0.85, 0.55])
    colour = np.where(disc[..., None], np.array([1.0, 0.97, 0.88]), colour)
    return _readonly(np.clip(colour * 255, 0, 255).astype(np.uint8))


def rotation_about_y(degrees: float) -> np.ndarray:
    a = np.radians(degrees)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _open_image(path: Path):
    from PIL import Image, UnidentifiedImageError
    try:
        image = Image.open(path)
        image.load()
        return image
    except FileNotFoundError:
        raise TextureError(f"{path}: no such image file") from None
    except (UnidentifiedImageError, OSError) as exc:
        raise TextureError(f"{path}: not a readable PNG/JPEG image ({exc.__class__.__name__})") from None


def load_color_image(path) -> np.ndarray:
    return np.asarray(_open_image(Path(path)).convert("RGB"), dtype=np.uint8)


def load_height_map(path) -> np.ndarray:
    """A grey (or colour, taken as luminance) image as heights in [0, 1]; 16-bit PNGs keep their precision."""
    image = _open_image(Path(path))
    if image.mode in ("I;16", "I;16B", "I"):
        a = np.asarray(image, dtype=np.float64)
        return (a / (65535.0 if a.max() > 255 else 255.0)).astype(np.float32)
    return (np.asarray(image.convert("L"), dtype=np.float32) / 255.0)


def load_cube_faces(source) -> np.ndarray:
    """Six square faces of one size: a directory holding posx, negx, posy, negy, posz, negz (.png/.jpg/.jpeg),
    or a sequence of six paths in that order."""
    if isinstance(source, (str, Path)):
        folder = Path(source)
        if not folder.is_dir():
            raise TextureError(f"{folder}: not a directory of cube faces ({', '.join(CUBE_FACES)})")
        paths = []
        for face in CUBE_FACES:
            found = [folder / f"{face}{suffix}" for suffix in IMAGE_SUFFIXES if (folder / f"{face}{suffix}").is_file()]
            if not found:
                raise TextureError(f"{folder}: no {face}.png or {face}.jpg cube face")
            paths.append(found[0])
    else:
        paths = [Path(p) for p in source]
        if len(paths) != 6:
            raise TextureError(f"a cube map needs six faces ({', '.join(CUBE_FACES)}), got {len(paths)}")
    faces = [load_color_image(p) for p in paths]
    size = faces[0].shape[0]
    for p, face in zip(paths, faces):
        if face.shape[:2] != (size, size):
            raise TextureError(f"{p}: cube faces must be square and of one size ({size}x{size}), "
                               f"this one is {face.shape[1]}x{face.shape[0]}")
    return np.stack(faces)
