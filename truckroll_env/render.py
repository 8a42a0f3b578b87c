"""A rear-view picture of the truck for ``render_mode="rgb_array"`` and ``"human"`` (Pillow only).

:class:`TruckRenderer` draws one frame from the roll state, the four actuator forces, the two
normalised load transfers and the steering angle. It is a pure function of its inputs (same
inputs, same pixels) and takes a few milliseconds per 640 x 400 frame
(``python benchmarks/bench_render.py``).

Sign conventions (those of ``docs/model.md`` s.1-2):

- The view is from behind the truck, so the truck's right side is on the viewer's right.
- Positive roll ``phi`` is outward roll in a LEFT turn and loads the RIGHT tyres: positive ``phi``
  tilts the body top towards the viewer's right (the body's right side goes down), so the
  centroid of the body moves right. Axle roll ``phi_uf``, ``phi_ur`` has the same sense
  (positive: right wheel down, left wheel up).
- Positive steering ``delta_f`` steers left: the gauge needle swings to the left ("L").
- Positive load transfer ``R`` loads the right tyres: its bar grows to the right; the left wheel
  lifts off at ``R = +1``.
- Actuator force ``F_j = A_p dP_j`` (docs/model.md s.2) is positive in TENSION (pull). The model's roll
  moment ``M_f = l_act A_p (dP_fr - dP_fl)`` raises ``phi`` (body right side down), so a positive
  ``dP_fr`` pulls the body's right side down onto the axle and a positive ``dP_fl`` pulls its left
  side down: positive force pulls body and axle together on both sides. Pull is drawn red with the
  arrow heads pointing inwards, push (``F < 0``) blue with the heads pointing outwards.

What is drawn:

- The road line, then the front axle assembly (behind, drawn lighter) and the rear axle assembly
  (in front), each rotated by its axle roll about the ground contact centre, wheels at
  +-``HALF_TRACK`` m; the body box (``BODY_WIDTH`` x ``BODY_HEIGHT`` m) rotated by ``phi`` about
  the roll centre ``ROLL_CENTRE_HEIGHT`` m above the ground. A dashed vertical line marks upright.
- Every roll angle is drawn multiplied by :data:`ROLL_EXAGGERATION` (x3) so that sub-degree roll
  is visible; the header says so. The numbers printed are the true angles.
- Four actuators at +-``ACTUATOR_HALF_SPACING`` m between body and axle, with one force arrow
  each: length and colour saturate at ``|F| = force_max`` (a saturated arrow gets a black
  outline). The front arrows are drawn ``FRONT_ARROW_INSET`` m inboard of their actuators and
  lighter, so that they do not hide behind the rear ones.
- Two load-transfer bars ``R_f``, ``R_r`` on the right (scale -1.2 to 1.2, lift-off lines at +-1):
  green, orange from ``|R| >= 0.7``, red (:data:`LIFTOFF_RED`) from ``|R| >= 0.9``.
- A steering gauge (front-wheel angle, +-``STEER_RANGE_DEG`` deg full scale, the needle clipped).
- Text: time, speed (km/h), manoeuvre, body roll (deg), suspension roll ``phi - phi_u`` of each
  axle against the bump-stop limit, and a red warning when ``|phi - phi_u| > susp_roll_max``.

Inputs are SI (rad, N, s, m/s); only the labels use degrees and km/h.
"""

from __future__ import annotations

import math
import operator
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from truckroll_env.units import DEG, KMH

#: Factor by which every roll angle (body and axles) is multiplied in the drawing.
ROLL_EXAGGERATION = 3.0

# Geometry of the drawing, m (rear view; x to the viewer's right, y up, origin at the ground
# contact centre).
HALF_TRACK = 0.93  # wheel centre to truck centre (docs/model.md's l_w)
TYRE_WIDTH = 0.40  # a dual-tyre pair
TYRE_DIAMETER = 1.0
AXLE_HEIGHT = 0.53  # axle centre above ground (docs/model.md's h_uf, h_ur)
AXLE_BEAM_HALF_HEIGHT = 0.08
ROLL_CENTRE_HEIGHT = 0.83  # docs/model.md's r
BODY_WIDTH = 2.4
BODY_HEIGHT = 2.5
BODY_BOTTOM = 1.15  # body floor above ground (upright)
ACTUATOR_HALF_SPACING = 0.5  # docs/model.md's l_act
FRONT_ARROW_INSET = 0.17
ARROW_MAX_HALF_LENGTH = 0.42  # half length of an arrow at |F| = force_max
ARROW_HALF_WIDTH = 0.035
ARROW_HEAD_LENGTH = 0.13
ARROW_HEAD_HALF_WIDTH = 0.085
_VIEW_HALF_WIDTH = 2.7  # visible world, m
_VIEW_BOTTOM = -0.45
_VIEW_TOP = 4.15

#: Full scale of the steering gauge, deg of front-wheel angle.
STEER_RANGE_DEG = 10.0
_GAUGE_SPAN = 80.0 * DEG  # needle deflection at full scale, from vertical
#: Load-transfer bar scale: the bar spans -LT_SCALE..LT_SCALE.
LT_SCALE = 1.2
LT_ORANGE = 0.7
LT_RED = 0.9

# Colours (RGB).
BACKGROUND = (248, 248, 246)
GROUND = (218, 212, 196)
ROAD = (60, 60, 60)
TEXT = (20, 20, 20)
MUTED = (120, 120, 120)
BODY_FILL = (232, 188, 72)  # used by nothing else: the tests find the body by this colour
BODY_EDGE = (110, 84, 30)
TAIL_LIGHT = (170, 35, 35)
TYRE = {"r": (38, 38, 38), "f": (150, 150, 150)}
RIM = {"r": (150, 150, 150), "f": (205, 205, 205)}
AXLE = {"r": (85, 85, 85), "f": (185, 185, 185)}
CYLINDER = {"r": (105, 105, 105), "f": (195, 195, 195)}
PUSH_BLUE = (30, 90, 220)
PULL_RED = (215, 60, 30)
ARROW_NEUTRAL = (200, 200, 200)
LT_GREEN = (60, 160, 80)
LT_AMBER = (240, 150, 20)
LIFTOFF_RED = (220, 20, 20)
WARN_RED = (200, 0, 0)
_FRONT_FADE = 0.45  # front arrows: fraction of the way to the background colour

_MIN_SIZE = 64
_MANOEUVRE_MAX_CHARS = 40


def _check_size(name: str, value: Any) -> int:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be an int >= {_MIN_SIZE}, got {value!r}")
    try:
        n = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be an int >= {_MIN_SIZE}, got {value!r}") from None
    if n < _MIN_SIZE:
        raise ValueError(f"{name} must be an int >= {_MIN_SIZE}, got {value!r}")
    return n


def _finite(name: str, value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def _finite_seq(name: str, values: Any, n: int, labels: Sequence[str]) -> list[float]:
    try:
        items = list(values)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of {n} numbers, got {values!r}") from None
    if len(items) != n:
        raise ValueError(
            f"{name} must have {n} entries ({', '.join(labels)}), got {len(items)}: {values!r}"
        )
    return [_finite(f"{name}[{k}] ({labels[k]})", v) for k, v in enumerate(items)]


def _load_font(size: int) -> Any:
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, ImportError, OSError, AttributeError):  # no FreeType, or an old Pillow
        return ImageFont.load_default()


def _lerp(a: tuple[int, int, int], b: tuple[int, int, int], t: float) -> tuple[int, int, int]:
    t = min(max(t, 0.0), 1.0)
    return (
        round(a[0] + (b[0] - a[0]) * t),
        round(a[1] + (b[1] - a[1]) * t),
        round(a[2] + (b[2] - a[2]) * t),
    )


def _rotate(
    points: Sequence[tuple[float, float]], angle: float, pivot: tuple[float, float]
) -> list[tuple[float, float]]:
    """Rotate world points (m) about ``pivot``; positive ``angle`` turns the top to the right."""
    c, s = math.cos(angle), math.sin(angle)
    px, py = pivot
    return [(px + (x - px) * c + (y - py) * s, py - (x - px) * s + (y - py) * c) for x, y in points]


def _box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def _rect(draw: ImageDraw.ImageDraw, x0: float, y0: float, x1: float, y1: float, **kw: Any) -> None:
    """``draw.rectangle`` with the corners put in order (Pillow rejects x1 < x0)."""
    draw.rectangle((min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)), **kw)


class TruckRenderer:
    """Draws rear-view frames of the truck; optionally shows them in a matplotlib window.

    :param width: image width, px (an int >= 64).
    :param height: image height, px (an int >= 64).
    :raises ValueError: if ``width`` or ``height`` is not an int >= 64.

    >>> r = TruckRenderer(320, 200)
    >>> img = r.frame(phi=0.01, phi_uf=0.003, phi_ur=0.002, forces=[1e4, -1e4, 2e4, -2e4],
    ...               force_max=63e3, load_transfer=[0.3, 0.4], steering=0.02, time=1.5,
    ...               speed=16.7, manoeuvre="step steer", susp_roll_max=0.105)
    >>> img.shape, img.dtype.name
    ((200, 320, 3), 'uint8')
    """

    def __init__(self, width: int = 640, height: int = 400) -> None:
        self.width = _check_size("width", width)
        self.height = _check_size("height", height)
        self._last_image: np.ndarray | None = None
        self._fig: Any = None
        self._ax: Any = None
        self._im: Any = None
        self._display_failed = False
        self._layout()
        self._background = self._draw_background()

    # ------------------------------------------------------------------ layout and static parts

    def _layout(self) -> None:
        W, H = self.width, self.height
        self._fs = max(7, round(H / 32))  # font size, px
        self._font = _load_font(self._fs)
        self._lh = self._fs + 3  # line height, px
        self._margin = max(2, round(0.012 * W))
        self._header_h = self._margin + 3 * self._lh
        # truck panel: x in [0, tw), y in [header_h, H)
        self._tw = round(0.64 * W)
        avail_h = H - self._header_h - self._margin
        self._scale = max(
            1e-3, min(self._tw / (2 * _VIEW_HALF_WIDTH), avail_h / (_VIEW_TOP - _VIEW_BOTTOM))
        )  # px per m
        self._ox = self._tw / 2
        self._oy = H - self._margin + _VIEW_BOTTOM * self._scale  # pixel row of the ground
        # right panel
        m = self._margin
        self._px0 = self._tw + 2 * m
        self._px1 = W - 2 * m
        y = self._header_h
        self._lt_title_y = y
        y += self._lh + m
        self._bar_h = max(4, round(0.035 * H))
        self._bars_y: list[tuple[float, float]] = []  # (label row, bar top) per bar
        for _ in range(2):
            self._bars_y.append((y, y + self._lh))
            y += self._lh + self._bar_h + 2 * m + 2
        self._force_y = y
        y += 4 * self._lh + m
        gauge_r = max(4.0, min((self._px1 - self._px0) / 2 - m, 0.17 * H))
        self._gauge_r = gauge_r
        self._gauge_c = ((self._px0 + self._px1) / 2, H - 2 * m - 1.3 * self._lh)

    def _to_px(self, points: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
        s, ox, oy = self._scale, self._ox, self._oy
        return [(ox + x * s, oy - y * s) for x, y in points]

    def _bar_x(self, value: float) -> float:
        v = min(max(value, -LT_SCALE), LT_SCALE)
        return self._px0 + (v + LT_SCALE) / (2 * LT_SCALE) * (self._px1 - self._px0)

    def _text_centred(
        self, draw: ImageDraw.ImageDraw, x: float, y: float, text: str, fill: Any
    ) -> None:
        draw.text(
            (x - draw.textlength(text, font=self._font) / 2, y), text, fill=fill, font=self._font
        )

    def _draw_background(self) -> Image.Image:
        img = Image.new("RGB", (self.width, self.height), BACKGROUND)
        d = ImageDraw.Draw(img)
        H, s = self.height, self._scale
        # ground and road line
        _rect(d, 0, self._oy, self._tw - 1, H - 1, fill=GROUND)
        d.line([(0, self._oy), (self._tw - 1, self._oy)], fill=ROAD, width=max(1, round(s * 0.03)))
        # dashed upright reference through the roll centre
        dash = max(2.0, 0.12 * s)
        y = self._oy
        top = self._oy - _VIEW_TOP * s
        while y > top:
            d.line([(self._ox, y), (self._ox, max(top, y - dash))], fill=MUTED, width=1)
            y -= 2 * dash
        # panel divider
        d.line([(self._tw, self._header_h), (self._tw, H - 1)], fill=(200, 200, 200), width=1)
        # load-transfer scales: frame, zero tick, lift-off lines
        d.text(
            (self._px0, self._lt_title_y),
            "load transfer (lift-off at |R|=1)",
            fill=TEXT,
            font=self._font,
        )
        for _, bar_top in self._bars_y:
            _rect(d, self._px0, bar_top, self._px1, bar_top + self._bar_h, outline=MUTED)
        # steering gauge dial
        cx, cy = self._gauge_c
        r = self._gauge_r
        for k, deg in enumerate((-10, -5, 0, 5, 10)):
            th = -deg / STEER_RANGE_DEG * _GAUGE_SPAN  # positive steering swings left
            inner = r * (0.8 if k % 2 == 0 else 0.88)
            d.line(
                [
                    (cx + inner * math.sin(th), cy - inner * math.cos(th)),
                    (cx + r * math.sin(th), cy - r * math.cos(th)),
                ],
                fill=MUTED,
                width=1,
            )
        d.arc((cx - r, cy - r, cx + r, cy + r), start=180 + 10, end=360 - 10, fill=MUTED)
        d.text((cx - r - self._fs * 0.2, cy - self._lh * 0.6), "L", fill=TEXT, font=self._font)
        d.text((cx + r - self._fs * 0.5, cy - self._lh * 0.6), "R", fill=TEXT, font=self._font)
        d.text(
            (self._px0, self._force_y + 3 * self._lh),
            "arrows: blue push, red pull",
            fill=MUTED,
            font=self._font,
        )
        return img

    # ------------------------------------------------------------------------------- a frame

    def frame(
        self,
        *,
        phi: float,
        phi_uf: float,
        phi_ur: float,
        forces: Sequence[float],
        force_max: float,
        load_transfer: Sequence[float],
        steering: float,
        time: float,
        speed: float,
        manoeuvre: str,
        susp_roll_max: float,
    ) -> np.ndarray:
        """Draw one frame.

        :param phi: body (sprung-mass) roll about the roll axis, rad; positive tilts the body top
            to the viewer's right.
        :param phi_uf: front axle roll, rad (same sense as ``phi``).
        :param phi_ur: rear axle roll, rad.
        :param forces: the four actuator forces ``F = A_p dP`` in the order fl, fr, rl, rr, N;
            positive is tension (pull), negative push.
        :param force_max: the relief-limited force ``A_p P_s``, N (> 0); arrows saturate there.
        :param load_transfer: ``(R_f, R_r)``, normalised load transfer (-); a wheel lifts off at
            ``|R| = 1``, positive loads the right tyres.
        :param steering: front-wheel angle, rad; positive steers left.
        :param time: simulation time, s.
        :param speed: forward speed, m/s (labelled in km/h).
        :param manoeuvre: name of the manoeuvre (shown in the header).
        :param susp_roll_max: bump-stop limit on ``|phi - phi_u|``, rad (> 0).
        :return: the image, ``(height, width, 3)`` uint8 RGB.
        :raises ValueError: naming the field if an input is not finite (or a force, load
            transfer entry is missing), or ``force_max`` / ``susp_roll_max`` is not positive.
        :raises TypeError: if ``manoeuvre`` is not a str.
        """
        phi = _finite("phi", phi)
        phi_uf = _finite("phi_uf", phi_uf)
        phi_ur = _finite("phi_ur", phi_ur)
        F = _finite_seq("forces", forces, 4, ("fl", "fr", "rl", "rr"))
        force_max = _finite("force_max", force_max)
        if force_max <= 0:
            raise ValueError(f"force_max must be positive, got {force_max!r}")
        R = _finite_seq("load_transfer", load_transfer, 2, ("R_f", "R_r"))
        steering = _finite("steering", steering)
        time = _finite("time", time)
        speed = _finite("speed", speed)
        susp_roll_max = _finite("susp_roll_max", susp_roll_max)
        if susp_roll_max <= 0:
            raise ValueError(f"susp_roll_max must be positive, got {susp_roll_max!r}")
        if not isinstance(manoeuvre, str):
            raise TypeError(f"manoeuvre must be a str, got {type(manoeuvre).__name__}")

        img = self._background.copy()
        d = ImageDraw.Draw(img)
        k = ROLL_EXAGGERATION
        susp = {"f": phi - phi_uf, "r": phi - phi_ur}
        over = [a for a in ("f", "r") if abs(susp[a]) > susp_roll_max]

        # axles: front (behind, lighter) first, then rear; body; actuators; arrows on top
        attach: dict[str, list[tuple[float, float]]] = {}
        for axle, phi_u in (("f", phi_uf), ("r", phi_ur)):
            attach[axle] = self._draw_axle(d, axle, k * phi_u)
        body_attach = self._draw_body(d, k * phi)
        for axle in ("f", "r"):
            for side in range(2):
                a, b = attach[axle][side], body_attach[side]
                d.line(
                    self._to_px([a, b]),
                    fill=CYLINDER[axle],
                    width=max(1, round(0.08 * self._scale)),
                )
        for axle, (j0, j1) in (("f", (0, 1)), ("r", (2, 3))):
            for side, j in ((0, j0), (1, j1)):
                self._draw_arrow(
                    d, axle, attach[axle][side], body_attach[side], side, F[j] / force_max
                )
        rc = self._to_px([(0.0, ROLL_CENTRE_HEIGHT)])[0]
        rr = max(1.5, 0.05 * self._scale)
        d.ellipse((rc[0] - rr, rc[1] - rr, rc[0] + rr, rc[1] + rr), fill=TEXT)

        self._draw_text(d, phi, susp, susp_roll_max, over, time, speed, manoeuvre)
        self._draw_load_transfer(d, R)
        self._draw_forces(d, F, force_max)
        self._draw_gauge(d, steering)
        return np.array(img, dtype=np.uint8)

    def _draw_axle(
        self, d: ImageDraw.ImageDraw, axle: str, angle: float
    ) -> list[tuple[float, float]]:
        """Draw one axle with its wheels; return its actuator mounts (left, right), world m."""
        pivot = (0.0, 0.0)
        beam = _box(
            -HALF_TRACK,
            AXLE_HEIGHT - AXLE_BEAM_HALF_HEIGHT,
            HALF_TRACK,
            AXLE_HEIGHT + AXLE_BEAM_HALF_HEIGHT,
        )
        d.polygon(self._to_px(_rotate(beam, angle, pivot)), fill=AXLE[axle])
        hw = TYRE_WIDTH / 2
        for x in (-HALF_TRACK, HALF_TRACK):
            tyre = _box(x - hw, 0.0, x + hw, TYRE_DIAMETER)
            d.polygon(self._to_px(_rotate(tyre, angle, pivot)), fill=TYRE[axle])
            rim = _box(x - 0.35 * hw, AXLE_HEIGHT - 0.2, x + 0.35 * hw, AXLE_HEIGHT + 0.2)
            d.polygon(self._to_px(_rotate(rim, angle, pivot)), fill=RIM[axle])
        mounts = [
            (-ACTUATOR_HALF_SPACING, AXLE_HEIGHT + AXLE_BEAM_HALF_HEIGHT),
            (ACTUATOR_HALF_SPACING, AXLE_HEIGHT + AXLE_BEAM_HALF_HEIGHT),
        ]
        return _rotate(mounts, angle, pivot)

    def _draw_body(self, d: ImageDraw.ImageDraw, angle: float) -> list[tuple[float, float]]:
        """Draw the body box; return its actuator mounts (left, right), world m."""
        pivot = (0.0, ROLL_CENTRE_HEIGHT)
        hw, y0, y1 = BODY_WIDTH / 2, BODY_BOTTOM, BODY_BOTTOM + BODY_HEIGHT
        d.polygon(
            self._to_px(_rotate(_box(-hw, y0, hw, y1), angle, pivot)),
            fill=BODY_FILL,
            outline=BODY_EDGE,
            width=max(1, round(0.03 * self._scale)),
        )
        d.line(
            self._to_px(_rotate([(0.0, y0 + 0.12), (0.0, y1 - 0.12)], angle, pivot)),
            fill=BODY_EDGE,
            width=1,
        )
        for x in (-hw + 0.12, hw - 0.34):
            lamp = _box(x, y0 + 0.12, x + 0.22, y0 + 0.26)
            d.polygon(self._to_px(_rotate(lamp, angle, pivot)), fill=TAIL_LIGHT)
        mounts = [(-ACTUATOR_HALF_SPACING, y0), (ACTUATOR_HALF_SPACING, y0)]
        return _rotate(mounts, angle, pivot)

    def _draw_arrow(
        self,
        d: ImageDraw.ImageDraw,
        axle: str,
        bottom: tuple[float, float],
        top: tuple[float, float],
        side: int,
        ratio: float,
    ) -> None:
        """Force arrow along the actuator from ``bottom`` (axle) to ``top`` (body), world m.

        :param ratio: ``F / force_max`` (-); positive pull, negative push; saturates at +-1.
        """
        frac = min(abs(ratio), 1.0)
        if frac < 0.01:
            return
        ux, uy = top[0] - bottom[0], top[1] - bottom[1]
        norm = math.hypot(ux, uy) or 1.0
        ux, uy = ux / norm, uy / norm
        nx, ny = uy, -ux  # normal
        mx, my = (top[0] + bottom[0]) / 2, (top[1] + bottom[1]) / 2
        if axle == "f":  # inboard, so the rear arrow does not hide it
            inward = 1.0 if side == 0 else -1.0
            mx += inward * FRONT_ARROW_INSET
        pull = ratio > 0
        colour = _lerp(ARROW_NEUTRAL, PULL_RED if pull else PUSH_BLUE, 0.3 + 0.7 * frac)
        if axle == "f":
            colour = _lerp(colour, BACKGROUND, _FRONT_FADE)
        outline = TEXT if frac >= 1.0 else None
        hl = frac * ARROW_MAX_HALF_LENGTH
        head = min(ARROW_HEAD_LENGTH, hl)
        w, hw = ARROW_HALF_WIDTH, ARROW_HEAD_HALF_WIDTH
        inner = hl - head
        shaft = [
            (mx + ux * inner + nx * w, my + uy * inner + ny * w),
            (mx - ux * inner + nx * w, my - uy * inner + ny * w),
            (mx - ux * inner - nx * w, my - uy * inner - ny * w),
            (mx + ux * inner - nx * w, my + uy * inner - ny * w),
        ]
        if inner > 0:
            d.polygon(self._to_px(shaft), fill=colour, outline=outline)
        for sgn in (1.0, -1.0):
            base, tip = (inner, hl) if not pull else (hl, inner)
            bx, by = mx + sgn * ux * base, my + sgn * uy * base
            tx, ty = mx + sgn * ux * tip, my + sgn * uy * tip
            tri = [(tx, ty), (bx + nx * hw, by + ny * hw), (bx - nx * hw, by - ny * hw)]
            d.polygon(self._to_px(tri), fill=colour, outline=outline)

    def _draw_text(
        self,
        d: ImageDraw.ImageDraw,
        phi: float,
        susp: dict[str, float],
        limit: float,
        over: list[str],
        time: float,
        speed: float,
        manoeuvre: str,
    ) -> None:
        m, lh, f = self._margin, self._lh, self._font
        name = (
            manoeuvre
            if len(manoeuvre) <= _MANOEUVRE_MAX_CHARS
            else (manoeuvre[: _MANOEUVRE_MAX_CHARS - 3] + "...")
        )
        d.text(
            (m, m), f"t = {time:.2f} s    v = {speed / KMH:.1f} km/h    {name}", fill=TEXT, font=f
        )
        d.text(
            (m, m + lh),
            f"body roll {phi / DEG:+.2f} deg    (roll angles drawn x{ROLL_EXAGGERATION:g})",
            fill=TEXT,
            font=f,
        )
        d.text(
            (m, m + 2 * lh),
            f"susp roll f {susp['f'] / DEG:+.2f}  r {susp['r'] / DEG:+.2f} deg"
            f"  (limit {limit / DEG:.2f})",
            fill=WARN_RED if over else TEXT,
            font=f,
        )
        if over:
            which = " and ".join({"f": "front", "r": "rear"}[a] for a in over)
            # in the ground strip below the road, where nothing else is drawn
            y = self._oy + max(1.0, (self.height - self._oy - lh) / 2)
            s = 0.8 * self._fs  # a solid warning triangle, then the text
            d.polygon([(m, y + s), (m + s, y + s), (m + s / 2, y)], fill=WARN_RED)
            d.text(
                (m + 1.4 * s, y),
                f"BUMP STOP: |phi - phi_u| > limit ({which})",
                fill=WARN_RED,
                font=f,
            )

    def _draw_load_transfer(self, d: ImageDraw.ImageDraw, R: list[float]) -> None:
        zero = self._bar_x(0.0)
        for (label_y, top), name, value in zip(self._bars_y, ("R_f", "R_r"), R, strict=True):
            mag = abs(value)
            colour = LIFTOFF_RED if mag >= LT_RED else LT_AMBER if mag >= LT_ORANGE else LT_GREEN
            text = f"{name} {value:+.2f}" + ("  LIFT-OFF" if mag >= 1.0 else "")
            d.text(
                (self._px0, label_y),
                text,
                fill=LIFTOFF_RED if mag >= 1.0 else TEXT,
                font=self._font,
            )
            bot = top + self._bar_h
            _rect(d, zero, top + 1, self._bar_x(value), bot - 1, fill=colour)
            d.line([(zero, top), (zero, bot)], fill=MUTED, width=1)
            for lim in (-1.0, 1.0):
                x = self._bar_x(lim)
                d.line([(x, top - 2), (x, bot + 2)], fill=TEXT, width=2)

    def _draw_forces(self, d: ImageDraw.ImageDraw, F: list[float], force_max: float) -> None:
        x, y, lh, f = self._px0, self._force_y, self._lh, self._font
        d.text((x, y), f"actuator force kN (max {force_max / 1e3:.1f})", fill=TEXT, font=f)
        for row, (a, b) in enumerate(((0, 1), (2, 3))):
            names = ("fl", "fr", "rl", "rr")
            d.text(
                (x, y + (row + 1) * lh),
                f"{names[a]} {F[a] / 1e3:+7.1f}   {names[b]} {F[b] / 1e3:+7.1f}",
                fill=TEXT,
                font=f,
            )

    def _draw_gauge(self, d: ImageDraw.ImageDraw, steering: float) -> None:
        cx, cy = self._gauge_c
        r = self._gauge_r
        deg = steering / DEG
        th = -min(max(deg / STEER_RANGE_DEG, -1.0), 1.0) * _GAUGE_SPAN
        d.line(
            [(cx, cy), (cx + 0.92 * r * math.sin(th), cy - 0.92 * r * math.cos(th))],
            fill=WARN_RED,
            width=max(1, round(r / 30)),
        )
        hub = max(1.5, r / 14)
        d.ellipse((cx - hub, cy - hub, cx + hub, cy + hub), fill=TEXT)
        side = "L" if deg > 0 else "R" if deg < 0 else ""
        self._text_centred(
            d, cx, cy + 0.3 * self._lh, f"steer {deg:+.2f} deg {side}".rstrip(), TEXT
        )

    # ---------------------------------------------------------------------------- the window

    @property
    def last_image(self) -> np.ndarray | None:
        """A copy of the image last passed to :meth:`show`, or None."""
        return self._last_image

    def show(self, image: np.ndarray) -> None:
        """Show ``image`` in a matplotlib window, updated in place (``render_mode="human"``).

        With a non-interactive backend (Agg, headless) it only keeps the image
        (:attr:`last_image`) and opens nothing.

        :param image: ``(H, W, 3)`` uint8 RGB, as returned by :meth:`frame`.
        :raises ValueError: if ``image`` is not an ``(H, W, 3)`` array.
        """
        arr = np.asarray(image)
        if arr.ndim != 3 or arr.shape[2] != 3:
            raise ValueError(f"image must have shape (H, W, 3), got {arr.shape}")
        self._last_image = arr.copy()
        if self._display_failed:
            return
        import matplotlib
        import matplotlib.pyplot as plt

        if not _backend_is_interactive(matplotlib.get_backend()):
            return
        try:
            if self._fig is None or not plt.fignum_exists(self._fig.number):
                plt.ion()
                self._fig, self._ax = plt.subplots(figsize=(arr.shape[1] / 100, arr.shape[0] / 100))
                self._ax.set_axis_off()
                self._fig.subplots_adjust(0, 0, 1, 1)
                self._im = None
            if self._im is None or self._im.get_array().shape != arr.shape:
                self._ax.clear()
                self._ax.set_axis_off()
                self._im = self._ax.imshow(self._last_image, interpolation="nearest")
            else:
                self._im.set_data(self._last_image)
            plt.pause(0.001)
        except Exception as exc:  # a display that fails (no X server, Tk error): keep the image
            self._display_failed = True
            warnings.warn(
                f"TruckRenderer.show: no display ({exc}); showing nothing",
                RuntimeWarning,
                stacklevel=2,
            )

    def close(self) -> None:
        """Close the window, if one is open. Safe to call more than once."""
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
        self._fig = self._ax = self._im = None


def _backend_is_interactive(backend: str) -> bool:
    """Whether a matplotlib backend name can open a window."""
    try:
        from matplotlib.backends import BackendFilter, backend_registry

        non_interactive = backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE)
    except ImportError:  # matplotlib < 3.9
        from matplotlib import rcsetup

        non_interactive = rcsetup.non_interactive_bk
    return backend.lower() not in {b.lower() for b in non_interactive}
