"""``swarm-infiltration render``: an animation of a recording, MP4 through ffmpeg (the Debian package) when it
is installed, GIF otherwise (Pillow).

Each frame shows the arena at one tick: the defenders, the attacker with its trail, capture circle and planned
path (/attacker/plan), the target, the true waypoints (from the recording's scenario), the HAS ellipse
observed and forecast 1 s ahead (paper 3.1) or the DSS estimate's waypoints (paper 3.2), and a clock. Frames
are ``speed`` x 60 / ``fps`` ticks apart; each draws the newest message of each topic at or before its tick.
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from swarm_infiltration.recording.bag import Recording, RecordingError, read_recording
from swarm_infiltration.view.scene import ellipse_outline
from swarm_models.outputs import estimate_of
from swarm_msgs_py.convert import stamp_ns, unpack_ellipse_forecast
from swarm_sim.admission import MAX_FORECAST_TICKS
from swarm_sim.scenario import TICKS_PER_SECOND, scenario_from_dict, stamp_tick
from swarm_sim.views import path_points

BACKGROUND = (250, 250, 247)
DEFENDER = (40, 150, 60)
ATTACKER = (215, 30, 30)
TARGET = (255, 105, 180)
WAYPOINT = (140, 0, 0)
ESTIMATE = (140, 60, 200)
ELLIPSE = (50, 100, 240)
FORECAST = (150, 175, 250)
PLAN = (255, 150, 0)
TEXT = (30, 30, 30)
MARGIN_PX = 150.0
"""World pixels around the patrolled area (target, waypoints, defenders) that a frame shows."""


@dataclass
class Track:
    """One topic's messages in tick order: ``ticks`` (sorted) and the item of each."""

    ticks: np.ndarray
    items: list[Any]

    @classmethod
    def of(cls, pairs: list[tuple[int, Any]]) -> Track:
        pairs = sorted(pairs, key=lambda p: p[0])
        return cls(np.array([t for t, _ in pairs], dtype=np.int64), [item for _, item in pairs])

    def at(self, tick: int, within: int | None = None) -> Any:
        """The newest item at or before ``tick`` (None before the first, or when it is more than ``within``
        ticks older)."""
        i = int(np.searchsorted(self.ticks, tick, side="right")) - 1
        if i < 0 or (within is not None and tick - self.ticks[i] > within):
            return None
        return self.items[i]


def _plan_track(rec: Recording) -> Track:
    """The recorded plans by the tick of their stamp (malformed ones skipped and counted by ``rec``)."""
    plans = rec.read("/attacker/plan", lambda msg: (stamp_tick(stamp_ns(msg.header)), path_points(msg)))
    return Track.of([plan for _, plan in plans if len(plan[1]) > 1])


class Animation:
    """The frames of one recording (:meth:`frame`), drawn on a ``width``-pixel canvas."""

    def __init__(self, rec: Recording, width: int = 640) -> None:
        states = [w for _, w in rec.world_states]
        if not states:
            raise RecordingError(f"{rec.path}: no world state to draw")
        self.states = Track.of([(w.tick, w) for w in states])
        self.ellipses = Track.of([(s.source_tick, s) for _, s in rec.read("/swarm_model/ellipses", _series)])
        self.estimates = Track.of([(e["tick"], e) for _, e in rec.read("/swarm_model/estimate", estimate_of)])
        self.plans = _plan_track(rec)
        cfg = rec.config()
        scenario = cfg.get("scenario_definition")
        self.waypoints = np.array(scenario_from_dict(scenario, "metadata").waypoints) if scenario else np.zeros((0, 2))
        self.label = " ".join(str(cfg[k]) for k in ("planner", "scenario") if k in cfg)
        statuses = rec.decoded("/episode/status")
        self.outcome = statuses[-1][1].outcome if statuses else ""
        self.trail = np.array([w.attacker_pos for w in states])
        # the arena the swarm patrols: the attacker's long approach from outside is shown at the border
        sampled = [w.defender_pos for w in states[:: max(1, len(states) // 50)] if len(w.defender_pos)]
        every = np.vstack([np.array([states[0].target]), self.waypoints.reshape(-1, 2), *sampled])
        self.low = every.min(axis=0) - MARGIN_PX
        span = every.max(axis=0) + MARGIN_PX - self.low
        self.scale = width / span[0]
        self.size = (2 * (width // 2), 2 * int(span[1] * self.scale / 2))
        self.first_tick, self.last_tick = int(self.states.ticks[0]), int(self.states.ticks[-1])

    def _xy(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, dtype=np.float64).reshape(-1, 2) - self.low) * self.scale

    def _dots(self, draw: ImageDraw.ImageDraw, points: np.ndarray, radius: float, fill: Any, outline: Any = None):
        for x, y in self._xy(points).tolist():
            draw.ellipse((x - radius, y - radius, x + radius, y + radius), fill=fill, outline=outline)

    def _line(self, draw: ImageDraw.ImageDraw, points: np.ndarray, fill: Any, width: int = 2, loop: bool = False):
        xy = [tuple(p) for p in self._xy(points).tolist()]
        if loop:
            xy.append(xy[0])
        if len(xy) > 1:
            draw.line(xy, fill=fill, width=width)

    def frame(self, tick: int) -> Image.Image:
        """The arena at ``tick``."""
        world = self.states.at(tick)
        image = Image.new("RGB", self.size, BACKGROUND)
        draw = ImageDraw.Draw(image)
        target_r = max(2.0, world.target_radius * self.scale)
        ((tx, ty),) = self._xy(world.target).tolist()
        draw.ellipse((tx - target_r, ty - target_r, tx + target_r, ty + target_r), fill=(255, 215, 235), outline=TARGET)
        if len(self.waypoints):
            self._line(draw, self.waypoints, (220, 190, 190), 1, loop=True)
            for x, y in self._xy(self.waypoints).tolist():
                draw.rectangle((x - 4, y - 4, x + 4, y + 4), outline=WAYPOINT, width=2)
        series = self.ellipses.at(tick)
        if series is not None:
            ahead = min(TICKS_PER_SECOND, len(series.forecast)) - 1
            self._line(draw, ellipse_outline(*series.forecast[ahead]), FORECAST, 1, loop=True)
            self._line(draw, ellipse_outline(*series.observed), ELLIPSE, 2, loop=True)
        estimate = self.estimates.at(tick)
        if estimate is not None:
            for i, (x, y) in enumerate(self._xy(estimate["waypoints"]).tolist()):
                s = 7 if i == estimate["current"] else 5
                draw.rectangle((x - s, y - s, x + s, y + s), outline=ESTIMATE, width=1)
        plan = self.plans.at(tick, within=TICKS_PER_SECOND)  # a plan stops showing once the planner stops
        if plan is not None:
            self._line(draw, plan, PLAN, 2)
        self._dots(draw, world.defender_pos, max(1.5, 2.0 * self.scale * 1.5), DEFENDER)
        upto = int(np.searchsorted(self.states.ticks, tick, side="right"))
        self._line(draw, self.trail[:upto], ATTACKER, 2)
        capture_r = max(world.capture_radius * self.scale, 4.0)
        ((x, y),) = self._xy(world.attacker_pos).tolist()
        w, h = self.size
        if 0 <= x < w and 0 <= y < h:
            draw.ellipse((x - capture_r, y - capture_r, x + capture_r, y + capture_r), outline=ATTACKER)
            draw.ellipse((x - 3, y - 3, x + 3, y + 3), fill=ATTACKER)
        else:  # outside the arena: a mark on the border towards it, and how far it is
            bx, by = min(max(x, 4.0), w - 5.0), min(max(y, 16.0), h - 5.0)
            draw.polygon([(bx - 5, by), (bx, by - 5), (bx + 5, by), (bx, by + 5)], fill=ATTACKER)
            away = np.hypot(*(world.attacker_pos - world.target))
            draw.text((min(bx + 8, w - 120), max(by - 14, 16)), f"attacker {away:.0f} px", fill=ATTACKER)
        text = f"t = {world.tick / TICKS_PER_SECOND:5.1f} s  tick {world.tick}  {self.label}"
        if tick >= self.last_tick and self.outcome:
            text += f"  {self.outcome}"
        draw.text((8, 6), text, fill=TEXT)
        return image

    def ticks(self, fps: float, speed: float) -> np.ndarray:
        """The tick of each frame, ``speed`` seconds of sim time per second of animation."""
        step = speed * TICKS_PER_SECOND / fps
        count = math.floor((self.last_tick - self.first_tick) / step) + 1
        return np.unique(np.append(self.first_tick + np.arange(count) * step, self.last_tick).round().astype(np.int64))


def _series(msg: Any) -> Any:
    return unpack_ellipse_forecast(msg, MAX_FORECAST_TICKS)


def write_mp4(frames: Any, size: tuple[int, int], fps: float, out: Path, ffmpeg: str) -> int:
    """Frames piped to ffmpeg as raw RGB, encoded H.264 (yuv420p, playable everywhere); the frame count."""
    cmd = [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{size[0]}x{size[1]}"]
    cmd += ["-r", f"{fps:g}", "-i", "-", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-movflags", "+faststart", str(out)]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    count = 0
    try:
        for image in frames:
            proc.stdin.write(image.tobytes())
            count += 1
    finally:
        _, err = proc.communicate()
    if proc.returncode != 0:
        raise RuntimeError(f"ffmpeg exited with status {proc.returncode}: {err.decode(errors='replace').strip()}")
    return count


def write_gif(frames: Any, fps: float, out: Path) -> int:
    """Frames as an animated GIF (a 64-colour palette per frame, looping); the frame count."""
    images = [image.quantize(colors=64, method=Image.Quantize.MEDIANCUT) for image in frames]
    images[0].save(out, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0, optimize=False)
    return len(images)


def render_animation(
    rec: Recording, out: Path, fps: float = 30.0, speed: float = 2.0, width: int = 640, ffmpeg: str | None = None
) -> dict[str, Any]:
    """Write the animation of ``rec`` to ``out`` (MP4 needs ``ffmpeg``; without it a GIF beside ``out``).
    Returns the file written, its frame count and the frames drawn per second."""
    animation = Animation(rec, width)
    started = time.perf_counter()
    frames = (animation.frame(int(t)) for t in animation.ticks(fps, speed))
    if out.suffix.lower() == ".mp4" and ffmpeg is not None:
        count = write_mp4(frames, animation.size, fps, out, ffmpeg)
    else:
        out = out.with_suffix(".gif")
        count = write_gif(frames, fps, out)
    elapsed = time.perf_counter() - started
    return {"file": str(out), "frames": count, "frames_per_s": count / elapsed if elapsed > 0 else math.inf}


def render_command(args: argparse.Namespace) -> int:
    if args.out.suffix.lower() not in (".mp4", ".gif"):
        print(
            f"swarm-infiltration render: error: --out {str(args.out)!r}: expected a .mp4 or .gif file", file=sys.stderr
        )
        return 2
    if not args.out.resolve().parent.is_dir():
        print(f"swarm-infiltration render: error: --out {str(args.out)!r}: folder does not exist", file=sys.stderr)
        return 2
    try:
        rec = read_recording(args.file)
        ffmpeg = shutil.which("ffmpeg")
        if args.out.suffix.lower() == ".mp4" and ffmpeg is None:
            print(
                "swarm-infiltration render: ffmpeg not found (Debian: apt install ffmpeg); writing a GIF",
                file=sys.stderr,
            )
        result = render_animation(rec, args.out, args.fps, args.speed, args.width, ffmpeg)
    except RecordingError as exc:
        print(f"swarm-infiltration render: error: {exc}", file=sys.stderr)
        return 2
    print(f"{result['file']}: {result['frames']} frames, {result['frames_per_s']:.0f} frames/s drawn")
    return 0
