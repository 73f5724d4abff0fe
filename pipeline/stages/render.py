"""Stage 3: logged frames re-shaded headlessly (moderngl through EGL). `render_frames(log, settings)` yields the
images; `render_log` writes them as PNGs, videos and a contact sheet.

Reads the log through schemas.log and hands arrays to render/; the solver never runs here."""
from __future__ import annotations

import time
from collections import deque
from pathlib import Path
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from pipeline.errors import EXIT_FAILURE, UserError
from pipeline.progress import progress
from pipeline.stages.collider_meshes import drawn_meshes
from pipeline.stages.collider_motion import frame_poses
from pipeline.stages.logs import malformed
from pipeline.stages.render_settings import RenderOutputs, RenderSettings, check_uniforms
from pipeline.stages.render_staging import RenderStaging
from render.camera import fit_to_bounds, reference_camera
from render.context import RenderContextError
from render.renderer import Renderer
from render.video import VideoWriter


@dataclass
class RenderedImage:
    index: int  # log frame
    sim_time: float
    shader: str
    image: np.ndarray  # (H, W, 3) uint8


class FramesUnreadable(Exception):
    """Frame `index` and those after it could not be read (a torn or corrupt log): rendering stopped there."""

    def __init__(self, index: int, cause: Exception):
        super().__init__(f"frames from {index} on are unreadable ({cause})")
        self.index, self.cause = index, cause


@dataclass
class RenderReport:
    rendered: list = field(default_factory=list)  # frame numbers
    unreadable: FramesUnreadable | None = None
    wall: float = 0.0
    msaa: int = 0
    written: list = field(default_factory=list)  # what was written, for the summary line


class _Encoder:
    """PNG and video encoding on one thread beside the renderer, in order, at most `ahead` images behind: zlib
    and the pipe to ffmpeg release the GIL, so the next frame draws meanwhile. An encoding error is raised at
    the next submit or at finish."""

    def __init__(self, ahead: int = 8):
        self._pool, self._pending, self._ahead = ThreadPoolExecutor(1, "clothsim-encoder"), deque(), ahead

    def submit(self, fn, *args) -> None:
        self._pending.append(self._pool.submit(fn, *args))
        while len(self._pending) > self._ahead:
            self._pending.popleft().result()

    def finish(self) -> None:
        try:
            while self._pending:
                self._pending.popleft().result()
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)


def _read_frame(log, index: int):
    """A frame, or the exception that kept it from being read."""
    try:
        return log.frame(index)
    except Exception as exc:  # LogError, a protobuf decode error or a corrupt chunk: all mean unreadable
        malformed(exc)  # but a frame that breaks the contract is an error
        return exc


def _bounds(log, frames: range, first) -> tuple:
    """The box holding the cloth over the readable rendered frames, and the scene's spheres."""
    lower, upper = first.positions.min(axis=0), first.positions.max(axis=0)
    for index in frames[1:]:
        frame = _read_frame(log, index)
        if isinstance(frame, Exception):
            break
        lower, upper = np.minimum(lower, frame.positions.min(axis=0)), np.maximum(upper, frame.positions.max(axis=0))
    for i, sphere in enumerate(log.scene.get("sphere", [])):
        origin, radius = np.asarray(sphere["origin"], dtype=np.float64), float(sphere["radius"])
        # a moving sphere: everywhere it goes in the rendered frames
        for pose in [np.identity(4)] + [frame_poses(log, k).get(f"sphere[{i}]", np.identity(4))
                                        for k in (frames if log.colliders_move else ())]:
            centre = pose[:3, :3] @ origin + pose[:3, 3]
            lower, upper = np.minimum(lower, centre - radius), np.maximum(upper, centre + radius)
    for mesh in (c for c in log.colliders if c.kind == "mesh"):  # where it starts (a moving one: and ends)
        for pose in [np.identity(4)] + ([frame_poses(log, frames[-1]).get(mesh.name, np.identity(4))]
                                        if log.colliders_move else []):
            moved = mesh.vertices @ pose[:3, :3].T + pose[:3, 3]
            lower, upper = np.minimum(lower, moved.min(axis=0)), np.maximum(upper, moved.max(axis=0))
    return lower, upper


def _camera(log, settings: RenderSettings, first):
    spec, cloth = settings.camera, log.scene.get("cloth", {})
    camera = reference_camera(first.positions, float(max(cloth.get("width", 1.0), cloth.get("height", 1.0))),
                              view=spec.view, theta=spec.theta, phi=spec.phi, distance=spec.distance,
                              fov_y=spec.fov)
    if spec.fit:
        camera = fit_to_bounds(camera, *_bounds(log, settings.frames, first), aspect=settings.width / settings.height)
    if spec.target is not None:
        camera.target = spec.target
    return camera


def _renderer(log, settings: RenderSettings) -> Renderer:
    try:
        renderer = Renderer(settings.width, settings.height, msaa=settings.msaa)
    except RenderContextError as exc:
        raise UserError(str(exc), code=EXIT_FAILURE) from None
    except ValueError as exc:
        raise UserError(f"--size/--msaa: {exc}") from None
    try:
        renderer.set_cloth(log.topology.num_width_points, log.topology.num_height_points,
                           log.topology.triangles, log.topology.uvs)
        renderer.set_objects([(s["origin"], s["radius"]) for s in log.scene.get("sphere", [])],
                             [(p["point"], p["normal"]) for p in log.scene.get("plane", [])],
                             sphere_lat=settings.sphere_lat, sphere_lon=settings.sphere_lon,
                             meshes=[(v, t, n) for _, v, t, n in drawn_meshes(log)])
    except ValueError as exc:
        renderer.release()
        raise UserError(f"--sphere-lat/--sphere-lon: {exc}") from None
    renderer.set_textures(**settings.assets)
    return renderer


def render_frames(log, settings: RenderSettings) -> Iterator[RenderedImage]:
    """Each chosen frame under each shader, frame by frame. Raises FramesUnreadable at the first frame after
    the first that cannot be read (those before it have been yielded); an unreadable first frame is a
    UserError."""
    frames = settings.frames
    first = _read_frame(log, frames[0])
    if isinstance(first, Exception):
        raise UserError(f"{log.path}: frame {frames[0]} is unreadable ({first})") from None
    camera = _camera(log, settings, first)
    renderer = _renderer(log, settings)
    try:
        check_uniforms(settings.shading.uniforms, [renderer.uniform_sizes(s) for s in settings.shaders])
        for index in frames:
            frame = first if index == frames[0] else _read_frame(log, index)
            if isinstance(frame, Exception):
                raise FramesUnreadable(index, frame)
            renderer.update_cloth(frame.positions, frame.normals)
            if log.colliders_move:  # each moving collider where it is at this frame
                _pose_colliders(renderer, log, index)
            for shader in settings.shaders:
                yield RenderedImage(index, frame.sim_time, shader, renderer.draw(shader, camera, settings.shading))
    finally:
        renderer.release()


def _pose_colliders(renderer, log, index: int) -> None:
    poses = frame_poses(log, index)
    renderer.pose_objects([poses.get(f"sphere[{i}]") for i in range(len(log.scene.get("sphere", [])))],
                          [poses.get(f"plane[{i}]") for i in range(len(log.scene.get("plane", [])))],
                          [poses.get(name) for name, *_ in drawn_meshes(log)])


def render_log(log, settings: RenderSettings, outputs: RenderOutputs, quiet: bool = False) -> RenderReport:
    """render_frames into PNG folders, videos and a sheet, as `outputs` says: written under side names and put in
    place at the end (render_staging), so a render that fails or is stopped leaves an earlier one as it was."""
    staging = RenderStaging(outputs)
    try:
        report = _render_into(log, settings, staging.outputs, quiet)
        staging.commit()
    finally:
        staging.discard()  # what commit did not put in place
    report.written = [str(staging.final_name(Path(p))) for p in report.written]
    return report


def _render_into(log, settings: RenderSettings, outputs: RenderOutputs, quiet: bool) -> RenderReport:
    videos = {s: VideoWriter(p, outputs.fps) for s, p in outputs.videos.items()}
    for p in outputs.videos.values():
        p.parent.mkdir(parents=True, exist_ok=True)
    report, tiles, made = RenderReport(msaa=settings.msaa if settings.msaa > 1 else 0), [], set()
    encoder = _Encoder()
    started = time.perf_counter()
    try:
        with progress(total=len(settings.frames) * len(settings.shaders), desc=f"render {log.path.stem}",
                      unit="image", disable=quiet) as bar:
            try:
                for item in render_frames(log, settings):
                    if item.shader in outputs.frame_dirs:
                        if item.shader not in made:  # made at the first image: a bad option leaves no folder
                            _make_dir(outputs.frame_dirs[item.shader])
                            made.add(item.shader)
                        encoder.submit(save_png, item.image,
                                       outputs.frame_dirs[item.shader] / f"frame_{item.index:05d}.png")
                    if item.shader in videos:
                        encoder.submit(videos[item.shader].append, item.image)
                    if item.index in outputs.sheet_picks:
                        tiles.append(item)
                    if item.shader == settings.shaders[-1]:
                        report.rendered.append(item.index)
                    bar.update(1)
            except FramesUnreadable as exc:
                report.unreadable = exc
            encoder.finish()
    finally:
        encoder.finish()
        for video in videos.values():
            video.close()
    report.wall = time.perf_counter() - started
    report.written = [str(p) for p in outputs.videos.values()]
    if outputs.sheet is not None and tiles:
        write_sheet(tiles, settings.shaders, outputs.sheet)
        report.written.append(str(outputs.sheet))
    return report


def _make_dir(d) -> None:
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{d}: cannot create: {exc.strerror or exc}", code=EXIT_FAILURE) from None


def save_png(image: np.ndarray, path) -> None:
    from PIL import Image
    try:
        Image.fromarray(image).save(path, compress_level=3)
    except OSError as exc:
        raise UserError(f"{path}: cannot write: {exc.strerror or exc}", code=EXIT_FAILURE) from None


def write_sheet(tiles: list, shaders, path) -> None:
    from render.sheet import contact_sheet
    tiles = sorted(tiles, key=lambda t: (t.index, shaders.index(t.shader)))  # rows by frame, columns by shader
    labels = [f"{t.shader}  frame {t.index}  {t.sim_time:.2f} s" for t in tiles]
    one_frame = len(tiles) == len(shaders)
    # several frames: a row per frame, a column per shader; one frame: wrap the shaders four to a row
    columns = len(shaders) if len(shaders) > 1 and not one_frame else min(4, len(tiles))
    path.parent.mkdir(parents=True, exist_ok=True)
    contact_sheet([t.image for t in tiles], labels, columns).save(path)
