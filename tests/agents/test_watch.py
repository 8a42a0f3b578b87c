"""agents.evaluation.watch: the GIF and MP4 hold the expected frames at the expected size, a checkpoint is
watched beside a baseline, and bad policies, cases and options are errors (exit 2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from agents.evaluation import watch
from agents.evaluation.watch import (
    DIVIDER_PX,
    compose,
    load_policies,
    main,
    make_episode,
    panel_size,
    record,
)

# a short case: 1 s of dlc_80 at dt = 0.02 s is 50 control steps; every 5th kept: 10 frames
SHORT = ["--case", "dlc_80", "--seconds", "1", "--every", "5", "--scale", "0.25"]
PANEL_W, PANEL_H = 160, 100  # 640 x 400 at scale 0.25
STRIP = 17  # label strip: a 9 px font + 8 px


def test_gif_has_one_frame_per_kept_step_and_the_panels_side_by_side(tmp_path: Path) -> None:
    out = tmp_path / "dlc.gif"
    assert main(["lqr_ff", "zero", *SHORT, "--out", str(out)]) == 0
    with Image.open(out) as gif:
        assert gif.n_frames == 10
        assert gif.size == (2 * PANEL_W + DIVIDER_PX, PANEL_H + STRIP)
        assert gif.info["duration"] == 100  # 50 steps/s / 5 = 10 frames/s: real time
        gif.seek(9)
        last = np.asarray(gif.convert("RGB"))
    divider = last[STRIP:, PANEL_W : PANEL_W + DIVIDER_PX]
    assert (divider == watch._DIVIDER).all()


def test_fps_option_sets_the_gif_delay(tmp_path: Path) -> None:
    out = tmp_path / "fast.gif"
    assert main(["zero", *SHORT, "--fps", "20", "--out", str(out)]) == 0
    with Image.open(out) as gif:
        assert gif.info["duration"] == 50
        assert gif.size == (PANEL_W, PANEL_H + STRIP)


def test_mp4_is_an_h264_file_of_even_size(tmp_path: Path) -> None:
    import imageio.v2 as imageio

    out = tmp_path / "dlc.mp4"
    assert main(["lqr_ff", "zero", *SHORT, "--out", str(out)]) == 0
    head = out.read_bytes()[:12]
    assert head[4:8] == b"ftyp"
    with imageio.get_reader(out, format="FFMPEG") as reader:
        first = reader.get_data(0)
        assert reader.count_frames() == 10
    # 322 x 117 padded to even sides (yuv420p), not rescaled
    assert first.shape == (PANEL_H + STRIP + 1, 2 * PANEL_W + DIVIDER_PX, 3)


def test_every_step_is_a_frame_and_seconds_cut_the_episode() -> None:
    frames = record(load_policies(["zero"]), make_episode("dlc_60"), every=1, scale=0.2,
                    seconds=0.3)  # fmt: skip
    assert len(frames) == 15  # 0.3 s / 0.02 s
    assert frames[0].shape == (80 + STRIP, 128, 3)


def test_a_shorter_episode_holds_its_last_frame() -> None:
    a = [np.full((4, 3, 3), k, dtype=np.uint8) for k in range(5)]
    b = [np.full((4, 3, 3), 100 + k, dtype=np.uint8) for k in range(2)]
    out = compose([a, b], ["a", "b"])
    assert len(out) == 5
    right = out[4][-4:, 3 + DIVIDER_PX :]
    assert (right == 101).all()
    assert (out[4][-4:, :3] == 4).all()


def test_case_options_are_overridden_and_manoeuvres_need_no_case() -> None:
    ep = make_episode("dlc_80", speed_kmh=70.0, direction=-1)
    assert ep.seed == 10_002
    assert ep.options["speed_kmh"] == 70.0 and ep.options["direction"] == -1
    assert ep.options["manoeuvre"] == "dlc" and ep.options["amplitude_deg"] == 2.2
    free = make_episode(manoeuvre="fishhook", speed_kmh=75.0, onset_s=1.5, seed=3)
    assert free.options == {"manoeuvre": "fishhook", "speed_kmh": 75.0, "onset_s": 1.5}
    assert free.seed == 3


def test_bad_names_cases_and_options_are_value_errors() -> None:
    with pytest.raises(ValueError, match="neither a baseline"):
        load_policies(["lqr_fff"])
    with pytest.raises(ValueError, match="unknown case 'dlc_85'"):
        make_episode("dlc_85")
    with pytest.raises(ValueError, match="exactly one of case"):
        make_episode("dlc_80", manoeuvre="dlc")
    with pytest.raises(ValueError, match="direction"):
        make_episode("dlc_80", direction=2)
    with pytest.raises(ValueError, match="scale"):
        panel_size(0.1)
    with pytest.raises(ValueError, match="every"):
        record(load_policies(["zero"]), make_episode("dlc_80"), every=0)


@pytest.mark.parametrize(
    "argv",
    [
        ["nope", "--out", "x.gif"],
        ["zero", "--case", "dlc_85", "--out", "x.gif"],
        ["zero", "--out", "x.png"],
        ["zero", "--scale", "0.05", "--out", "x.gif"],
        ["zero", "--direction", "up", "--out", "x.gif"],
        ["zero"],  # neither --out nor --human
        ["zero", "--manoeuvre", "slalom", "--seconds", "0.1", "--out", "x.gif"],  # the env refuses
    ],
)
def test_the_cli_exits_2_on_bad_input(argv: list[str], tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert "error:" in capsys.readouterr().err
    assert not (tmp_path / "x.gif").exists()


def test_human_without_a_display_is_a_clear_error(monkeypatch, capsys) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(watch.sys, "platform", "linux")
    assert main(["zero", "--human", "--seconds", "0.1"]) == 1
    assert "--human needs a display" in capsys.readouterr().err


def test_a_checkpoint_is_watched_beside_a_baseline(tmp_path: Path) -> None:
    from agents.learning.training import RunSpec, train

    tiny = {"learning_starts": 20, "buffer_size": 500, "batch_size": 8,
            "policy_kwargs": "dict(net_arch=[8])"}  # fmt: skip
    run = train(RunSpec(algo="sac", n_timesteps=40, seed=0, log_folder=str(tmp_path / "logs"),
                        eval_freq=0, hyperparams=tiny, final_evaluation=False, verbose=0))  # fmt: skip
    watched = load_policies(["lqr_ff", str(run)])
    assert watched[0].label == "LQR-FF" and watched[1].label != "LQR-FF"
    frames = record(watched, make_episode("dlc_80"), every=10, scale=0.2, seconds=0.4)
    assert len(frames) == 2
    assert frames[0].shape == (80 + STRIP, 2 * 128 + DIVIDER_PX, 3)


def test_a_lift_off_is_shown_and_held() -> None:
    # dlc_90 lifts a wheel of the zero-current truck (agents.evaluation.suite); LQR-FF keeps it down
    lqr, zero = load_policies(["lqr_ff", "zero"])
    ep = make_episode("dlc_90")
    alone = record([zero], ep, every=25, scale=0.2)
    both = record([lqr, zero], ep, every=25, scale=0.2)
    assert len(both) == 25  # LQR-FF's 625 steps, every 25th
    assert len(alone) < 25
    # the zero-current panel holds its last frame: the lift-off step, labelled in red
    held = both[-1][STRIP:, 128 + DIVIDER_PX :]
    assert np.array_equal(held, alone[-1][STRIP:])
    assert np.array_equal(both[len(alone) - 1][STRIP:, 128 + DIVIDER_PX :], held)

    def reddish(strip: np.ndarray) -> int:  # anti-aliased red text: red high, green low
        px = strip.astype(int)
        return int(((px[..., 0] > 150) & (px[..., 1] < 110)).sum())

    assert reddish(both[-1][:STRIP, 128 + DIVIDER_PX :]) > 10
    assert reddish(both[0][:STRIP]) == 0


def test_a_failing_ffmpeg_writer_is_a_clear_error(tmp_path: Path, monkeypatch, capsys) -> None:
    import imageio.v2 as imageio

    def broken(*args, **kwargs):
        raise OSError("no ffmpeg here")

    monkeypatch.setattr(imageio, "get_writer", broken)
    assert main(["zero", *SHORT, "--out", str(tmp_path / "x.mp4")]) == 1
    err = capsys.readouterr().err
    assert "ffmpeg writer failed" in err and "no ffmpeg here" in err and "imageio-ffmpeg" in err
