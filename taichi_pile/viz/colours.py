"""What colour everything is: the fixed colours of a frame, the colour tables, and how each
colour mode of config.COLOUR_MODES colours the discs (and what its colour bar says).

config/numerics.py owns the list of mode names (the configuration validates output.colour_by against
it); this module owns how each is drawn, and refuses to import if the two disagree.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Callable, NamedTuple

import numpy as np

from ..analysis.stress import pressure, principal_stresses, stress
from ..config import COLOUR_MODES
from ..config.species import PALETTE
from ..io.snapshot import Snapshot
from .camera import RenderError, View

BACKGROUND = (250.0, 250.0, 247.0)
FLOOR = (150.0, 146.0, 138.0)
TEXT = (25, 25, 25)
FIXED_COLOUR = (74.0, 123.0, 183.0)
WALL = (52.0, 48.0, 44.0)  # wall segments, at every frame where they are
DRUM_MARK = (225.0, 30.0, 45.0)  # the tick on a turning drum's rim (render.drum_mark_segment)
FROZEN_DISC = (96.0, 96.0, 96.0)  # a glued (frozen) disc, whatever the colour mode
CONTACT_COLOURS = {  # contact_mode legend: (label, RGB)
    "sliding": (214.0, 69.0, 65.0),
    "static": (70.0, 110.0, 170.0),
    "no contact": (190.0, 190.0, 190.0),
}
FORCE_LINE = (20.0, 20.0, 20.0)
ROTATION_LINE = (15.0, 15.0, 15.0)
INSET_BACKGROUND = (238.0, 238.0, 232.0)
INSET_FRAME = (120, 120, 120)
EVENT_BASE = (200.0, 200.0, 200.0)  # colour_by="event": a disc in no event going on
# events=True over another colouring: every disc's own colour is taken this far towards
# EVENT_BASE, so that an event's colour shows whatever the colours round it (a teal
# rearrangement in a teal part of a pile coloured by drop order)
EVENT_GREY = 0.7


def greyed(fills: np.ndarray) -> np.ndarray:
    """Disc colours ((N, 3)) taken EVENT_GREY of the way to EVENT_BASE."""
    return (np.asarray(fills, np.float32) * (1 - EVENT_GREY)
            + np.asarray(EVENT_BASE, np.float32) * EVENT_GREY).astype(np.float32)


# The one definition of the event kinds' colours: the movie lights up the kinds of
# analysis.events.COUNTED_KINDS in these while they happen and marks them on its timeline, and
# the report's event figures (viz/figures.py) draw each kind in the same colour, so that a
# reader matches the two by eye. "other" is detected but neither counted nor lit up in a movie;
# the figures draw it in OTHER_EVENT_COLOUR.
EVENT_COLOURS = {
    "surface_avalanche": (230.0, 85.0, 20.0),
    "internal_landslide": (190.0, 20.0, 160.0),
    "internal_rearrangement": (0.0, 160.0, 170.0),
    "crater": (240.0, 190.0, 0.0),
}
OTHER_EVENT_COLOUR = (130.0, 130.0, 130.0)


def event_colour(kind: str) -> tuple[float, float, float]:
    """The RGB (0..255) of an event kind (OTHER_EVENT_COLOUR for "other")."""
    return EVENT_COLOURS.get(kind, OTHER_EVENT_COLOUR)


def matplotlib_colour(rgb) -> tuple[float, float, float]:
    """An RGB of 0..255 as matplotlib takes it (0..1)."""
    return tuple(float(v) / 255.0 for v in rgb)


FADE = 0.75  # how far discs fade towards the background under a force network

# colour tables by name: a matplotlib colour map, or "displacement" and "photoelastic" (made here)
ORDER_LUT, SPEED_LUT, SIZE_LUT, FORCE_LUT, STRESS_LUT = "viridis", "plasma", "cividis", "inferno", "magma"
DISPLACEMENT_LUT = "displacement"
PHOTOELASTIC_LUT = "photoelastic"
# colour_by="photoelastic": the light a disc lets through between crossed polarisers (dark
# field), and how many fringe orders the run's most loaded disc shows (stress_scales)
PHOTOELASTIC_LIGHT = (255.0, 246.0, 214.0)
FRINGE_ORDERS = 1.5


@lru_cache(maxsize=None)
def lut(name: str) -> np.ndarray:
    """256 x 3 colour table (0..255 float32)."""
    if name == DISPLACEMENT_LUT:  # muted grey at rest, orange then red when moving
        stops = np.array([[178, 178, 184], [245, 160, 40], [200, 20, 20]], dtype=np.float64)
        t = np.linspace(0, 1, 256)
        out = np.stack([np.interp(t, [0, 0.5, 1], stops[:, c]) for c in range(3)], axis=1)
        return out.astype(np.float32)
    if name == PHOTOELASTIC_LUT:  # fringe orders 0 .. FRINGE_ORDERS, as photoelastic_brightness
        t = np.linspace(0, 1, 256)
        return (np.sin(np.pi * FRINGE_ORDERS * t)[:, None] ** 2 * np.asarray(PHOTOELASTIC_LIGHT)).astype(np.float32)
    import matplotlib

    cmap = matplotlib.colormaps[name]
    lo, hi = (0.0, 0.95) if name in ("viridis", "plasma", "cividis") else (0.1, 0.9)
    return (cmap(np.linspace(lo, hi, 256))[:, :3] * 255).astype(np.float32)


def map_to_lut(t: np.ndarray, name: str) -> np.ndarray:
    """Colours of the values t in [0, 1] (clipped; NaN as 0) from the table `name`."""
    idx = np.clip(np.nan_to_num(t) * 255 + 0.5, 0, 255).astype(np.intp)
    return lut(name)[idx]


def displacement(snap: Snapshot, previous: Snapshot) -> np.ndarray:
    """How far (m) each disc moved since `previous`, matched by index (0 for new discs)."""
    d = np.zeros(snap.n_discs)
    n = min(previous.n_discs, snap.n_discs)
    if n:
        d[:n] = np.linalg.norm(snap.position[:n] - previous.position[:n], axis=1)
    return d


def contact_mode(snap: Snapshot) -> np.ndarray:
    """Per disc: 0 no contact, 1 all contacts static, 2 at least one sliding contact."""
    mode = np.zeros(snap.n_discs, dtype=np.int8)
    c = snap.contacts
    if len(c):
        ends = [(c.i, np.ones(len(c), bool)), (c.j, c.j >= 0)]
        for idx, ok in ends:
            mode[idx[ok]] = np.maximum(mode[idx[ok]], 1)
        slide = ~np.asarray(c.static, bool)
        for idx, ok in ends:
            mode[idx[ok & slide]] = 2
    return mode


def stress_scales(view: View) -> tuple[float, float]:
    """The pressure at the top of colour_by="stress"'s map and the fringe constant f_sigma of
    colour_by="photoelastic" (both N/m), scaled to the run's forces: a disc of the view's mean
    radius R pressed between two opposite contacts of the view's force_scale F (the largest
    normal force of the final state, unless given) has p = F / (pi R) and sigma_1 - sigma_2 =
    2 F / (pi R), and f_sigma makes that FRINGE_ORDERS fringes."""
    r = 0.5 * (view.radius_range[0] + view.radius_range[1])
    p_top = view.force_scale / (np.pi * r)
    return p_top, 2.0 * p_top / FRINGE_ORDERS


def photoelastic_brightness(sigma: np.ndarray, fringe: float) -> np.ndarray:
    """The dark-field brightness (0..1) of discs of 2D stress sigma (..., 2, 2) (N/m):
    sin^2(pi (sigma_1 - sigma_2) / fringe). A plate of thickness t and material fringe value
    f_sigma (N/m per fringe) shows N = (sigma_1 - sigma_2)_3D t / f_sigma fringes, and the 3D
    stress is the 2D one over t: t cancels, `fringe` is f_sigma."""
    s1, s2 = principal_stresses(sigma)
    return np.sin(np.pi * (s1 - s2) / fringe) ** 2


def parse_colour(colour) -> tuple[float, float, float]:
    """RGB (0..255) of a colour name, #rrggbb, or (r, g, b) in 0..1 or 0..255."""
    if isinstance(colour, str):
        import matplotlib.colors as mcolors

        try:
            return tuple(float(v) * 255 for v in mcolors.to_rgb(colour))
        except ValueError:
            raise RenderError(f"colour: not a colour name or #rrggbb; got {colour!r}") from None
    c = tuple(float(v) for v in colour)
    if len(c) != 3:
        raise RenderError(f"colour: must be a name, #rrggbb or (r, g, b); got {colour!r}")
    return c if max(c) > 1.0 else tuple(v * 255 for v in c)


# --------------------------------------------------------------------------------------------
# The colour modes: each maps (snapshot, view, previous, colour) to (N, 3) RGB
# --------------------------------------------------------------------------------------------


def _by_order(snap: Snapshot, view: View, previous, colour) -> np.ndarray:
    return map_to_lut(snap.order / max(view.n_order - 1, 1), ORDER_LUT)


def _by_speed(snap: Snapshot, view: View, previous, colour) -> np.ndarray:
    return map_to_lut(np.linalg.norm(snap.velocity, axis=1) / view.speed_max, SPEED_LUT)


def _by_size(snap: Snapshot, view: View, previous, colour) -> np.ndarray:
    lo, hi = view.radius_range
    return map_to_lut((snap.radius - lo) / (hi - lo), SIZE_LUT)


def _by_displacement(snap: Snapshot, view: View, previous, colour) -> np.ndarray:
    if previous is None:
        raise RenderError("previous: colour_by='displacement' needs the previous snapshot")
    lo, hi = view.displacement_range  # a log scale: creeping and falling discs both show
    t = np.log(np.maximum(displacement(snap, previous), lo) / lo) / np.log(hi / lo)
    return map_to_lut(t, DISPLACEMENT_LUT)


def _by_contact_mode(snap: Snapshot, view: View, previous, colour) -> np.ndarray:
    table = np.array([CONTACT_COLOURS["no contact"], CONTACT_COLOURS["static"],
                      CONTACT_COLOURS["sliding"]], dtype=np.float32)
    return table[contact_mode(snap)]


def _fixed(snap: Snapshot, view: View, previous, colour) -> np.ndarray:
    rgb = np.asarray(parse_colour(colour), dtype=np.float32)
    return np.repeat(rgb[None, :], snap.n_discs, axis=0)


def _by_species(snap: Snapshot, view: View, previous, colour) -> np.ndarray:
    """Each disc in its species' colour (the configuration's [[species]], else the palette)."""
    named = view.species_colours or ()
    table = [parse_colour(named[k] if k < len(named) else PALETTE[k % len(PALETTE)])
             for k in range(int(np.max(snap.species, initial=0)) + 1)]
    return np.asarray(table, dtype=np.float32)[np.asarray(snap.species, dtype=np.int64)]


def _by_stress(snap: Snapshot, view: View, previous, colour) -> np.ndarray:
    """Each disc's Love-Weber pressure (analysis.stress, the disc's own area), 0 to the top of
    stress_scales."""
    return map_to_lut(pressure(stress(snap)) / stress_scales(view)[0], STRESS_LUT)


def _by_photoelastic(snap: Snapshot, view: View, previous, colour) -> np.ndarray:
    """Each disc as a photoelastic disc between crossed polarisers looks, with its stress
    taken uniform over it: dark unloaded, then bright and dark again at every fringe order."""
    bright = photoelastic_brightness(stress(snap), stress_scales(view)[1])
    return (bright[:, None] * np.asarray(PHOTOELASTIC_LIGHT)).astype(np.float32)


def _by_event(snap: Snapshot, view: View, previous, colour) -> np.ndarray:
    """Grey; render() paints the discs of the events going on (View.events) over it."""
    return np.repeat(np.asarray(EVENT_BASE, np.float32)[None, :], snap.n_discs, axis=0)


_COLOURINGS: dict[str, Callable[..., np.ndarray]] = {
    "order": _by_order,
    "speed": _by_speed,
    "size": _by_size,
    "displacement": _by_displacement,
    "contact_mode": _by_contact_mode,
    "fixed": _fixed,
    "event": _by_event,
    "stress": _by_stress,
    "photoelastic": _by_photoelastic,
    "species": _by_species,
}

if set(_COLOURINGS) != set(COLOUR_MODES):  # config.COLOUR_MODES and the renderer must agree
    raise ImportError(f"viz.colours draws {sorted(_COLOURINGS)} but config.COLOUR_MODES is "
                      f"{sorted(COLOUR_MODES)}")


def check_colour_by(colour_by: str) -> str:
    if colour_by not in COLOUR_MODES:
        raise RenderError(
            f"colour_by: must be one of {', '.join(map(repr, COLOUR_MODES))}; got {colour_by!r}"
        )
    return colour_by


def disc_colours(snap: Snapshot, colour_by: str, view: View, previous: Snapshot | None = None,
                 colour=FIXED_COLOUR) -> np.ndarray:
    """(N, 3) float32 RGB (0..255) of each disc for one colour mode; glued (frozen) discs
    are FROZEN_DISC in every mode."""
    fills = _COLOURINGS[check_colour_by(colour_by)](snap, view, previous, colour)
    frozen = np.asarray(snap.frozen, bool)
    if frozen.any():
        fills = np.array(fills, np.float32)
        fills[frozen] = FROZEN_DISC
    return fills


class ColourBar(NamedTuple):
    """What the colour bar of a mode shows: its title, colour table and end labels."""

    title: str
    lut: str
    low: str
    high: str


def _number(v: float) -> str:
    return f"{v:.3g}"


def colour_bar(colour_by: str, view: View) -> ColourBar | None:
    """The colour bar of a colour mode, or None for the modes without one (contact_mode has
    a legend of CONTACT_COLOURS instead; fixed carries no quantity)."""
    if colour_by == "order":
        return ColourBar("drop order", ORDER_LUT, "1", str(view.n_order))
    if colour_by == "speed":
        return ColourBar("speed (m/s)", SPEED_LUT, "0", _number(view.speed_max))
    if colour_by == "size":
        lo, hi = view.radius_range
        return ColourBar("diameter (mm)", SIZE_LUT, _number(2000 * lo), _number(2000 * hi))
    if colour_by == "displacement":
        lo, hi = view.displacement_range
        return ColourBar(view.displacement_label, DISPLACEMENT_LUT, _number(1000 * lo), _number(1000 * hi))
    if colour_by == "stress":
        return ColourBar("pressure (N/m)", STRESS_LUT, "0", _number(stress_scales(view)[0]))
    if colour_by == "photoelastic":
        return ColourBar("fringe order", PHOTOELASTIC_LUT, "0", f"{FRINGE_ORDERS:g}")
    return None


def force_colour_bar(view: View) -> ColourBar:
    """The colour bar of force lines coloured by their normal force."""
    return ColourBar("normal force (N)", FORCE_LUT, "0", _number(view.force_scale))

