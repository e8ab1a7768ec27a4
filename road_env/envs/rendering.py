"""Side-view rendering of a car over its road, drawn with plain NumPy (no drawing library needed).

The view follows the car (the road scrolls right to left, with tick marks every metre); the wheels sit where
the road is under them, so the rear wheel meets what the front wheel met ``wheelbase/v`` seconds earlier. The
full car is seen from its left side (LF, LR wheels; the body line includes roll), the half car in its pitch
plane, the quarter car as one wheel under a body block.

Vertical motions are tiny next to the car (millimetres to centimetres), so the road and every displacement are
drawn exaggerated by a factor that depends on the road class (×20 for class A, ×10 for B, ×5 for C, … ×1 from
E on); lengths along the road are true to scale. The camera also follows the road vertically (it is centred on
the mean road height under the wheels), so long waves do not carry the car out of the picture.

``render_mode="human"`` shows the frames in a pygame window (optional: ``pip install road-env[render]``).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
from gymnasium.error import DependencyNotInstalled

from road_env.vehicle import SecondOrderModel

__all__ = ["RoadRenderer", "exaggeration"]

SKY = (214, 232, 245)
GROUND = (140, 118, 86)
ASPHALT = (60, 60, 64)
TICK = (235, 235, 235)
BODY = (200, 48, 48)
CABIN = (120, 170, 210)
TIRE = (25, 25, 28)
HUB = (170, 170, 175)
SPRING = (40, 40, 40)
DAMPER = (110, 110, 120)
BAR = (60, 140, 80)

WHEEL_RADIUS = 0.31  # m (drawn)
BODY_FLOOR = 0.86  # m, body underside above the flat road at static equilibrium (drawn)
BODY_HEIGHT = 0.5  # m
CABIN_HEIGHT = 0.45  # m


def exaggeration(gd_n0: float) -> float:
    """Vertical exaggeration for a road of ``gd_n0`` [m³]: 10 for class B, ×2 per class smoother, 1 to 20."""
    return float(np.clip(10.0 * math.sqrt(64e-6 / gd_n0), 1.0, 20.0))


class _Canvas:
    """An RGB uint8 image with filled primitives (pixel coordinates: column x to the right, row y down)."""

    def __init__(self, width: int, height: int) -> None:
        self.w, self.h = width, height
        self.img = np.empty((height, width, 3), dtype=np.uint8)
        self.rows = np.arange(height)[:, None]
        self.cols = np.arange(width)[None, :]

    def clear(self, color: tuple[int, int, int]) -> None:
        self.img[:] = color

    def _box(self, x0: float, x1: float, y0: float, y1: float) -> tuple[slice, slice, np.ndarray, np.ndarray]:
        c0, c1 = max(math.floor(x0), 0), min(math.ceil(x1) + 1, self.w)
        r0, r1 = max(math.floor(y0), 0), min(math.ceil(y1) + 1, self.h)
        c0, r0 = min(c0, c1), min(r0, r1)
        xs = np.arange(c0, c1, dtype=float)[None, :] + 0.5
        ys = np.arange(r0, r1, dtype=float)[:, None] + 0.5
        return slice(r0, r1), slice(c0, c1), xs, ys

    def circle(self, cx: float, cy: float, r: float, color: tuple[int, int, int]) -> None:
        rs, cs, xs, ys = self._box(cx - r, cx + r, cy - r, cy + r)
        mask = (xs - cx) ** 2 + (ys - cy) ** 2 <= r * r
        self.img[rs, cs][mask] = color

    def polygon(self, pts: np.ndarray, color: tuple[int, int, int]) -> None:
        """Filled convex polygon, vertices (n, 2) as (x, y) in either winding."""
        pts = np.asarray(pts, float)
        rs, cs, xs, ys = self._box(pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min(), pts[:, 1].max())
        if xs.size == 0 or ys.size == 0:
            return
        nxt = np.roll(pts, -1, axis=0)
        cross = [
            (b[0] - a[0]) * (ys - a[1]) - (b[1] - a[1]) * (xs - a[0]) for a, b in zip(pts, nxt, strict=True)
        ]
        c = np.stack(np.broadcast_arrays(*cross))
        mask = np.all(c >= 0, axis=0) | np.all(c <= 0, axis=0)
        self.img[rs, cs][mask] = color

    def line(
        self, p0: tuple[float, float], p1: tuple[float, float], width: float, color: tuple[int, int, int]
    ) -> None:
        (x0, y0), (x1, y1) = p0, p1
        dx, dy = x1 - x0, y1 - y0
        length = math.hypot(dx, dy)
        if length == 0:
            self.circle(x0, y0, width / 2, color)
            return
        nx, ny = -dy / length * width / 2, dx / length * width / 2
        self.polygon(
            np.array([(x0 + nx, y0 + ny), (x1 + nx, y1 + ny), (x1 - nx, y1 - ny), (x0 - nx, y0 - ny)]), color
        )

    def polyline(self, pts: np.ndarray, width: float, color: tuple[int, int, int]) -> None:
        for a, b in itertools.pairwise(pts):
            self.line(tuple(a), tuple(b), width, color)


class RoadRenderer:
    """Draws frames of one car: :meth:`draw` returns an (H, W, 3) uint8 array, :meth:`show` shows it."""

    def __init__(
        self, model: SecondOrderModel, *, width: int = 600, height: int = 400, fps: float = 50
    ) -> None:
        self.model = model
        self.width, self.height, self.fps = int(width), int(height), fps
        self.canvas = _Canvas(self.width, self.height)
        span = (model.wheelbase if model.wheelbase > 0 else 1.0) + 3.5
        self.ppm = self.width / span  # pixels per metre
        self.ground_row = 0.75 * self.height
        self._window: Any = None
        self._clock: Any = None
        self._track_of: Any = None
        self._track: tuple[np.ndarray, np.ndarray] = (np.zeros(2), np.zeros(2))
        a = self._axle_offsets()
        self.axles = a  # distance of each drawn axle behind the front axle [m]

    def _axle_offsets(self) -> np.ndarray:
        if self.model.name == "quarter":
            return np.array([0.0])
        return np.array([0.0, self.model.wheelbase])

    # ------------------------------------------------------------------ geometry
    def _vertical(self, x: np.ndarray) -> tuple[np.ndarray, Any]:
        """Drawn wheels' displacements and a function of body position → body displacement [m]."""
        m = self.model
        n = m.n_dof
        z = np.asarray(x[:n], float)
        if m.name == "full":
            heave, roll, pitch = z[4], z[5], z[6]
            h = m.track / 2
            a = -m.T[0, 2]  # CG behind the front axle [m]
            wheels = z[[0, 2]]  # LF, LR

            def body(u: np.ndarray) -> np.ndarray:  # u: distance behind the front axle [m]
                return heave + h * roll - (a - u) * pitch

        elif m.name == "half":
            heave, pitch = z[2], z[3]
            T = m.T
            a = -T[0, 1]
            wheels = z[[0, 1]]

            def body(u: np.ndarray) -> np.ndarray:
                return heave - (a - u) * pitch

        else:
            wheels = z[[0]]
            zs = z[1]

            def body(u: np.ndarray) -> np.ndarray:
                return np.full_like(np.asarray(u, float), zs)

        return wheels, body

    def draw(self, x: np.ndarray, episode: Any, time: float, duration: float) -> np.ndarray:
        """Frame for state ``x`` at ``time`` [s] of an episode of ``duration`` [s] (an
        :class:`~road_env.envs.plant.Episode`: its speed, class, road grid)."""
        cv = self.canvas
        cv.clear(SKY)
        W, ppm = self.width, self.ppm
        s_front = episode.speed * time
        wb = self.model.wheelbase
        s_mid = s_front - 0.5 * wb
        scale = exaggeration(episode.gd_n0)
        if self._track_of is not episode:
            self._track_of, self._track = episode, episode.left_track()
        s_road, z_road = self._track

        def road_at(s: np.ndarray | float) -> np.ndarray:
            return np.interp(s, s_road, z_road)  # held flat beyond the episode's ends

        s_wheels = s_front - self.axles
        ref = float(road_at(s_wheels).mean())

        def row(y_m: np.ndarray | float) -> np.ndarray | float:
            return self.ground_row - np.asarray(y_m) * ppm

        def col(s: np.ndarray | float) -> np.ndarray | float:
            return W / 2 + (np.asarray(s) - s_mid) * ppm

        # Ground and road surface (one road sample per pixel column).
        s_cols = s_mid + (np.arange(W) + 0.5 - W / 2) / ppm
        surface = row(scale * (road_at(s_cols) - ref))
        below = cv.rows >= surface[None, :]
        cv.img[below] = GROUND
        band = below & (cv.rows < surface[None, :] + 6)
        cv.img[band] = ASPHALT
        for s_tick in np.arange(math.ceil(s_cols[0]), s_cols[-1], 1.0):  # a mark every metre scrolls by
            c = col(s_tick)
            r = row(scale * (road_at(s_tick) - ref))
            cv.line((c, r + 8), (c, r + 16), 2, TICK)

        wheels, body = self._vertical(x)
        R = WHEEL_RADIUS
        centers = [(col(s), row(R + scale * (z - ref))) for s, z in zip(s_wheels, wheels, strict=True)]

        # Body: a slab through the body corners, and a cabin on top.
        if self.model.name == "quarter":
            u_front, u_rear = -0.55, 0.55
        else:
            u_front, u_rear = -0.85, wb + 0.75
        us = np.array([u_front, u_rear])
        floor = BODY_FLOOR + scale * (body(us) - ref)
        s_ends = s_front - us
        p_floor = [(col(s), row(y)) for s, y in zip(s_ends, floor, strict=True)]
        p_roof = [(col(s), row(y + BODY_HEIGHT)) for s, y in zip(s_ends, floor, strict=True)]

        for cx, cy in centers:
            cv.circle(cx, cy, R * ppm, TIRE)
            cv.circle(cx, cy, 0.45 * R * ppm, HUB)

        # Suspension: spring (zig-zag) and damper from each hub to the body above it.
        for (cx, cy), u in zip(centers, self.axles, strict=True):
            top = row(BODY_FLOOR + scale * (float(body(np.array(u))) - ref))
            y0, y1 = cy, top
            zz = np.linspace(y0, y1, 12)
            xs = cx - 9 + np.array([0, -7, 7, -7, 7, -7, 7, -7, 7, -7, 7, 0])
            cv.polyline(np.column_stack([xs, zz]), 3, SPRING)
            mid = 0.5 * (y0 + y1)
            cv.line((cx + 11, y0), (cx + 11, mid + 4), 4, DAMPER)
            cv.line((cx + 11, mid + 8), (cx + 11, y1), 9, DAMPER)

        cv.polygon(np.array([p_floor[0], p_floor[1], p_roof[1], p_roof[0]]), BODY)
        if self.model.name != "quarter":
            f = lambda t: tuple(np.add(p_roof[0], np.multiply(t, np.subtract(p_roof[1], p_roof[0]))))  # noqa: E731
            lift = CABIN_HEIGHT * ppm
            a0, a1, a2, a3 = f(0.12), f(0.32), f(0.72), f(0.86)
            cv.polygon(np.array([a0, (a1[0], a1[1] - lift), (a2[0], a2[1] - lift), a3]), CABIN)

        # Progress bar: fraction of the episode elapsed.
        frac = min(max(time / duration, 0.0), 1.0) if duration > 0 else 0.0
        cv.img[6:12, 8 : 8 + int(frac * (W - 16))] = BAR
        return cv.img.copy()

    # ------------------------------------------------------------------ human mode
    def show(self, frame: np.ndarray) -> None:
        """Show ``frame`` in a pygame window (opened on first use), at most ``fps`` frames per second."""
        try:
            import pygame
        except ImportError as e:
            raise DependencyNotInstalled(
                'render_mode="human" needs pygame: run `pip install road-env[render]` '
                '("rgb_array" needs nothing extra)'
            ) from e
        if self._window is None:
            pygame.init()
            pygame.display.init()
            pygame.display.set_caption("road_env")
            self._window = pygame.display.set_mode((self.width, self.height))
            self._clock = pygame.time.Clock()
        surf = pygame.surfarray.make_surface(np.transpose(frame, (1, 0, 2)))
        self._window.blit(surf, (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.fps)

    def close(self) -> None:
        """Close the window (if one is open); safe to call repeatedly."""
        if self._window is not None:
            import pygame

            pygame.display.quit()
            pygame.quit()
            self._window = None
            self._clock = None
