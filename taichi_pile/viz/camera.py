"""Where the renderer looks: the Camera (world box -> pixels) and the View that stays fixed
for a whole movie (camera, colour ranges, force scale), with the policy that frames a run.

RenderError lives here, at the bottom of the renderer's modules, since every one of them
(this one included) reports bad input with it.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..io.rundir import Run
from ..io.snapshot import Snapshot


BACKGROUND_GAP = (60, 60, 60)  # between the panels of runs side by side


class RenderError(ValueError):
    """Bad input to the renderer or a movie writer; the message names the argument or file."""


class MovieError(RenderError):
    """A movie or still cannot be written: bad argument, path or extension (a ValueError)."""


def default_height(width: int) -> int:
    """16:9, rounded to an even number (H.264 wants even sizes)."""
    return max(2, int(round(width * 9 / 16 / 2)) * 2)


@dataclass(frozen=True)
class Camera:
    """World rectangle [x0, x1] x [y0, y1] (m) shown on width x height pixels, equal scale."""

    x0: float
    y0: float
    x1: float
    y1: float
    width: int
    height: int

    @property
    def scale(self) -> float:
        """Pixels per metre."""
        return self.width / (self.x1 - self.x0)

    def to_pixels(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (x right, y down; pixel k spans [k, k+1]) of world points."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        s = self.scale
        return (xy[:, 0] - self.x0) * s, (self.y1 - xy[:, 1]) * s

    @classmethod
    def framing(cls, lo: Sequence[float], hi: Sequence[float], width: int, height: int | None = None,
                pad: float = 0.06, floor: bool = True) -> "Camera":
        """The camera that shows the box lo..hi (m) and the floor, padded, at width x height.

        The floor (y = 0) is always in view with a band below it; extra room from the aspect
        ratio goes to the sides (centred) or to the top, so the floor stays near the bottom.
        floor=False (a run without the floor): the box alone, the same margins.
        """
        width = int(width)
        height = default_height(width) if height is None else int(height)
        if width < 16 or height < 16:
            raise RenderError(f"width/height: must be at least 16 pixels; got {width} x {height}")
        bx0, by0 = float(lo[0]), min(0.0, float(lo[1])) if floor else float(lo[1])
        bx1, by1 = float(hi[0]), max(float(hi[1]), by0 + 1e-3)
        if not bx1 > bx0:
            bx0, bx1 = bx0 - 0.5e-3, bx1 + 0.5e-3
        size = max(bx1 - bx0, by1 - by0)
        p = pad * size
        x0, x1 = bx0 - p, bx1 + p
        y0, y1 = by0 - 0.8 * p, by1 + 1.6 * p  # the floor band below, room for text above
        aspect = width / height
        if (x1 - x0) / (y1 - y0) < aspect:
            extra = (y1 - y0) * aspect - (x1 - x0)
            x0, x1 = x0 - extra / 2, x1 + extra / 2
        else:
            y1 = y0 + (x1 - x0) / aspect
        return cls(x0, y0, x1, y1, width, height)

    @classmethod
    def fit(cls, box: Sequence[float], width: int, height: int) -> "Camera":
        """The camera that shows the world box (x0, y0, x1, y1) exactly, centred, widened
        along one axis to the frame's aspect."""
        x0, y0, x1, y1 = (float(v) for v in box)
        if not (x1 > x0 and y1 > y0):
            raise RenderError(f"camera: a box X0,Y0,X1,Y1 needs X1 > X0 and Y1 > Y0; got {tuple(box)}")
        aspect = width / height
        if (x1 - x0) / (y1 - y0) < aspect:
            extra = (y1 - y0) * aspect - (x1 - x0)
            x0, x1 = x0 - extra / 2, x1 + extra / 2
        else:
            extra = (x1 - x0) / aspect - (y1 - y0)
            y0, y1 = y0 - extra / 2, y1 + extra / 2
        return cls(x0, y0, x1, y1, int(width), int(height))

    def widened(self, half_width: float, centre_x: float) -> "Camera":
        """This camera with its floor row kept and its width set to 2 * half_width (m) about
        centre_x; the height follows from the aspect. A camera that does not show y = 0 keeps
        its vertical centre instead."""
        aspect = self.width / self.height
        scale = 2 * half_width / (self.x1 - self.x0)
        if self.y0 < 0.0 < self.y1:
            y0 = self.y0 * scale  # the floor band below y = 0 scales with the frame
        else:
            y0 = 0.5 * (self.y0 + self.y1) - half_width / aspect
        return Camera(centre_x - half_width, y0, centre_x + half_width, y0 + 2 * half_width / aspect,
                      self.width, self.height)


REFERENCE_FRAMES = ("lab", "drum")


def _rotate(xy: np.ndarray, c: float, s: float) -> np.ndarray:
    """Points (..., 2) turned counter-clockwise by the angle of cosine c and sine s."""
    x, y = xy[..., 0], xy[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


@dataclass(frozen=True)
class DrumFrame:
    """The frame that turns with a drum of centre `centre` (m) at `omega` (rad/s, counter-
    clockwise): at time t a point x of the lab is drawn at centre + R(-omega t)(x - centre),
    so the drum's walls stand where they are at t = 0. Velocities are the drum frame's,
    R(-omega t)(v - omega e_z x (x - centre)), and disc angles and spins are less the drum's."""

    centre: tuple[float, float]
    omega: float

    def points(self, xy, t: float) -> np.ndarray:
        """Lab points (..., 2) at time t in the drum's frame."""
        a = -self.omega * float(t)
        c = np.asarray(self.centre, np.float64)
        return _rotate(np.asarray(xy, np.float64) - c, math.cos(a), math.sin(a)) + c

    def apply(self, snap: Snapshot) -> Snapshot:
        """The snapshot as seen in the drum's frame (the floor, which turns in it, left out)."""
        t = float(snap.time)
        a = -self.omega * t
        cs, sn = math.cos(a), math.sin(a)
        c = np.asarray(self.centre, np.float64)
        rel = np.asarray(snap.position, np.float64) - c
        spin = self.omega * np.stack([-rel[:, 1], rel[:, 0]], axis=1)
        walls = np.asarray(snap.walls, np.float64).reshape(-1, 2, 2)
        return dataclasses.replace(
            snap, position=_rotate(rel, cs, sn) + c,
            velocity=_rotate(np.asarray(snap.velocity, np.float64) - spin, cs, sn),
            angle=np.asarray(snap.angle) + a, omega=np.asarray(snap.omega) - self.omega,
            walls=(_rotate(walls - c, cs, sn) + c).reshape(-1, 4), floor=False)


def check_reference_frame(reference_frame) -> str:
    if reference_frame not in REFERENCE_FRAMES:
        raise RenderError(f"reference_frame: must be one of {', '.join(map(repr, REFERENCE_FRAMES))}; "
                          f"got {reference_frame!r}")
    return reference_frame


def drum_frame(reference_frame, config=None, drum=None, where: str = "the run") -> DrumFrame | None:
    """The DrumFrame of reference_frame="drum" (None for "lab"): `drum` = ((cx, cy), omega) if
    given, else the configuration's container of kind "drum" (its centre and omega)."""
    if check_reference_frame(reference_frame) == "lab":
        return None
    if drum is None:
        container = getattr(config, "container", None)
        kind = getattr(container, "kind", "none")
        if config is None or kind != "drum":
            why = "has no readable configuration" if config is None else f"has container kind {kind!r}"
            raise RenderError(f"reference_frame: 'drum' needs a drum (container.kind = \"drum\", or "
                              f"drum=((cx, cy), omega)); {where} {why}")
        # an unset centre is the drop point's (config/containers.py: Container.drum_centre)
        drum = (container.drum_centre(config.deposition.drop_point), container.omega)
    try:
        (cx, cy), omega = drum
        frame = DrumFrame((float(cx), float(cy)), float(omega))
    except (TypeError, ValueError):
        raise RenderError(f"drum: must be ((cx, cy), omega) in m and rad/s; got {drum!r}") from None
    if not all(map(math.isfinite, (*frame.centre, frame.omega))):
        raise RenderError(f"drum: must be finite; got {drum!r}")
    return frame


@dataclass(frozen=True)
class DrumMark:
    """A mark fixed to a turning drum's rim, so that a movie shows the drum turn (a polygon of
    many sides looks the same at every angle): the start point of wall `wall` of each
    snapshot, the vertex of the drum's first side, drawn as a short radial tick across the rim
    about `centre` (the drum's centre, m, in the lab).

    The point is read from the snapshot's walls, which hold every wall where the engine put it
    at the snapshot's time (engine/walls.py: turned by omega (t - t0) counter-clockwise about
    the centre, t0 the time the drum was added, a negative omega clockwise), so that the mark
    turns exactly as the drum did in the run, whatever its start time and sense of turning."""

    centre: tuple[float, float]
    wall: int

    @classmethod
    def of(cls, config) -> "DrumMark | None":
        """The mark of a configuration's container of kind "drum" with omega != 0 (its sides
        follow cfg.walls in the simulation's wall order, config.all_walls), else None."""
        container = getattr(config, "container", None)
        if getattr(container, "kind", "none") != "drum" or not getattr(container, "omega", 0.0):
            return None
        centre = container.drum_centre(config.deposition.drop_point)
        return cls((float(centre[0]), float(centre[1])), len(getattr(config, "walls", ())))

    def point(self, snap: Snapshot) -> np.ndarray | None:
        """Where the mark is in the snapshot (m), or None if it has no such wall present."""
        if self.wall >= len(snap.walls) or not snap.wall_active[self.wall]:
            return None
        return np.asarray(snap.walls[self.wall, :2], np.float64)


def wall_box(snaps: Sequence[Snapshot]) -> tuple[np.ndarray, np.ndarray] | None:
    """Low and high corners (m) of the walls present in any of the snapshots, or None."""
    pts = [s.walls[s.wall_active].reshape(-1, 2) for s in snaps if len(s.walls)]
    pts = [p for p in pts if len(p)]
    if not pts:
        return None
    p = np.concatenate(pts)
    return p.min(axis=0), p.max(axis=0)


def contact_ends(snap: Snapshot, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(M, 2) the far end (m) of the contact lines from discs i to partners j: disc j's centre
    (j >= 0), the floor point below disc i (j = -1), the closest point of wall -2 - j (j <= -2)."""
    a = snap.position[i] if len(i) else np.zeros((0, 2))
    b = np.where((j >= 0)[:, None], snap.position[np.maximum(j, 0)] if len(j) else a,
                 np.stack([a[:, 0], np.zeros(len(a))], axis=1))
    on_wall = j <= -2
    if on_wall.any():
        seg = np.asarray(snap.walls)[-2 - j[on_wall]]
        wa, u = seg[:, :2], seg[:, 2:] - seg[:, :2]
        len2 = np.sum(u * u, axis=1)
        t = np.clip(np.sum((a[on_wall] - wa) * u, axis=1) / np.where(len2 > 0, len2, 1.0), 0.0, 1.0)
        b[on_wall] = wa + t[:, None] * u
    return b


def drawn_contacts(snap: Snapshot, j: np.ndarray) -> np.ndarray:
    """Which contacts have a partner in the picture: a disc, the floor (when the snapshot has
    it) or one of its walls."""
    j = np.asarray(j)
    return (j >= 0) | ((j == -1) & bool(snap.floor)) | ((j <= -2) & (-2 - j < len(snap.walls)))


def _union(lo, hi, box) -> tuple[np.ndarray, np.ndarray]:
    if box is None:
        return lo, hi
    return np.minimum(lo, box[0]), np.maximum(hi, box[1])


CAMERA_MODES = ("pile", "all", "grow")
PILE_PAD = 0.04  # camera="pile": margin round the final pile, a fraction of its size


def check_camera(camera) -> "str | tuple[float, float, float, float]":
    """'pile', 'all', a box (x0, y0, x1, y1) in metres, or the text 'X0,Y0,X1,Y1'."""
    if isinstance(camera, str) and camera in CAMERA_MODES:
        return camera
    try:
        box = camera.split(",") if isinstance(camera, str) else list(camera)
        box = tuple(float(v) for v in box)
    except (TypeError, ValueError):
        box = ()
    if len(box) != 4 or not all(math.isfinite(v) for v in box):
        raise RenderError(f"camera: must be 'pile', 'all', 'grow' or a box X0,Y0,X1,Y1 (m); got {camera!r}")
    if not (box[2] > box[0] and box[3] > box[1]):
        raise RenderError(f"camera: a box X0,Y0,X1,Y1 needs X1 > X0 and Y1 > Y0; got {camera!r}")
    return box


@dataclass(frozen=True)
class Inset:
    """A small second camera drawn into the frame at pixel (left, top), with a mark at the
    height `main_top` (m): the top edge of the main camera."""

    camera: Camera
    left: int
    top: int
    main_top: float


def drop_column_inset(main: Camera, drop_x: float, drop_h: float, radius: float) -> Inset | None:
    """The inset showing the floor up to the drop point at a smaller scale, below the time
    stamp at the top left; None when the main camera already shows the drop point."""
    if main.y1 >= drop_h + radius:
        return None
    height = max(16, int(0.46 * main.height))
    top_world = drop_h + 3 * radius
    bottom_world = -0.04 * top_world
    scale = height / (top_world - bottom_world)
    width = max(16, int(0.34 * height))
    half = 0.5 * width / scale
    cam = Camera(drop_x - half, bottom_world, drop_x + half, top_world, width, height)
    fs = max(9, int(round(main.height / 36)))
    return Inset(cam, fs, int(3.6 * fs), main.y1)


def pile_box(snap: Snapshot) -> tuple[np.ndarray, np.ndarray]:
    """Low and high corners (m) of the discs of the pile (analysis.pile.pile_mask; every disc
    when it finds none): a disc that bounced away does not stretch the frame."""
    from ..analysis.pile import pile_mask

    keep = pile_mask(snap) if snap.n_discs > 1 else np.ones(snap.n_discs, bool)
    if not keep.any():
        keep = np.ones(snap.n_discs, bool)
    p, r = snap.position[keep], snap.radius[keep, None]
    return (p - r).min(axis=0), (p + r).max(axis=0)


class FollowCamera:
    """A camera that grows with the pile: at each frame it holds the final positions of the
    discs dropped so far, padded, but its width grows by at most `rate` of itself a frame and
    never shrinks, so the picture moves by a pixel or two between frames and never jumps.
    It starts at `start_diameters` mean disc diameters wide and ends at most at `final`."""

    def __init__(self, final: Camera, final_snap: Snapshot, rate: float = 0.004,
                 start_diameters: float = 12.0):
        self.final = final
        self.rate = rate
        self.centre = 0.5 * (final.x0 + final.x1)
        if final_snap.n_discs:
            x, r = final_snap.position[:, 0], final_snap.radius
            self.reach = np.maximum.accumulate(np.abs(x - self.centre) + r)  # after k + 1 discs
            start = 0.5 * start_diameters * 2 * float(np.mean(r))
        else:
            self.reach, start = np.zeros(1), 0.5 * (final.x1 - final.x0)
        self.final_half = 0.5 * (final.x1 - final.x0)
        self.pad = self.final_half / max(float(self.reach[-1]), 1e-12)  # the final frame's margin
        walls = wall_box([final_snap])  # the walls are in every frame, from the first
        self.least = 0.0 if walls is None else \
            self.pad * float(np.max(np.abs(np.concatenate(walls)[::2] - self.centre)))
        self.half = min(max(start, self.least), self.final_half)

    def step(self, n_discs: int) -> float:
        """The half width (m) of the next frame, which holds n_discs discs."""
        k = min(max(n_discs, 1), len(self.reach)) - 1
        target = min(max(self.pad * float(self.reach[k]), self.least), self.final_half)
        self.half = min(max(self.half, min(target, self.half * (1 + self.rate))), self.final_half)
        return self.half

    def camera(self, half: float) -> Camera:
        return self.final.widened(half, self.centre)


class GrowCamera:
    """camera="grow": a camera decided by the frames shown so far, never by later ones, so a
    movie can be drawn while its run steps (viz/live_movie.py) and drawn again afterwards
    frame for frame alike. At each frame it frames the box that holds every disc of the pile
    (analysis.pile.pile_mask; discs in flight not) in this frame and in every frame before, the walls of those frames and a least
    box of GROW_LEAST mean diameters wide on the floor under the drop point, padded as
    camera="pile" pads; the box never shrinks. Discs in flight enter from the top edge and an
    inset shows the drop column, as with camera="pile"."""

    def __init__(self, view: "View", config):
        dep = config.deposition
        self.view, self.config = view, config
        self.drop = (float(dep.drop_point[0]), float(dep.drop_point[1]), dep.diameters.largest / 2)
        half = 0.5 * GROW_LEAST * 0.5 * (dep.diameters.smallest + dep.diameters.largest)
        self.lo = np.array([self.drop[0] - half, 0.0])
        self.hi = np.array([self.drop[0] + half, 2.0 * half / GROW_LEAST])

    def view_for(self, snap: Snapshot) -> "View":
        """The View of this frame (the frames must come in their order; a frame shown twice
        changes nothing)."""
        from ..analysis.pile import pile_mask

        keep = pile_mask(snap) if snap.n_discs else np.zeros(0, bool)
        if keep.any():  # none while the first discs are in flight: they do not stretch the frame
            p, r = snap.position[keep], snap.radius[keep, None]
            self.lo, self.hi = np.minimum(self.lo, (p - r).min(axis=0)), np.maximum(self.hi, (p + r).max(axis=0))
        walls = wall_box([snap])
        if walls is not None:
            self.lo, self.hi = np.minimum(self.lo, walls[0]), np.maximum(self.hi, walls[1])
        old = self.view.camera
        cam = Camera.framing(self.lo, self.hi, old.width, old.height, pad=PILE_PAD, floor=snap.floor)
        return dataclasses.replace(self.view, camera=cam, inset=drop_column_inset(cam, *self.drop))


GROW_LEAST = 12.0  # camera="grow": the least width framed, in mean disc diameters


@dataclass(frozen=True)
class View:
    """Everything fixed for a whole movie: camera, colour ranges, force scale, rotation.

    n_order: discs in the whole run (drop order k maps to k / (n_order - 1)); speed_max (m/s),
    radius_range (m), displacement_range (m per frame, log scale), force_scale (N at full line
    width; larger forces saturate), rotation: draw a radius line on each disc. reference: the
    DrumFrame every frame is drawn in (None: the lab).
    """

    camera: Camera
    n_order: int
    speed_max: float
    radius_range: tuple[float, float]
    displacement_range: tuple[float, float]
    force_scale: float
    rotation: bool = False
    inset: Inset | None = None
    events: object = None  # an EventTrack (viz.eventtrack) for colour_by="event" and events=True
    reference: DrumFrame | None = None
    # the displacement colour bar's title: a still of the whole run (viz/report.py) measures
    # from another reference than the frame before
    displacement_label: str = "moved (mm/frame, log)"
    # the configuration's gravity (m/s^2); an arrow shows it when it is not straight down
    gravity: tuple[float, float] | None = None
    # the mark on a turning drum's rim (the configuration's drum with omega != 0), or None
    drum_mark: DrumMark | None = None
    # colour_by="species": each species' colour, "#rrggbb" (the configuration's; None: a palette)
    species_colours: tuple[str, ...] | None = None

    @classmethod
    def for_snapshots(cls, final: Snapshot, width: int = 1280, height: int | None = None,
                      config=None, extra: Sequence[Snapshot] = (), force_scale: float | None = None,
                      show_rotation: bool | None = None, wall_frames: Sequence[Snapshot] = (),
                      reference: DrumFrame | None = None) -> "View":
        """The view of a run whose last state is `final`.

        The camera frames the final pile, the drop point of `config` (if given; with
        release = "fill" nothing is released there, and the fill region's top sets the speed
        range instead of the drop height), every disc
        of the snapshots in `extra` and every wall present in final, extra or `wall_frames`.
        Without a config, speed_max is the largest speed seen in final and extra.
        reference: a DrumFrame to draw in (the snapshots are framed as seen in it; the drop
        point, which turns in it, is not framed).
        """
        snaps = [final, *extra]
        if reference is not None:
            snaps = [reference.apply(s) for s in snaps]
            wall_frames = [reference.apply(s) for s in wall_frames]
        los, his = [], []
        for s in snaps:
            if s.n_discs:
                los.append((s.position - s.radius[:, None]).min(axis=0))
                his.append((s.position + s.radius[:, None]).max(axis=0))
        r_all = final.radius if final.n_discs else np.array([0.01])
        r_lo, r_hi = float(r_all.min()), float(r_all.max())
        speed_max = 0.0
        n_order = max(final.n_discs, 1)
        rotation = any(np.any(s.angle != 0) or np.any(s.omega != 0) for s in snaps)
        walls = wall_box([*snaps, *wall_frames])
        if walls is not None:
            los.append(walls[0])
            his.append(walls[1])
        if config is not None:
            dep = config.deposition
            x0, h0 = dep.drop_point
            r_cfg = dep.diameters.largest / 2
            fill = dep.release == "fill"
            if fill:  # no release point: the discs start in the container's fill region, at most this high
                h0 = float(config.container.fill_region(dep.drop_point)[:, 1].max())
            if reference is None and not fill:  # the release points: the drop point, or a line's or sieve's ends
                xs = [x for x, _ in dep.release_points()]
                los.append((min(xs) - r_cfg - dep.jitter, 0.0))
                his.append((max(xs) + r_cfg + dep.jitter, h0 + r_cfg))
            r_lo, r_hi = dep.diameters.smallest / 2, dep.diameters.largest / 2
            g = math.hypot(*config.gravity)
            speed_max = math.sqrt(2.0 * g * max(h0, 1e-6))
            n_order = max(dep.n_discs, n_order)
            rotation = bool(config.rotation)
        if not los:
            los, his = [(-0.5, 0.0)], [(0.5, 1.0)]
        lo, hi = np.min(np.array(los), axis=0), np.max(np.array(his), axis=0)
        if speed_max <= 0:
            v = [np.linalg.norm(s.velocity, axis=1).max() for s in snaps if s.n_discs]
            speed_max = max(v, default=0.0) or 1.0
        if force_scale is None:
            fn = final.contacts.normal_force
            force_scale = float(np.max(fn)) if len(fn) and np.max(fn) > 0 else 1.0
        if not force_scale > 0:
            raise RenderError(f"force_scale: must be a positive number (N); got {force_scale!r}")
        if show_rotation is not None:
            rotation = bool(show_rotation)
        diameter = 2.0 * float(np.mean(r_all))
        cam = Camera.framing(lo, hi, width, height, floor=snaps[0].floor)
        gravity = None if config is None else tuple(float(v) for v in config.gravity)
        return cls(cam, int(n_order), float(speed_max), (r_lo, max(r_hi, r_lo * (1 + 1e-9))),
                   (1e-3 * diameter, diameter), float(force_scale), rotation, reference=reference,
                   gravity=gravity, drum_mark=None if config is None else DrumMark.of(config),
                   species_colours=None if config is None else config.species_colours)

    @classmethod
    def for_config(cls, config, width: int = 1280, height: int | None = None, n_order: int | None = None,
                   show_rotation: bool | None = None, force_scale: float | None = None) -> "View":
        """The View of camera="grow" from the configuration alone, so that it is known before
        the run steps: colour ranges as View.for_snapshots takes them from a config, the
        displacement scale from the mean of the diameters the run will drop (release_plan),
        n_order: the discs of the whole run (default: the rough bed's and deposition.n_discs).
        force_scale (N): default 1 (a movie drawn while the run steps shows no forces; the
        one drawn afterwards passes the final state's). The camera is GrowCamera's first."""
        from ..config.deposition import release_plan

        dep = config.deposition
        n = len(config.glued_discs[1]) + dep.n_discs if n_order is None else int(n_order)
        diameters = release_plan(config)[0]
        diameter = float(np.mean(diameters)) if len(diameters) else dep.diameters.largest
        r_lo, r_hi = dep.diameters.smallest / 2, dep.diameters.largest / 2
        g = math.hypot(*config.gravity)
        rotation = bool(config.rotation) if show_rotation is None else bool(show_rotation)
        scale = 1.0 if force_scale is None else float(force_scale)
        if not scale > 0:
            raise RenderError(f"force_scale: must be a positive number (N); got {force_scale!r}")
        view = cls(Camera.framing((0.0, 0.0), (1.0, 1.0), width, height), max(n, 1),
                   float(math.sqrt(2.0 * g * max(dep.drop_point[1], 1e-6))),
                   (r_lo, max(r_hi, r_lo * (1 + 1e-9))), (1e-3 * diameter, diameter), scale, rotation,
                   gravity=tuple(float(v) for v in config.gravity), drum_mark=DrumMark.of(config),
                   species_colours=config.species_colours)
        return view

    @classmethod
    def for_run(cls, run_or_snapshots, width: int = 1280, height: int | None = None,
                force_scale: float | None = None, show_rotation: bool | None = None,
                camera="pile", reference_frame: str = "lab", drum=None) -> "View":
        """The fixed view of a taichi_pile.io.rundir.Run (final state + config's drop point)
        or of a list of Snapshot (every disc of every frame).

        camera: "pile" (default) frames the final pile, padded, so that it fills most of the
        frame's width; discs in flight enter from the top edge and an inset at the top left
        shows the drop column at a smaller scale. "all" frames the pile and the drop point.
        A box (x0, y0, x1, y1) in metres (or "X0,Y0,X1,Y1") shows that box. Colour and force
        scales do not depend on the camera. "pile" and "all" hold every wall of the first and
        last frames (a silo or drum is in the picture however few discs it holds).
        reference_frame: "lab" (default) or "drum": every frame turned by -omega t about the
        drum's centre, so the drum stands still; `drum` = ((cx, cy), omega) (default: the run
        configuration's container of kind "drum"; a list of snapshots needs it).
        """
        camera = check_camera(camera)
        check_reference_frame(reference_frame)
        config = None
        if isinstance(run_or_snapshots, Run):
            run = run_or_snapshots
            try:
                with warnings.catch_warnings():  # the run's dt warnings are not the movie's business
                    warnings.simplefilter("ignore")
                    config = run.config
            except Exception:  # a run written without a readable config: frame the frames
                config = None
            extra = [] if config is not None or len(run.snapshots) == 0 else [run.snapshots[0]]
            final = run.final
            # the walls of the first frame too: a gate opened or a wall moved since
            wall_frames = [run.snapshots[0]] if len(final.walls) and len(run.snapshots) else []
            reference = drum_frame(reference_frame, config, drum, str(run.path))
            view = cls.for_snapshots(final, width, height, config, extra, force_scale, show_rotation,
                                     wall_frames, reference)
        else:
            snaps = list(run_or_snapshots)
            if not snaps:
                raise RenderError("run_or_snapshots: no snapshots to show")
            final = snaps[-1]
            wall_frames = snaps[:-1]
            reference = drum_frame(reference_frame, None, drum, "a list of snapshots")
            view = cls.for_snapshots(final, width, height, None, snaps[:-1], force_scale, show_rotation,
                                     (), reference)
        all_cam = view.camera
        if camera == "all":
            return view
        if camera == "pile":
            if not final.n_discs:
                return view
            seen = [f if reference is None else reference.apply(f) for f in (final, *wall_frames)]
            lo, hi = _union(*pile_box(seen[0]), wall_box(seen))
            cam = Camera.framing(lo, hi, all_cam.width, all_cam.height, pad=PILE_PAD, floor=seen[0].floor)
        else:
            cam = Camera.fit(camera, all_cam.width, all_cam.height)
        inset = None
        if config is not None and reference is None:
            dep = config.deposition
            inset = drop_column_inset(cam, dep.drop_point[0], dep.drop_point[1], dep.diameters.largest / 2)
        return dataclasses.replace(view, camera=cam, inset=inset)

    @classmethod
    def for_pile(cls, run, width: int = 1280, force_scale: float | None = None,
                 show_rotation: bool | None = None, reference_frame: str = "lab", drum=None) -> "View":
        """A view of a Run's final pile alone (not the drop point) and its walls, with a height
        that fits their aspect plus room for the time stamp and colour bar: for stills, where
        the movie's view (which holds the drop point 3 m up) leaves the pile small. Colour and
        size scales are the movie's; reference_frame and drum as in for_run."""
        movie = cls.for_run(run, width, None, force_scale, show_rotation,
                            reference_frame=reference_frame, drum=drum)
        final = run.final
        snap = final if movie.reference is None else movie.reference.apply(final)
        walls = wall_box([snap])
        if snap.n_discs:
            lo = (snap.position - snap.radius[:, None]).min(axis=0)
            hi = (snap.position + snap.radius[:, None]).max(axis=0)
            lo, hi = _union(lo, hi, walls)
        else:
            lo, hi = walls or (np.array([-0.5, 0.0]), np.array([0.5, 1.0]))
        w, h = max(hi[0] - lo[0], 1e-9), hi[1] - (min(lo[1], 0.0) if snap.floor else lo[1])
        height = int(2 * math.ceil(width * (1.45 * h + 0.05 * w) / (1.12 * w) / 2))
        view = cls.for_snapshots(final, width, max(height, 2), None, (), force_scale, show_rotation,
                                 (), movie.reference)
        return dataclasses.replace(view, n_order=movie.n_order, radius_range=movie.radius_range,
                                   speed_max=movie.speed_max, drum_mark=movie.drum_mark,
                                   species_colours=movie.species_colours)
