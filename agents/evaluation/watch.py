"""Watch policies drive one episode: the env's rear view as a GIF, an MP4 or a live window.

``python -m agents.evaluation.watch lqr_ff runs/sac --case dlc_80 --out dlc_80.gif`` runs each policy on the
same episode (the suite case's seed and options, so the comparison is paired) and writes the
frames of the env's ``rgb_array`` rear view (:mod:`truckroll_env.render`) side by side, each
panel labelled with its policy. A policy is a baseline name (:data:`agents.controllers.registry.BASELINES`)
or a run folder / model ``.zip`` (:class:`agents.learning.checkpoint.CheckpointPolicy`, loaded safely
unless ``--trust-checkpoint``). Instead of ``--case``, ``--manoeuvre`` with ``--speed``,
``--amplitude``, ``--onset``, ``--direction`` and ``--seed`` sets any episode; on a case they
override its draws.

- GIF through Pillow; MP4 through imageio with imageio-ffmpeg (a PyPI wheel that ships its own
  ffmpeg binary, so nothing else is installed).
- ``--every N`` keeps every N-th control step and ``--scale`` sizes each panel against the
  renderer's 640 x 400 px (defaults :data:`DEFAULT_EVERY`, :data:`DEFAULT_SCALE`: LQR-FF beside
  zero current on the 12.5 s ``dlc_80`` is a GIF of 313 frames, 642 x 217 px, 0.50 MB; at
  ``--scale 0.6`` 0.56 MB; the same as MP4 0.24 MB); ``--fps`` defaults to real time.
- A policy whose episode ends early (a lift-off) holds its last frame, its label saying when.
- ``--human`` plays the episodes one after the other in the env's ``human`` render mode (a
  matplotlib window); without a display or with a non-interactive matplotlib backend it stops
  with an error saying so.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from PIL import Image, ImageDraw

from agents.controllers.registry import BASELINES, PREVIEW_BASELINES, make_baseline
from agents.evaluation.suite import EVAL_SUITE, suite
from agents.learning.run_folder import BEST_MODEL
from truckroll_env import PREVIEW_SECONDS  # importing truckroll_env registers TruckRoll-v0

#: Default frame decimation: every 2nd control step (25 frames/s at the default dt of 0.02 s).
DEFAULT_EVERY = 2
#: Default scale of each panel against the renderer's 640 x 400 px.
DEFAULT_SCALE = 0.5
_BASE_WIDTH, _BASE_HEIGHT = 640, 400  # the renderer's default frame, px
_MIN_PANEL = 64  # the renderer's smallest frame side, px
#: Colours of the GIF's shared palette.
GIF_COLORS = 96
_LABEL_BACKGROUND = (255, 255, 255)
_LABEL_TEXT = (20, 20, 20)
_ENDED_TEXT = (200, 0, 0)  # the renderer's warning red
#: Panel labels of the baselines (a checkpoint is labelled with what it is: its algorithm, base,
#: track and seed, :func:`agents.learning.hyperparams.describe_run`).
BASELINE_LABELS = {"zero": "zero current", "lqr": "LQR", "lqr_ff": "LQR-FF", "lqg_ff": "LQG-FF",
                   "mpc": "MPC", "mpc_preview": "MPC with preview",
                   "lqr_preview": "LQR with preview"}  # fmt: skip
#: Width of the grey line between two panels, px.
DIVIDER_PX = 2
_DIVIDER = (150, 150, 150)
_DIRECTIONS = {"left": 1, "right": -1, "+1": 1, "-1": -1, "1": 1}
_FORMATS = (".gif", ".mp4")


class DisplayUnavailableError(RuntimeError):
    """``--human`` was asked for where no window can open."""


@dataclass
class Watched:
    """One policy to watch: its label, the policy and the env arguments it runs with."""

    label: str
    policy: Any
    env_kwargs: dict[str, Any]


@dataclass(frozen=True)
class Episode:
    """The episode every policy drives: ``reset(seed=seed, options=options)``."""

    label: str
    seed: int
    options: dict[str, Any]


def load_policies(specs: Sequence[str], trusted: bool = False, model: str = "best") -> list[Watched]:
    """The policies named by ``specs``: baseline names or checkpoint paths.

    :param specs: baseline names (:data:`agents.controllers.registry.BASELINES`) or run folders / ``.zip``.
    :param trusted: read checkpoints with pickle where needed (only for files you trust).
    :param model: of a run folder, ``"best"`` (``best_model.zip``) or ``"final"``.
    :raises ValueError: on an empty list, or a name that is neither a baseline nor a path.
    """
    if not specs:
        raise ValueError("policies: give at least one baseline name or checkpoint path")
    watched: list[Watched] = []
    for spec in specs:
        if spec in BASELINES:
            kwargs: dict[str, Any] = {}
            if spec == "lqg_ff":
                kwargs["observation"] = "sensors"
            if spec in PREVIEW_BASELINES:
                kwargs["steering_preview"] = PREVIEW_SECONDS
            env = gym.make("TruckRoll-v0", **kwargs)
            policy = make_baseline(spec, env.unwrapped)
            env.close()
            watched.append(Watched(BASELINE_LABELS.get(spec, spec), policy, kwargs))
        elif Path(spec).exists():
            from agents.learning.checkpoint import CheckpointPolicy

            policy = CheckpointPolicy(spec, trusted=trusted, model=model)
            watched.append(Watched(policy.description, policy, dict(policy.env_kwargs)))
        else:
            raise ValueError(
                f"policy {spec!r} is neither a baseline ({', '.join(BASELINES)}) "
                "nor an existing run folder or model file"
            )
    seen: dict[str, int] = {}
    for w in watched:  # two panels of one name would be indistinguishable
        seen[w.label] = seen.get(w.label, 0) + 1
        if seen[w.label] > 1:
            w.label = f"{w.label} ({seen[w.label]})"
    return watched


def make_episode(
    case: str | None = None,
    manoeuvre: str | None = None,
    speed_kmh: float | None = None,
    amplitude_deg: float | None = None,
    onset_s: float | None = None,
    direction: int | None = None,
    seed: int | None = None,
) -> Episode:
    """The episode to watch: a suite case, or one set by its options (the env checks their ranges).

    :param case: a suite case name (:data:`agents.evaluation.suite.EVAL_SUITE`); exclusive with ``manoeuvre``.
    :param manoeuvre: a manoeuvre name (``dlc``, ``fishhook``, ...), when no case is given.
    :param speed_kmh: speed, km/h.
    :param amplitude_deg: steering amplitude, deg of front-wheel angle.
    :param onset_s: manoeuvre onset, s.
    :param direction: +1 (first turn left) or -1 (right).
    :param seed: reset seed (default: the case's; 0 without a case).
    :raises ValueError: on an unknown case, both or neither of case and manoeuvre, a bad direction.
    """
    if (case is None) == (manoeuvre is None):
        raise ValueError(
            f"give exactly one of case ({case!r}) and manoeuvre ({manoeuvre!r}); "
            f"cases: {', '.join(c.name for c in EVAL_SUITE)}"
        )
    if direction is not None and direction not in (1, -1):
        raise ValueError(f"direction must be +1 (left) or -1 (right), got {direction!r}")
    if case is not None:
        (found,) = suite([case])
        label, options, default_seed = found.name, found.options, found.seed
    else:
        label, options, default_seed = str(manoeuvre), {"manoeuvre": manoeuvre}, 0
    overrides = {"speed_kmh": speed_kmh, "amplitude_deg": amplitude_deg, "onset_s": onset_s,
                 "direction": direction}  # fmt: skip
    options.update({k: v for k, v in overrides.items() if v is not None})
    return Episode(label, default_seed if seed is None else int(seed), options)


def _check_positive(name: str, value: float, unit: str = "") -> float:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0{unit}, got {value!r}")
    return float(value)


def panel_size(scale: float) -> tuple[int, int]:
    """Width and height of one rear-view panel, px, at ``scale`` of 640 x 400.

    :raises ValueError: if a side would be under 64 px or ``scale`` exceeds 4.
    """
    _check_positive("scale", scale)
    width, height = round(_BASE_WIDTH * scale), round(_BASE_HEIGHT * scale)
    if min(width, height) < _MIN_PANEL or scale > 4:
        raise ValueError(
            f"scale must be in [{_MIN_PANEL / _BASE_HEIGHT:.2f}, 4] "
            f"(a panel of at least {_MIN_PANEL} px), got {scale!r}"
        )
    return width, height


def _make_env(w: Watched, render_mode: str, seconds: float | None, size: tuple[int, int]) -> Any:
    env = gym.make("TruckRoll-v0", render_mode=render_mode, **w.env_kwargs)
    if seconds is not None:
        steps = max(1, math.ceil(seconds / env.unwrapped.dt - 1e-9))
        env = gym.wrappers.TimeLimit(env, max_episode_steps=steps)  # the shorter limit wins
    from truckroll_env.render import TruckRenderer

    # the env creates a 640 x 400 renderer on first use; one of the panel's size keeps text sharp
    env.unwrapped._renderer = TruckRenderer(*size)
    return env


def record(
    watched: Sequence[Watched],
    episode: Episode,
    every: int = DEFAULT_EVERY,
    scale: float = DEFAULT_SCALE,
    seconds: float | None = None,
) -> list[np.ndarray]:
    """Run every policy on ``episode``; the kept frames, panels side by side, each labelled.

    A frame is drawn after every control step and the steps ``0, every, 2 every, ...`` are kept.
    A policy whose episode ends earlier (lift-off) adds the step of the lift-off and holds it,
    its label saying when it happened.

    :param watched: the policies (:func:`load_policies`).
    :param episode: the episode (:func:`make_episode`).
    :param every: keep every ``every``-th step, an int >= 1.
    :param scale: panel size against 640 x 400 px (:func:`panel_size`).
    :param seconds: cut the episode after this many seconds of simulated time (default: its full
        12.5 s).
    :return: the frames, each ``(label strip + panel height, n * panel width + (n - 1) *
        DIVIDER_PX, 3)`` uint8 for ``n`` policies.
    """
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be an int >= 1, got {every!r}")
    if seconds is not None:
        _check_positive("seconds", seconds, " s")
    size = panel_size(scale)
    from truckroll_env.core import rollout

    columns: list[list[np.ndarray]] = []
    endings: list[str | None] = []
    for w in watched:
        env = _make_env(w, "rgb_array", seconds, size)
        kept: list[np.ndarray] = []
        steps = [0]

        def grab(info: dict[str, Any], env: Any = env, kept: list[np.ndarray] = kept,
                 steps: list[int] = steps) -> None:  # fmt: skip
            if steps[0] % every == 0:  # draw only the kept steps: drawing is most of the time
                kept.append(env.render())
            steps[0] += 1

        try:
            traj = rollout(env, w.policy, episode.seed, episode.options, on_step=grab)
            if traj["terminated"] and (steps[0] - 1) % every:
                kept.append(env.render())  # the lift-off itself, which the panel then holds
        finally:
            env.close()
        columns.append(kept)
        ending = None
        if traj["terminated"]:  # a lift-off, or a bump stop with terminate_on_travel_limit
            cause = "lift-off" if traj["lift_off"][-1] else "travel limit"
            ending = f"{cause} at {traj['t'][-1]:.2f} s"
        endings.append(ending)
    return compose(columns, [w.label for w in watched], endings)


def compose(
    columns: Sequence[Sequence[np.ndarray]],
    labels: Sequence[str],
    endings: Sequence[str | None] | None = None,
) -> list[np.ndarray]:
    """Panels side by side under a label strip each; a shorter column holds its last frame.

    :param columns: per policy, its frames (all of one size).
    :param labels: per policy, the label drawn above its panel.
    :param endings: per policy, a note added to its label from its last frame on (e.g. the time
        of a lift-off), or None.
    """
    from truckroll_env.render import _load_font

    endings = list(endings) if endings is not None else [None] * len(columns)
    n = max(len(c) for c in columns)
    height, width = columns[0][0].shape[:2]
    font_px = max(9, round(height * 0.045))
    font = _load_font(font_px)
    pitch = width + DIVIDER_PX

    def strip(ended: Sequence[bool]) -> np.ndarray:
        header = Image.new("RGB", (pitch * len(columns) - DIVIDER_PX, font_px + 8),
                           _LABEL_BACKGROUND)  # fmt: skip
        draw = ImageDraw.Draw(header)
        for k, label in enumerate(labels):
            draw.text((k * pitch + 6, 4), label, fill=_LABEL_TEXT, font=font)
            if ended[k]:
                x = k * pitch + 6 + draw.textlength(label + "  ", font=font)
                draw.text((x, 4), str(endings[k]), fill=_ENDED_TEXT, font=font)
        return np.asarray(header)

    strips: dict[tuple[bool, ...], np.ndarray] = {}
    divider = np.full((height, DIVIDER_PX, 3), _DIVIDER, dtype=np.uint8)
    out = []
    for i in range(n):
        ended = tuple(e is not None and i >= len(c) - 1 for c, e in zip(columns, endings, strict=True))
        if ended not in strips:
            strips[ended] = strip(ended)
        panels: list[np.ndarray] = []
        for c in columns:
            panels += [divider, c[min(i, len(c) - 1)]] if panels else [c[min(i, len(c) - 1)]]
        out.append(np.concatenate([strips[ended], np.concatenate(panels, axis=1)], axis=0))
    return out


def shared_palette(frames: Sequence[np.ndarray], colors: int = GIF_COLORS) -> Image.Image:
    """One palette for every frame, from a sample of up to 16 frames (flat colours: no dither)."""
    if not 2 <= colors <= 256:
        raise ValueError(f"colors must be in [2, 256], got {colors!r}")
    step = max(1, len(frames) // 16)
    montage = Image.fromarray(np.concatenate(list(frames[::step]), axis=0))
    return montage.quantize(colors=colors, method=Image.Quantize.MEDIANCUT,
                            dither=Image.Dither.NONE)  # fmt: skip


def write_gif(frames: Sequence[np.ndarray], path: str | os.PathLike[str], fps: float) -> None:
    """Write ``frames`` as a looping GIF (Pillow) with one shared palette.

    A shared palette without dithering keeps the pixels that do not move identical from frame to
    frame, so the GIF stores only what changed (a quarter of the size of per-frame palettes).
    GIF delays are whole 10 ms, so ``1 / fps`` is rounded to them.
    """
    _check_positive("fps", fps, " frames/s")
    palette = shared_palette(frames)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE)
              for f in frames]  # fmt: skip
    duration_ms = max(20, round(100.0 / fps) * 10)  # browsers slow delays under 20 ms down
    images[0].save(path, save_all=True, append_images=images[1:], duration=duration_ms, loop=0)


def write_mp4(frames: Sequence[np.ndarray], path: str | os.PathLike[str], fps: float) -> None:
    """Write ``frames`` as an H.264 MP4 through imageio-ffmpeg.

    :raises RuntimeError: if imageio or its ffmpeg is missing or the encoder fails.
    """
    _check_positive("fps", fps, " frames/s")
    try:
        import imageio.v2 as imageio
    except ImportError as exc:
        raise RuntimeError("MP4 needs imageio and imageio-ffmpeg: pip install imageio "
                           f"imageio-ffmpeg ({exc})") from None  # fmt: skip
    # yuv420p needs even sides: pad one px where odd rather than let imageio rescale
    h, w = frames[0].shape[:2]
    pad = ((0, h % 2), (0, w % 2), (0, 0))
    try:
        with imageio.get_writer(path, format="FFMPEG", fps=fps, codec="libx264",
                                pixelformat="yuv420p", macro_block_size=2) as writer:  # fmt: skip
            for frame in frames:
                writer.append_data(np.pad(frame, pad, mode="edge"))
    except Exception as exc:  # imageio raises many kinds; the message is what the user needs
        raise RuntimeError(
            f"the ffmpeg writer failed for {path} ({type(exc).__name__}: {exc}); "
            "check that imageio-ffmpeg is installed (pip install imageio-ffmpeg) or write a .gif"
        ) from exc


def check_display() -> None:
    """Raise :class:`DisplayUnavailableError` unless a matplotlib window can open here."""
    import matplotlib

    from truckroll_env.render import _backend_is_interactive

    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise DisplayUnavailableError(
            "--human needs a display (DISPLAY / WAYLAND_DISPLAY unset); write --out FILE.gif instead"
        )
    backend = matplotlib.get_backend()
    if not _backend_is_interactive(backend):
        raise DisplayUnavailableError(
            f"--human needs an interactive matplotlib backend, got {backend!r} "
            "(unset MPLBACKEND or set it to TkAgg / QtAgg)"
        )


def play(watched: Sequence[Watched], episode: Episode, seconds: float | None = None) -> None:
    """Play each policy's episode in the env's ``human`` render mode, one after the other."""
    check_display()
    from truckroll_env.core import rollout

    for w in watched:
        env = _make_env(w, "human", seconds, (_BASE_WIDTH, _BASE_HEIGHT))
        try:
            rollout(env, w.policy, episode.seed, episode.options)
        finally:
            env.close()


def parse_direction(text: str) -> int:
    """``left``/``+1`` -> +1, ``right``/``-1`` -> -1 (ValueError otherwise)."""
    try:
        return _DIRECTIONS[text.strip().lower()]
    except KeyError:
        raise ValueError(f"direction must be left, right, +1 or -1, got {text!r}") from None


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m agents.evaluation.watch",
        description="Render policies side by side on one episode (rear view) as a GIF or MP4, "
        "or play them in a window.",
    )
    parser.add_argument("policies", nargs="+",
                        help=f"baseline names ({', '.join(BASELINES)}) or run folders / model zips")  # fmt: skip
    parser.add_argument("--case", default=None,
                        help="suite case (default dlc_80 unless --manoeuvre is given)")  # fmt: skip
    parser.add_argument("--manoeuvre", default=None, help="a manoeuvre instead of a case (dlc, ...)")
    parser.add_argument("--speed", type=float, default=None, help="speed, km/h")
    parser.add_argument("--amplitude", type=float, default=None, help="steering amplitude, deg")
    parser.add_argument("--onset", type=float, default=None, help="manoeuvre onset, s")
    parser.add_argument("--direction", default=None, help="first turn: left (+1) or right (-1)")
    parser.add_argument("--seed", type=int, default=None, help="reset seed (default: the case's)")
    parser.add_argument("--seconds", type=float, default=None,
                        help="cut the episode after this many simulated seconds")  # fmt: skip
    parser.add_argument("--out", default=None, help="output file, .gif or .mp4")
    parser.add_argument("--human", action="store_true", help="play in a window instead")
    parser.add_argument("--every", type=int, default=DEFAULT_EVERY,
                        help=f"keep every N-th control step (default {DEFAULT_EVERY})")  # fmt: skip
    parser.add_argument("--fps", type=float, default=None,
                        help="frames per second (default: real time)")  # fmt: skip
    parser.add_argument("--scale", type=float, default=DEFAULT_SCALE,
                        help=f"panel size against 640x400 px (default {DEFAULT_SCALE})")  # fmt: skip
    parser.add_argument("--trust-checkpoint", action="store_true",
                        help="allow pickle in checkpoints (only for files you trust)")  # fmt: skip
    parser.add_argument("--model", choices=("best", "final"), default="best",
                        help=f"which model of a run folder: best ({BEST_MODEL}; the default) "
                             "or final (the model at the end of training)")  # fmt: skip
    args = parser.parse_args(argv)
    try:
        if args.human == (args.out is not None):
            raise ValueError("give exactly one of --out FILE (.gif or .mp4) and --human")
        suffix = Path(args.out).suffix.lower() if args.out else None
        if suffix is not None and suffix not in _FORMATS:
            raise ValueError(f"--out must end in {' or '.join(_FORMATS)}, got {args.out!r}")
        case = args.case if args.case or args.manoeuvre else "dlc_80"
        direction = None if args.direction is None else parse_direction(args.direction)
        episode = make_episode(case, args.manoeuvre, args.speed, args.amplitude, args.onset,
                               direction, args.seed)  # fmt: skip
        watched = load_policies(args.policies, trusted=args.trust_checkpoint, model=args.model)
        if args.human:
            play(watched, episode, args.seconds)
            return 0
        frames = record(watched, episode, args.every, args.scale, args.seconds)
        render_fps = gym.make("TruckRoll-v0", **watched[0].env_kwargs).metadata["render_fps"]
        fps = args.fps if args.fps is not None else render_fps / args.every
        if suffix == ".gif":
            write_gif(frames, args.out, fps)
        else:
            write_mp4(frames, args.out, fps)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (DisplayUnavailableError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    size = Path(args.out).stat().st_size
    print(f"{args.out}: {len(frames)} frames of {frames[0].shape[1]}x{frames[0].shape[0]} px, "
          f"{fps:g} fps, {size} bytes ({episode.label}, seed {episode.seed})")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
