"""Progress displays: on a terminal by default, forced on or off by flags, and absent from
output that is not a terminal (logs, pipes, tests, CI), which therefore stays unchanged."""

from __future__ import annotations

import io

import pytest

from agents.evaluation.__main__ import main as evaluate_main
from agents.evaluation.evaluate import evaluate, progress_wanted
from agents.evaluation.suite import suite
from agents.learning.training import RunSpec
from train import build_parser

DLC_80 = suite(["dlc_80"])


class FakeStream(io.StringIO):
    """A text stream that says whether it is a terminal."""

    def __init__(self, terminal: bool) -> None:
        super().__init__()
        self.terminal = terminal

    def isatty(self) -> bool:
        return self.terminal


@pytest.mark.parametrize(
    ("choice", "terminal", "shown"),
    [
        (None, True, True),  # default: a terminal gets one
        (None, False, False),  # default: a log file or pipe does not
        (True, False, True),  # -P forces it
        (False, True, False),  # --no-progress forbids it
    ],
)
def test_progress_follows_the_flag_else_the_terminal(choice, terminal, shown) -> None:
    assert progress_wanted(choice, FakeStream(terminal)) is shown


def test_streams_that_cannot_tell_get_none() -> None:
    closed = io.StringIO()
    closed.close()  # isatty() raises ValueError on a closed stream
    assert progress_wanted(None, closed) is False
    assert progress_wanted(None, object()) is False  # no isatty at all


@pytest.mark.parametrize(
    ("argv", "progress"), [([], None), (["-P"], True), (["--progress"], True),
                           (["--no-progress"], False)]  # fmt: skip
)
def test_train_flags(argv, progress) -> None:
    assert build_parser().parse_args(argv).progress is progress


def test_train_flags_exclude_each_other(capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        build_parser().parse_args(["-P", "--no-progress"])
    assert exit_info.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_run_spec_refuses_a_non_boolean() -> None:
    with pytest.raises(ValueError, match="progress must be True, False or None, got 'yes'"):
        RunSpec(progress="yes")  # type: ignore[arg-type]


def test_evaluation_without_progress_writes_nothing_to_stderr(capsys) -> None:
    results = evaluate(["passive", "zero"], DLC_80, progress=False)
    assert [(r.policy, r.case) for r in results] == [("passive", "dlc_80"), ("zero", "dlc_80")]
    assert capsys.readouterr().err == ""


def test_evaluation_progress_counts_policies_times_cases(capsys) -> None:
    evaluate(["passive", "zero"], DLC_80, progress=True)
    captured = capsys.readouterr()
    assert "0/2" in captured.err  # the bar opens on 2 policies x 1 case
    assert captured.out == ""  # stdout (the table's) is untouched


@pytest.mark.parametrize("argv", [[], ["--no-progress"]])
def test_evaluate_cli_off_a_terminal_prints_only_the_table(argv, capsys) -> None:
    assert evaluate_main([*argv, "--baselines", "passive", "--cases", "dlc_80"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""  # captured stderr is not a terminal: no bar by default
    assert "| passive |" in captured.out
