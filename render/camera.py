"""The reference's orbit camera: a target, a distance and two angles (theta around +y from +z, phi from +y)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# preset (theta, phi) in degrees; front is the reference's start-up view, looking from +z
VIEWS = {"front": (0.0, 90.0), "top": (0.0, 0.0), "bottom": (0.0, 180.0), "side": (90.0, 90.0)}
DISTANCE_PER_METRE = 1.8  # the reference starts 2 * 0.9 * max(cloth width, height) away
DEFAULT_FOV_Y = 40.0
_POLE_EPS = 1e-4  # straight above/below the target the up vector is undefined; stay just off the pole


@dataclass
class Camera:
    target: tuple
    distance: float
    theta: float = 0.0  # degrees
    phi: float = 90.0  # degrees
    fov_y: float = DEFAULT_FOV_Y  # degrees
    near: float = 0.01
    far: float = 100.0

    def position(self) -> np.ndarray:
        return np.asarray(self.target, dtype=np.float64) + self.distance * self._direction_to_camera()

    def _direction_to_camera(self) -> np.ndarray:
        theta = math.radians(self.theta)
        phi = min(max(math.radians(self.phi), _POLE_EPS), math.pi - _POLE_EPS)
        return np.array([math.sin(phi) * math.sin(theta), math.cos(phi), math.sin(phi) * math.cos(theta)])

    def view(self) -> np.ndarray:
        back = self._direction_to_camera()  # the camera looks along -back
        right = np.cross([0.0, 1.0, 0.0], back)
        right /= np.linalg.norm(right)
        up = np.cross(back, right)
        eye = self.position()
        m = np.identity(4)
        m[0, :3], m[1, :3], m[2, :3] = right, up, back
        m[:3, 3] = -m[:3, :3] @ eye
        return m

    def projection(self, aspect: float) -> np.ndarray:
        f = 1.0 / math.tan(math.radians(self.fov_y) / 2)
        n, fa = self.near, self.far
        m = np.zeros((4, 4))
        m[0, 0], m[1, 1] = f / aspect, f
        m[2, 2], m[2, 3] = (fa + n) / (n - fa), 2 * fa * n / (n - fa)
        m[3, 2] = -1.0
        return m

    def view_projection(self, aspect: float) -> np.ndarray:
        return self.projection(aspect) @ self.view()

    def project(self, points, width: int, height: int) -> np.ndarray:
        """World points -> (x, y) pixel coordinates in an image whose row 0 is the top."""
        p = np.c_[np.atleast_2d(points), np.ones(len(np.atleast_2d(points)))] @ self.view_projection(width / height).T
        ndc = p[:, :2] / p[:, 3:4]
        return np.c_[(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height]


def reference_camera(initial_positions, cloth_size: float = 1.0, view: str = "front", theta=None, phi=None,
                     distance=None, fov_y: float = DEFAULT_FOV_Y) -> Camera:
    """Aimed as the reference aims it at start-up: at the mean of the cloth's first frame with y halved,
    1.8 m away per metre of cloth. `view` picks the angles; theta/phi/distance override them."""
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}: one of {', '.join(VIEWS)}")
    target = np.asarray(initial_positions, dtype=np.float64).reshape(-1, 3).mean(axis=0)
    target[1] *= 0.5
    view_theta, view_phi = VIEWS[view]
    return Camera(target=tuple(target), distance=DISTANCE_PER_METRE * cloth_size if distance is None else distance,
                  theta=view_theta if theta is None else theta, phi=view_phi if phi is None else phi, fov_y=fov_y)


def fit_to_bounds(camera: Camera, lower, upper, aspect: float, margin: float = 1.05) -> Camera:
    """The same view direction, aimed at the centre of a box and backed off until the box's bounding sphere
    fits the narrower field of view: for motion that leaves the reference's fixed framing."""
    lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    radius = max(np.linalg.norm(upper - lower) / 2, 1e-6) * margin
    half_fov_y = math.radians(camera.fov_y) / 2
    half_fov = min(half_fov_y, math.atan(math.tan(half_fov_y) * aspect))
    return Camera(target=tuple((lower + upper) / 2), distance=radius / math.sin(half_fov), theta=camera.theta,
                  phi=camera.phi, fov_y=camera.fov_y, near=camera.near, far=camera.far)
