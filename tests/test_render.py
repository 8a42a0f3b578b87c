"""The rear-view renderer: pixels that pin the sign conventions, colours and validation."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from truckroll_env import render
from truckroll_env.render import TruckRenderer

W, H = 320, 200  # small frames keep the suite fast
DEG = math.pi / 180
F_MAX = 63e3


def inputs(**changes: Any) -> dict[str, Any]:
    """A quiet frame (upright, no force, no steering) with some fields changed."""
    base: dict[str, Any] = dict(
        phi=0.0,
        phi_uf=0.0,
        phi_ur=0.0,
        forces=[0.0, 0.0, 0.0, 0.0],
        force_max=F_MAX,
        load_transfer=[0.0, 0.0],
        steering=0.0,
        time=1.25,
        speed=60 / 3.6,
        manoeuvre="step steer",
        susp_roll_max=6 * DEG,
    )
    base.update(changes)
    return base


@pytest.fixture(scope="module")
def renderer() -> TruckRenderer:
    return TruckRenderer(W, H)


def mask(img: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    return np.all(img == np.array(colour, dtype=np.uint8), axis=-1)


def truck_panel(img: np.ndarray) -> np.ndarray:
    return img[:, : int(0.6 * img.shape[1])]


def side_panel(img: np.ndarray) -> np.ndarray:
    return img[:, int(0.68 * img.shape[1]) :]


def centroid_x(m: np.ndarray) -> float:
    assert m.sum() > 100, "too few pixels of the colour to locate"
    return float(np.nonzero(m)[1].mean())


def test_shape_and_dtype() -> None:
    for w, h in ((640, 400), (64, 64), (300, 97)):
        img = TruckRenderer(w, h).frame(**inputs(phi=0.01))
        assert img.shape == (h, w, 3)
        assert img.dtype == np.uint8


def test_default_size_is_640_by_400() -> None:
    r = TruckRenderer()
    assert (r.width, r.height) == (640, 400)


def test_same_inputs_same_pixels(renderer: TruckRenderer) -> None:
    kw = inputs(
        phi=0.02,
        phi_uf=0.005,
        phi_ur=0.004,
        forces=[1e4, -2e4, 7e4, -3e4],
        load_transfer=[0.5, -0.95],
        steering=0.03,
        susp_roll_max=0.01,
    )
    a = renderer.frame(**kw)
    renderer.frame(**inputs(phi=-0.05))  # no state carried between frames
    b = renderer.frame(**kw)
    c = TruckRenderer(W, H).frame(**kw)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)


def test_pixels_change_with_phi(renderer: TruckRenderer) -> None:
    a = renderer.frame(**inputs(phi=0.0))
    b = renderer.frame(**inputs(phi=0.5 * DEG))
    assert np.any(a != b)


def test_positive_phi_moves_body_to_viewers_right(renderer: TruckRenderer) -> None:
    """Rear view: positive phi (left turn, right tyres loaded) tilts the body top to the right."""
    cx = {
        p: centroid_x(mask(truck_panel(renderer.frame(**inputs(phi=p))), render.BODY_FILL))
        for p in (-1 * DEG, 0.0, 1 * DEG)
    }
    assert cx[1 * DEG] > cx[0.0] + 1.0
    assert cx[-1 * DEG] < cx[0.0] - 1.0
    # the upright body sits on the centre line, and +-phi shift it by the same amount
    assert cx[0.0] == pytest.approx(0.32 * W, abs=1.0)
    assert cx[1 * DEG] - cx[0.0] == pytest.approx(cx[0.0] - cx[-1 * DEG], abs=0.5)


def test_positive_axle_roll_puts_right_wheel_down(renderer: TruckRenderer) -> None:
    img = truck_panel(renderer.frame(**inputs(phi_ur=2 * DEG)))
    rows, cols = np.nonzero(mask(img, render.TYRE["r"]))
    centre = 0.32 * W
    assert rows[cols > centre].max() > rows[cols < centre].max()  # lower on screen on the right


@pytest.mark.parametrize("R", [0.9, 0.95, -0.9, 1.3, -2.0])
def test_liftoff_red_at_high_load_transfer(renderer: TruckRenderer, R: float) -> None:
    for lt in ([R, 0.0], [0.0, R]):
        img = renderer.frame(**inputs(load_transfer=lt))
        assert mask(side_panel(img), render.LIFTOFF_RED).sum() > 50


@pytest.mark.parametrize("R", [0.2, -0.2, 0.85, 0.0])
def test_no_liftoff_red_at_moderate_load_transfer(renderer: TruckRenderer, R: float) -> None:
    img = renderer.frame(**inputs(load_transfer=[R, R]))
    assert mask(img, render.LIFTOFF_RED).sum() == 0
    if R != 0.0:
        colour = render.LT_GREEN if abs(R) < 0.7 else render.LT_AMBER
        assert mask(side_panel(img), colour).sum() > 20


def test_load_transfer_bar_grows_with_sign(renderer: TruckRenderer) -> None:
    right = mask(side_panel(renderer.frame(**inputs(load_transfer=[0.5, 0.0]))), render.LT_GREEN)
    left = mask(side_panel(renderer.frame(**inputs(load_transfer=[-0.5, 0.0]))), render.LT_GREEN)
    assert centroid_x(right) > centroid_x(left)


def test_actuator_arrows_colour_by_sign_and_saturate(renderer: TruckRenderer) -> None:
    quiet = renderer.frame(**inputs())
    assert mask(quiet, render.PULL_RED).sum() == 0
    assert mask(quiet, render.PUSH_BLUE).sum() == 0
    # rear-left pulling at (and beyond) the relief limit: full red, on the viewer's left
    pull = truck_panel(renderer.frame(**inputs(forces=[0.0, 0.0, F_MAX, 0.0])))
    over = truck_panel(renderer.frame(**inputs(forces=[0.0, 0.0, 5 * F_MAX, 0.0])))
    np.testing.assert_array_equal(pull, over)
    red = mask(pull, render.PULL_RED)
    assert red.sum() > 20 and mask(pull, render.PUSH_BLUE).sum() == 0
    assert np.nonzero(red)[1].mean() < 0.32 * W
    # rear-right pushing: full blue, on the viewer's right
    push = truck_panel(renderer.frame(**inputs(forces=[0.0, 0.0, 0.0, -F_MAX])))
    blue = mask(push, render.PUSH_BLUE)
    assert blue.sum() > 20 and mask(push, render.PULL_RED).sum() == 0
    assert np.nonzero(blue)[1].mean() > 0.32 * W
    # a half force draws a shorter, paler arrow: no pixel of the full colour
    half = truck_panel(renderer.frame(**inputs(forces=[0.0, 0.0, 0.5 * F_MAX, 0.0])))
    assert mask(half, render.PULL_RED).sum() == 0
    assert np.any(half != quiet[:, : half.shape[1]])


def test_bump_stop_warning(renderer: TruckRenderer) -> None:
    limit = 2 * DEG
    at_limit = renderer.frame(**inputs(phi=limit, susp_roll_max=limit))  # |phi - phi_u| == limit
    beyond = renderer.frame(
        **inputs(phi=1.01 * limit, phi_uf=0.0, phi_ur=0.02 * limit, susp_roll_max=limit)
    )
    assert mask(truck_panel(at_limit), render.WARN_RED).sum() == 0
    assert mask(truck_panel(beyond), render.WARN_RED).sum() > 20


def test_steering_needle_swings_left_for_left_steer(renderer: TruckRenderer) -> None:
    def needle_x(steer: float) -> float:
        img = side_panel(renderer.frame(**inputs(steering=steer)))
        return float(np.nonzero(mask(img, render.WARN_RED))[1].mean())

    assert needle_x(3 * DEG) < needle_x(0.0) < needle_x(-3 * DEG)
    assert needle_x(100 * DEG) == needle_x(2 * render.STEER_RANGE_DEG * DEG)  # clipped


@pytest.mark.parametrize("field", ["width", "height"])
@pytest.mark.parametrize("bad", [63, 0, -640, 640.0, "640", None, True])
def test_bad_size_raises(field: str, bad: Any) -> None:
    with pytest.raises(ValueError, match=field):
        TruckRenderer(**{field: bad})


def test_numpy_int_size_is_accepted() -> None:
    assert TruckRenderer(np.int64(64), np.int32(80)).frame(**inputs()).shape == (80, 64, 3)


SCALARS = ["phi", "phi_uf", "phi_ur", "force_max", "steering", "time", "speed", "susp_roll_max"]


@pytest.mark.parametrize("field", SCALARS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "x", None])
def test_non_finite_scalar_raises_naming_field(
    renderer: TruckRenderer, field: str, bad: Any
) -> None:
    with pytest.raises(ValueError, match=rf"^{field} "):
        renderer.frame(**inputs(**{field: bad}))


@pytest.mark.parametrize(
    ("field", "bad", "pattern"),
    [
        ("forces", [0.0, math.nan, 0.0, 0.0], r"forces\[1\] \(fr\)"),
        ("forces", np.array([0.0, 0.0, 0.0, math.inf]), r"forces\[3\] \(rr\)"),
        ("forces", [0.0, 0.0, 0.0], "forces must have 4"),
        ("forces", 5.0, "forces"),
        ("load_transfer", [math.nan, 0.0], r"load_transfer\[0\] \(R_f\)"),
        ("load_transfer", [0.1, 0.2, 0.3], "load_transfer must have 2"),
        ("force_max", 0.0, "force_max must be positive"),
        ("susp_roll_max", -0.1, "susp_roll_max must be positive"),
    ],
)
def test_bad_sequences_and_limits_raise(
    renderer: TruckRenderer, field: str, bad: Any, pattern: str
) -> None:
    with pytest.raises(ValueError, match=pattern):
        renderer.frame(**inputs(**{field: bad}))


def test_manoeuvre_must_be_a_string(renderer: TruckRenderer) -> None:
    with pytest.raises(TypeError, match="manoeuvre"):
        renderer.frame(**inputs(manoeuvre=3))


def test_extreme_finite_inputs_draw() -> None:
    r = TruckRenderer(64, 64)
    img = r.frame(
        **inputs(
            phi=1e3,
            phi_uf=-1e3,
            forces=[1e12, -1e12, 0, 0],
            load_transfer=[1e9, -1e9],
            steering=-1e3,
            time=-1e9,
            speed=1e9,
            manoeuvre="x" * 500,
            susp_roll_max=1e-12,
        )
    )
    assert img.shape == (64, 64, 3)


def test_show_headless_keeps_last_image_and_opens_nothing(renderer: TruckRenderer) -> None:
    import matplotlib

    if matplotlib.get_backend().lower() != "agg":
        pytest.skip("needs the Agg backend (headless)")
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    r = TruckRenderer(W, H)
    img = r.frame(**inputs(phi=0.01))
    r.show(img)
    assert plt.get_fignums() == before
    np.testing.assert_array_equal(r.last_image, img)
    img[:] = 0  # the renderer kept a copy
    assert r.last_image is not None and r.last_image.any()
    with pytest.raises(ValueError, match="shape"):
        r.show(np.zeros((10, 10), dtype=np.uint8))
    r.close()
    r.close()
