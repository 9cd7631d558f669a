"""Top-view rendering of one swarm to an RGB array, and a headless-safe pygame window.

The frame follows the formation: target slots (light squares), holes (red squares),
communication links (grey lines), UAVs coloured by altitude (blue = 20 m below the nominal
altitude, green at it, red = 20 m above) and strikes (black crosses on the slots the
struck UAVs held, which move with the formation, until the strike's holes are restored),
active jamming zones (purple circles; their links are cut, so no grey line crosses them). A
caption gives the time, holes, coverage and alive UAVs; a legend row explains the symbols.
"""

from __future__ import annotations

import os

import numpy as np

from swarm_env.envs.glyphs import GLYPH_HEIGHT, draw_text, text_width
from swarm_env.validation import is_integer

WHITE = np.array([255, 255, 255], dtype=np.uint8)
SLOT = np.array([225, 232, 240], dtype=np.uint8)
HOLE = np.array([235, 80, 80], dtype=np.uint8)
LINK = np.array([150, 150, 150], dtype=np.uint8)
STRIKE = np.array([20, 20, 20], dtype=np.uint8)
TEXT = np.array([30, 30, 30], dtype=np.uint8)
JAM = np.array([150, 60, 200], dtype=np.uint8)
STRIKE_MEMORY = 5.0  # seconds a strike stays drawn at least


MAX_RENDER_SIZE = 8192
"""Largest frame side in pixels: one 8192 x 8192 RGB frame takes 192 MiB."""


def check_render_size(render_size) -> int:
    """``render_size`` (pixels a side) as an int in [64, MAX_RENDER_SIZE]; ValueError naming
    ``render_size``, its range and the memory of one frame otherwise."""
    rule = f"an integer in [64, {MAX_RENDER_SIZE}] pixels"
    if not is_integer(render_size) or render_size < 64:
        raise ValueError(f"render_size must be {rule}, got {render_size!r}")
    if render_size > MAX_RENDER_SIZE:
        frame = 3 * int(render_size) ** 2 / 2 ** 30
        raise ValueError(f"render_size must be {rule}, got {render_size!r} (one frame would "
                         f"take {frame:,.1f} GiB)")
    return int(render_size)


def altitude_colour(dz: np.ndarray) -> np.ndarray:
    """RGB colour (..., 3) uint8 for altitude offsets dz (m): blue -20 m, green 0, red +20 m."""
    u = np.clip((np.asarray(dz) + 20.0) / 40.0, 0.0, 1.0)[..., None]
    low, mid, high = np.array([40, 90, 220]), np.array([40, 170, 80]), np.array([220, 60, 40])
    rgb = np.where(u < 0.5, low + (mid - low) * (2 * u), mid + (high - mid) * (2 * u - 1))
    return rgb.astype(np.uint8)


class _Canvas:
    def __init__(self, size: int, centre: np.ndarray, extent: float):
        self.img = np.empty((size, size, 3), dtype=np.uint8)
        self.img[:] = WHITE
        self.size = size
        self.scale = size / extent
        self.centre = centre

    def px(self, xy: np.ndarray) -> np.ndarray:
        """World (x, y) -> pixel (col, row), y pointing up."""
        d = (np.asarray(xy, dtype=float) - self.centre) * self.scale + self.size / 2
        return np.stack([d[..., 0], self.size - 1 - d[..., 1]], axis=-1)

    def rect(self, xy, half: float, colour) -> None:
        c = self.px(xy)
        h = half * self.scale
        c0, c1 = np.clip(np.rint([c[0] - h, c[0] + h]).astype(int), 0, self.size)
        r0, r1 = np.clip(np.rint([c[1] - h, c[1] + h]).astype(int), 0, self.size)
        self.img[r0:r1, c0:c1] = colour

    def line(self, a, b, colour) -> None:
        pa, pb = self.px(a), self.px(b)
        n = int(np.ceil(np.abs(pb - pa).max())) + 1
        pts = np.rint(pa + (pb - pa) * np.linspace(0, 1, n)[:, None]).astype(int)
        ok = (pts >= 0).all(axis=1) & (pts < self.size).all(axis=1)
        self.img[pts[ok, 1], pts[ok, 0]] = colour

    def disc(self, xy, radius_px: float, colour) -> None:
        c = self.px(xy)
        r = int(np.ceil(radius_px))
        rows = np.arange(int(c[1]) - r, int(c[1]) + r + 1)
        cols = np.arange(int(c[0]) - r, int(c[0]) + r + 1)
        rr, cc = np.meshgrid(rows, cols, indexing="ij")
        mask = ((rr - c[1]) ** 2 + (cc - c[0]) ** 2 <= radius_px ** 2)
        mask &= (rr >= 0) & (rr < self.size) & (cc >= 0) & (cc < self.size)
        self.img[rr[mask], cc[mask]] = colour

    def ring(self, xy, radius: float, colour) -> None:
        """A circle of ``radius`` m around world ``xy``, two pixels thick."""
        n = max(16, int(2 * np.pi * radius * self.scale))
        angle = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        for r in (radius, radius - 1.0 / self.scale):
            pts = np.rint(self.px(np.asarray(xy) + r * np.stack([np.cos(angle),
                                                                 np.sin(angle)], -1)))
            pts = pts.astype(int)
            ok = (pts >= 0).all(axis=1) & (pts < self.size).all(axis=1)
            self.img[pts[ok, 1], pts[ok, 0]] = colour

    def cross(self, xy, half_px: float, colour) -> None:
        d = half_px / self.scale
        for s in (1.0, -1.0):
            self.line(np.asarray(xy) + [-d, -s * d], np.asarray(xy) + [d, s * d], colour)


def render_swarm(engine, b: int = 0, size: int = 512) -> np.ndarray:
    """RGB top view (size, size, 3) uint8 of swarm ``b`` of a :class:`SwarmEngine`."""
    cfg = engine.config
    g = engine.geometry.swarm(b)
    extent = cfg.spacing * (max(cfg.rows, cfg.cols) + 2)
    canvas = _Canvas(size, g.origin + engine.offsets.mean(axis=0), extent)
    half = 0.45 * cfg.spacing
    for s in np.flatnonzero(g.target):
        canvas.rect(g.slot_world[s, :2], half, HOLE if g.holes[s] else SLOT)
    now = float(g.time)
    for zone in cfg.strikes.jamming:  # active jamming zones (StrikeConfig.jamming)
        if zone.time - 1e-9 <= now < zone.time + zone.duration - 1e-9:
            canvas.ring(np.array(zone.centre_at(now)), zone.radius, JAM)
    i, j = np.nonzero(np.triu(g.adjacency))
    for a, c in zip(i, j):
        canvas.line(g.pos[a, :2], g.pos[c, :2], LINK)
    colours = altitude_colour(g.pos[:, 2] - cfg.altitude)
    radius = max(2.0, 0.12 * cfg.spacing * canvas.scale)
    for k in np.flatnonzero(g.alive):
        canvas.disc(g.pos[k, :2], radius, colours[k])
    for rec in engine.strike_records(b):  # until restored, and STRIKE_MEMORY s at least
        if rec["reconfiguration_time"] is None or now - rec["time"] <= STRIKE_MEMORY:
            for slot in rec["slots"]:  # on the slot, which moves with the formation
                canvas.cross(g.slot_world[slot - 1, :2], 1.5 * radius, STRIKE)
    scale = max(1, size // 320)
    caption = (f"t = {now:5.1f} s   holes {int(g.holes.sum())}   coverage "
               f"{float(g.coverage):.3f}   alive {int(g.alive.sum())}/{g.alive.size}")
    draw_text(canvas.img, caption, 4 * scale, 4 * scale, TEXT, scale)
    _legend(canvas, scale, radius)
    return canvas.img


def _legend(canvas: _Canvas, scale: int, radius: float) -> None:
    """One row along the bottom: slot, hole, UAV (altitude colours), strike."""
    img, size = canvas.img, canvas.size
    y = size - (GLYPH_HEIGHT + 4) * scale
    box = GLYPH_HEIGHT * scale
    x = 4 * scale
    items = ((SLOT, "slot"), (HOLE, "hole"))
    for colour, label in items:
        img[y:y + box, x:x + box] = colour
        x += box + 3 * scale
        draw_text(img, label, x, y, TEXT, scale)
        x += text_width(label, scale) + 6 * scale
    for dz in (-20.0, 0.0, 20.0):
        img[y:y + box, x:x + box] = altitude_colour(dz)
        x += box + scale
    x += 2 * scale
    label = "UAV -20/0/+20 m"
    draw_text(img, label, x, y, TEXT, scale)
    x += text_width(label, scale) + 6 * scale
    d = 0.5 * box
    for s in (1, -1):  # a cross
        n = box
        rows = np.clip(np.rint(y + d + np.linspace(-d, d, n) * s).astype(int), 0, size - 1)
        cols = np.clip(np.rint(x + d + np.linspace(-d, d, n)).astype(int), 0, size - 1)
        img[rows, cols] = STRIKE
    x += box + 3 * scale
    draw_text(img, "strike", x, y, TEXT, scale)


class HumanWindow:
    """A pygame window showing frames; uses SDL's dummy driver when there is no display."""

    def __init__(self, size: int, fps: int):
        try:
            import pygame
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError("render_mode='human' needs pygame: pip install 'swarm-env[plot]'"
                              ) from exc
        if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        self._pygame = pygame
        pygame.init()
        self.screen = pygame.display.set_mode((size, size))
        pygame.display.set_caption("swarm-env")
        self.clock = pygame.time.Clock()
        self.fps = fps

    def show(self, frame: np.ndarray) -> None:
        """Blit an RGB frame and process window events."""
        pg = self._pygame
        pg.event.pump()
        surface = pg.surfarray.make_surface(np.transpose(frame, (1, 0, 2)))
        self.screen.blit(surface, (0, 0))
        pg.display.flip()
        self.clock.tick(self.fps)

    def close(self) -> None:
        """Close the window."""
        self._pygame.display.quit()
