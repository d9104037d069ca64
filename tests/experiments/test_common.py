"""The pre-registered test set: only a --test-set run may use it, and such a run takes no tuning option."""

import argparse

import pytest

from experiments.common import add_test_set_option, check_test_set


def parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser()
    add_test_set_option(parser)
    return parser


def refused(args, seeds, tuning, capsys) -> str:
    p = parser()
    with pytest.raises(SystemExit) as stop:
        check_test_set(p, p.parse_args(args), seeds, tuning)
    assert stop.value.code == 2
    return capsys.readouterr().err


def test_test_oceans_need_the_switch_and_the_switch_needs_test_oceans_and_defaults(capsys):
    assert "only a --test-set run" in refused([], [120, 301], {}, capsys)
    assert "test oceans 300-347 only" in refused(["--test-set"], [300, 120], {}, capsys)
    assert "--horizon is a tuning option" in refused(["--test-set"], [300, 301], {"--horizon": True}, capsys)
    p = parser()
    check_test_set(p, p.parse_args(["--test-set"]), range(300, 316), {"--horizon": False})  # a verdict run
    check_test_set(p, p.parse_args([]), range(100, 108), {"--horizon": True})  # tuning elsewhere is free


def test_the_suite_refuses_a_tuning_run_on_the_test_set(capsys):
    from experiments.suite import arguments

    with pytest.raises(SystemExit):
        arguments(["--seeds", "305"])
    assert "test set" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        arguments(["--test-set", "--horizon", "6"])
    assert arguments(["--test-set"]).seeds == list(range(301, 317))  # 300 retired (docs/evaluation.md)
