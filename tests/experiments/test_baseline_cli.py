"""experiments.baseline: bad input is refused with one line naming it and exit code 2 (before any MJX work)."""

import pytest

from experiments import baseline


@pytest.mark.parametrize("argv, needle", [
    (["scenario=moon"], "bad value for scenario: 'moon' (expected one of l1, l2, t1, walk, rotate)"),
    (["episodes=two"], "bad value for episodes: 'two' (expected int)"),
    (["speed=3"], "unknown key 'speed'"),
    (["l1"], "bad argument 'l1': expected key=value"),
    (["push_force_lo=900", "push_force_hi=800"], "push ranges must have lo <= hi"),
])
def test_bad_input_exits_2_with_one_line(argv, needle, capsys):
    assert baseline.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1, err


def test_parse_args_resolves_types():
    cfg = baseline.parse_args(["scenario=t1", "episodes=3", "max_seconds=2.5"])
    assert (cfg.scenario, cfg.episodes, cfg.max_seconds) == ("t1", 3, 2.5)
