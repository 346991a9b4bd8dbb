"""A live window on a run (Taichi's ti.GUI, which draws on the CPU): `taichi-pile view RUN`
plays a run directory's frames; `taichi-pile run --show` shows the run as it steps.

The picture is the renderer's own frame (viz/render.py), the same pixels a still of that
frame gives (View.for_run's camera "pile" for a finished run; "grow", the framing of the
frames so far, for a run that is stepping, whose final pile is not known yet). Below it a
band holds the timeline (the frames so far, a cursor at the one shown: click or drag on it
to scrub), the time, the frame number and what the keys do:

    space  play / pause        Left / Right  one frame back / on     Home / End  first / last
    click on a disc: its id, speed and contacts (with how many are static)    Esc: close

While a run steps the window follows its newest frame until paused; stepping or scrubbing
pauses it. The window of `run --show` is a helper process that the run's frame writer tells
each frame file it writes (as it tells the live movie, viz/live_movie.py); closing the window
does not stop the run, and the run does not wait for the window.
"""

from __future__ import annotations

import signal
import time
import numpy as np

from .. import processes

BAND = 56  # pixels of the band under the picture: the timeline and a line of text
BAND_COLOUR = (40, 40, 44)
TRACK_COLOUR = (90, 90, 96)
DONE_COLOUR = (120, 160, 210)
CURSOR_COLOUR = (255, 200, 40)
TRACK_TOP, TRACK_HEIGHT = 8, 14  # the timeline's place in the band (pixels from its top)
TEXT_SIZE = 14
PLAY_FPS = 30.0  # frames shown a second while playing


class Player:
    """What the window shows: the frame files (all of a run, or those written so far), which
    one is shown, playing or paused, and the disc picked by a click. No GUI here: the window's
    loop (run_window) and the tests drive it."""

    def __init__(self, files: list[str], view=None, grow=None, colour_by: str = "order", width: int = 960,
                 live: bool = False):
        from .camera import default_height

        self.files, self.view, self.grow, self.colour_by = list(files), view, grow, colour_by
        self.width = width
        self.height = view.camera.height if view is not None else default_height(width)
        self.live = live
        self.index = len(self.files) - 1 if live else 0
        self.playing = live
        self.picked: int | None = None
        self._snaps: dict[int, object] = {}
        self._view_of: dict[int, object] = {}
        self.buffer = np.empty((self.height, width, 3), np.uint8)

    # ---- frames ----------------------------------------------------------------------------
    def snapshot(self, k: int):
        from ..io.snapshot import Snapshot

        if k not in self._snaps:
            for j in [j for j in self._snaps if j not in (k - 1, k, k + 1)]:
                del self._snaps[j]
            self._snaps[k] = Snapshot.from_npz(self.files[k])
        return self._snaps[k]

    def add(self, path: str) -> None:
        """A frame the running run has written; followed while playing."""
        self.files.append(path)
        if self.playing:
            self.index = len(self.files) - 1

    def view_at(self, k: int):
        """The View of frame k: the fixed one, or the grow camera's once it has seen frame k
        (frames seen in order; an earlier frame shown again keeps the framing it had)."""
        if self.grow is None:
            return self.view
        if k not in self._view_of:
            for j in range(max(self._view_of, default=-1) + 1, k + 1):
                self._view_of[j] = self.grow.view_for(self.snapshot(j))
        return self._view_of[k]

    def picture(self) -> np.ndarray:
        """The renderer's frame of the frame shown ((H, W, 3) uint8, top row first)."""
        from .render import render

        k = self.index
        snap = self.snapshot(k)
        previous = self.snapshot(k - 1) if k > 0 else snap
        return render(snap, view=self.view_at(k), previous=previous, colour_by=self.colour_by,
                      out=self.buffer)

    # ---- controls --------------------------------------------------------------------------
    def step(self, by: int) -> None:
        self.playing = False
        self.index = int(np.clip(self.index + by, 0, len(self.files) - 1))

    def seek_fraction(self, f: float) -> None:
        self.playing = False
        self.index = int(np.clip(round(f * (len(self.files) - 1)), 0, len(self.files) - 1))

    def toggle(self) -> None:
        if not self.playing and self.index >= len(self.files) - 1 and not self.live:
            self.index = 0  # play again from the start
        self.playing = not self.playing

    def advance(self) -> None:
        """One frame on while playing (a finished run stops at its last frame)."""
        if self.playing and self.index < len(self.files) - 1:
            self.index += 1
        elif self.playing and not self.live:
            self.playing = False

    def pick(self, px: float, py: float) -> int | None:
        """The disc under pixel (px, py) of the picture (x right, y down), or None."""
        snap = self.snapshot(self.index)
        cam = self.view_at(self.index).camera
        x = cam.x0 + px / cam.scale
        y = cam.y1 - py / cam.scale
        if snap.n_discs == 0:
            self.picked = None
            return None
        d = np.hypot(snap.position[:, 0] - x, snap.position[:, 1] - y) - snap.radius
        k = int(np.argmin(d))
        self.picked = k if d[k] <= 2.0 / cam.scale else None
        return self.picked

    def picked_text(self) -> str:
        if self.picked is None:
            return "click a disc: its id, speed and contacts"
        snap = self.snapshot(self.index)
        k = self.picked
        if k >= snap.n_discs:
            return ""
        c = snap.contacts
        mine = (c.i == k) | (c.j == k)
        speed = float(np.hypot(*snap.velocity[k]))
        return (f"disc {k}: speed {speed:.3g} m/s, {int(mine.sum())} contacts "
                f"({int((mine & c.static).sum())} static), radius {1e3 * snap.radius[k]:.1f} mm")

    def status_text(self) -> str:
        snap = self.snapshot(self.index)
        state = "playing" if self.playing else "paused"
        return (f"t = {snap.time:.2f} s  frame {self.index + 1}/{len(self.files)}  {state}"
                f"{'  (running)' if self.live else ''}   space: play/pause  <- ->: step  Home/End")

    def canvas(self) -> np.ndarray:
        """The window's image ((H + BAND, W, 3), top row first): the picture, the band and its
        timeline (text is drawn by the GUI over it)."""
        img = np.empty((self.height + BAND, self.width, 3), np.uint8)
        img[:self.height] = self.picture()
        band = img[self.height:]
        band[:] = BAND_COLOUR
        x0, x1 = 8, self.width - 8
        track = band[TRACK_TOP:TRACK_TOP + TRACK_HEIGHT]
        track[:, x0:x1] = TRACK_COLOUR
        n = len(self.files)
        cx = x0 + int(round((x1 - x0 - 1) * (self.index / max(n - 1, 1))))
        track[:, x0:cx + 1] = DONE_COLOUR
        track[:, max(cx - 2, x0):cx + 3] = CURSOR_COLOUR
        band[TRACK_TOP - 4:TRACK_TOP, max(cx - 2, x0):cx + 3] = CURSOR_COLOUR
        return img


def check_display() -> None:
    """A window needs a display: on Linux an X server (DISPLAY); raises MovieError otherwise."""
    import os
    import sys

    from .camera import MovieError

    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        raise MovieError("the window needs an X display and DISPLAY is not set; on a machine without "
                         "one run it under xvfb-run, or write a movie instead (taichi-pile movie)")


def run_window(player: Player, title: str, frames_in=None, screenshot: str | None = None,
               show: bool = True) -> None:
    """The window's loop until it is closed (Esc or the window's close button). frames_in: a
    pipe of frame paths from a running run. screenshot: save the window's image to this PNG
    and close (for tests and documentation): the first image, or with frames_in the image of
    the run's last frame once the run has ended."""
    import taichi as ti

    from ..engine import runtime

    from .camera import MovieError

    runtime.ensure_init()
    w, h = player.width, player.height + BAND
    try:
        gui = ti.GUI(title, res=(w, h), background_color=0x28282C, show_gui=show)
    except RuntimeError as exc:
        raise MovieError(f"the window could not be opened ({str(exc).split('. ')[0]})") from None
    last = time.monotonic()
    while gui.running:
        if frames_in is not None:
            try:
                while frames_in.poll():
                    message = frames_in.recv()
                    if message is None:  # the run has ended
                        player.live = False
                        frames_in = None
                        break
                    player.add(message)
            except (EOFError, OSError):
                player.live, frames_in = False, None
        for e in gui.get_events(ti.GUI.PRESS):
            if e.key in (ti.GUI.ESCAPE, ti.GUI.EXIT):
                gui.running = False
            elif e.key == ti.GUI.SPACE:
                player.toggle()
            elif e.key == ti.GUI.LEFT:
                player.step(-1)
            elif e.key == ti.GUI.RIGHT:
                player.step(1)
            elif e.key == "Home":
                player.step(-len(player.files))
            elif e.key == "End":
                player.step(len(player.files))
            elif e.key == ti.GUI.LMB:
                _click(player, gui.get_cursor_pos(), w, h)
        if gui.is_pressed(ti.GUI.LMB):
            fx, fy = gui.get_cursor_pos()
            if (1 - fy) * h >= player.height:  # dragging on the timeline scrubs
                _click(player, (fx, fy), w, h)
        if not gui.running:
            break
        if not player.files:
            gui.show()
            time.sleep(0.05)
            continue
        now = time.monotonic()
        if now - last >= 1.0 / PLAY_FPS:
            player.advance()
            last = now
        img = player.canvas()
        gui.set_image(np.ascontiguousarray(img[::-1].swapaxes(0, 1)))
        top = TRACK_TOP + TRACK_HEIGHT + 2  # the text's two lines under the timeline (the GUI's y is up)
        gui.text(player.status_text(), (0.01, (BAND - top) / h), font_size=TEXT_SIZE, color=0xE0E0E0)
        gui.text(player.picked_text(), (0.01, (BAND - top - TEXT_SIZE - 2) / h), font_size=TEXT_SIZE,
                 color=0xFFC828)
        if screenshot and (frames_in is None and not player.live) \
                and (player.grow is None or player.index == len(player.files) - 1):
            gui.show(str(screenshot))
            break
        gui.show()
    gui.close()


def _click(player: Player, pos, w: int, h: int) -> None:
    px, py = pos[0] * w, (1 - pos[1]) * h
    if py < player.height:
        player.pick(px, py)
    else:
        player.seek_fraction((px - 8) / max(w - 16, 1))


# --------------------------------------------------------------------------------------------
# taichi-pile view RUN
# --------------------------------------------------------------------------------------------


def view_run(run, width: int = 960, colour_by: str | None = None, time: float | None = None,
             screenshot: str | None = None, camera="pile") -> None:
    """Play a run directory's frames in a window (see the module docstring). time: start at
    the frame nearest it (paused). screenshot: save the window's first image to this PNG and
    close (the picture is the still write_still(run, time=..., frame="run") draws)."""
    from .camera import MovieError, View
    from .colours import check_colour_by

    colour_by = colour_by or run.config.output.colour_by
    check_colour_by(colour_by)
    check_display()
    if len(run.snapshots) == 0:
        raise MovieError(f"run: {run.path} has no frames to show")
    files = [str(run.path / e["file"]) for e in run.manifest["frames"]]
    view = View.for_run(run, width, camera=camera)
    player = Player(files, view=view, colour_by=colour_by, width=width)
    if time is not None:
        player.index = int(np.argmin(np.abs(run.snapshots.times - float(time))))
    run_window(player, f"taichi-pile view {run.path.name}", screenshot=screenshot)


# --------------------------------------------------------------------------------------------
# taichi-pile run --show
# --------------------------------------------------------------------------------------------


class LiveWindow:
    """The window of a run as it steps, in a helper process: hook (a frame hook) tells it each
    frame file; ended() says the run is over (the window stays until closed); wait() waits
    for it to be closed; close() ends it. screenshot: a PNG where the window saves its image
    of the run's last frame once the run has ended, and closes."""

    def __init__(self, config, width: int = 960, colour_by: str | None = None, n_order: int | None = None,
                 screenshot: str | None = None):
        from .live_movie import FrameNotice

        check_display()  # before the run starts, not in the helper
        ctx = processes.context()
        frames_in, frames_out = ctx.Pipe(duplex=False)
        self._out = frames_out
        self.hook = FrameNotice(frames_out)
        spec = dict(config=config.to_dict(), width=width, n_order=n_order,
                    colour_by=colour_by or config.output.colour_by, screenshot=screenshot)
        self._process = processes.start(_live_window, (spec, frames_in), "taichi-pile window",
                                        end_with_parent=True)
        frames_in.close()

    def ended(self) -> None:
        try:
            self._out.send(None)
        except OSError:
            pass

    def wait(self) -> None:
        self._process.join()

    def close(self) -> None:
        processes.stop(self._process, timeout=0.1)
        self._out.close()


def _live_window(spec: dict, frames_in) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the run; the run ends this
    from ..config import Config
    from .camera import GrowCamera, View
    from .live_movie import can_draw_live

    cfg = Config.from_dict(spec["config"])
    colour_by = spec["colour_by"] if can_draw_live(spec["colour_by"], False) else "order"
    view = View.for_config(cfg, spec["width"], n_order=spec["n_order"])
    player = Player([], view=view, grow=GrowCamera(view, cfg), colour_by=colour_by,
                    width=spec["width"], live=True)
    run_window(player, "taichi-pile run", frames_in=frames_in, screenshot=spec["screenshot"])

