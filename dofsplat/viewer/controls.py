"""Camera controls of the viewer: orbit about a target, pan, zoom (dolly), WASD fly, reset.

The state is a target point, a distance and two angles (yaw about the scene camera's ``up``,
pitch above the plane normal to it); ``camera()`` turns it into a ``Camera``. Until the user
moves it, the scene's own camera is returned exactly as loaded, so an untouched view writes
back unchanged.
"""

import dataclasses
import math

import numpy as np

from dofsplat.scene.camera import Camera

#: Orbit speed, radians per pixel of mouse motion.
ORBIT_RADIANS_PER_PX = 0.006
#: Pitch stays this far (radians) from straight up or down, where the view would flip.
PITCH_LIMIT = math.radians(89.0)
#: One scroll step dollies the camera by this factor towards (or away from) the target.
ZOOM_PER_STEP = 0.88
#: Fly speed, in units of the distance to the target per second (shift: 4 times faster).
FLY_SPEED = 0.6


def _unit(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


class OrbitCamera:
    def __init__(self, home: Camera) -> None:
        self.home = home
        self.up = _unit(home.up)
        # A right-handed basis (e1, e2, up) for the yaw angle.
        helper = np.array([1.0, 0.0, 0.0]) if abs(self.up[0]) < 0.9 else np.array([0, 1.0, 0])
        self.e1 = _unit(np.cross(helper, self.up))
        self.e2 = np.cross(self.up, self.e1)
        self.reset()

    def reset(self) -> None:
        """Back to the scene's camera."""
        home = self.home
        self.target = np.asarray(home.look_at, np.float64).copy()
        offset = np.asarray(home.position, np.float64) - self.target
        self.distance = float(np.linalg.norm(offset))
        unit = offset / self.distance
        self.pitch = float(np.clip(math.asin(np.clip(unit @ self.up, -1, 1)),
                                   -PITCH_LIMIT, PITCH_LIMIT))
        self.yaw = math.atan2(unit @ self.e2, unit @ self.e1)
        self.moved = False

    # --- derived vectors ---------------------------------------------------------------------
    def _offset_unit(self) -> np.ndarray:
        cp = math.cos(self.pitch)
        return (cp * math.cos(self.yaw) * self.e1 + cp * math.sin(self.yaw) * self.e2
                + math.sin(self.pitch) * self.up)

    @property
    def position(self) -> np.ndarray:
        if not self.moved:
            return np.asarray(self.home.position, np.float64)
        return self.target + self.distance * self._offset_unit()

    @property
    def forward(self) -> np.ndarray:
        """Unit view direction."""
        return -self._offset_unit()

    @property
    def right(self) -> np.ndarray:
        return _unit(np.cross(self.forward, self.up))

    @property
    def camera_up(self) -> np.ndarray:
        """The image's up direction (orthogonal to the view)."""
        return np.cross(self.right, self.forward)

    def camera(self, width: int, height: int) -> Camera:
        """The current camera at an image size of ``width`` x ``height``."""
        if not self.moved:
            return dataclasses.replace(self.home, width=width, height=height)
        return dataclasses.replace(
            self.home, position=tuple(float(v) for v in self.position),
            look_at=tuple(float(v) for v in self.target), up=tuple(float(v) for v in self.up),
            width=width, height=height)

    # --- motions -----------------------------------------------------------------------------
    def orbit(self, dx_px: float, dy_px: float) -> None:
        """Mouse drag by (dx, dy) pixels (y down): the scene turns with the mouse."""
        if not (dx_px or dy_px):
            return
        self.yaw -= dx_px * ORBIT_RADIANS_PER_PX
        self.pitch = float(np.clip(self.pitch + dy_px * ORBIT_RADIANS_PER_PX,
                                   -PITCH_LIMIT, PITCH_LIMIT))
        self.moved = True

    def pan(self, dx_px: float, dy_px: float, image_height: int) -> None:
        """Mouse drag by (dx, dy) pixels (y down): the point at the target's depth under the
        cursor follows the cursor."""
        if not (dx_px or dy_px):
            return
        scale = 2.0 * self.distance * math.tan(math.radians(self.home.fov_y) / 2) / image_height
        self.target = self.target + scale * (-dx_px * self.right + dy_px * self.camera_up)
        self.moved = True

    def zoom(self, steps: float) -> None:
        """Scroll ``steps`` (positive: towards the target)."""
        if not steps:
            return
        smallest = 2.0 * self.home.near
        self.distance = max(self.distance * ZOOM_PER_STEP**steps, smallest)
        self.moved = True

    def fly(self, forward: float, right: float, up: float, seconds: float,
            fast: bool = False) -> None:
        """Move eye and target together: ``forward``/``right``/``up`` in -1..1 (W/S, D/A, E/Q)
        for ``seconds``."""
        if not (forward or right or up) or seconds <= 0:
            return
        step = FLY_SPEED * (4.0 if fast else 1.0) * max(self.distance, 10 * self.home.near)
        move = forward * self.forward + right * self.right + up * self.up
        self.target = self.target + step * seconds * move
        self.moved = True
