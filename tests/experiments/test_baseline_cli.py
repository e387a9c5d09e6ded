"""experiments.baseline: bad input is refused with one line naming it and exit code 2 (before any MJX work)."""

import pytest

from experiments import baseline
from experiments.common import cli


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["scenario=moon"], "scenario='moon' is unknown; allowed: one of l1, l2, t1, walk, rotate"),
        (["episodes=two"], "episodes='two' is not an int"),
        (["speed=3"], "unknown key 'speed'"),
        (["l1"], "argument 'l1' is not key=value"),
        (["push_force_lo=900", "push_force_hi=800"], "push ranges must have lo <= hi"),
        (["max_seconds=0"], "max_seconds=0.0 is out of range"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, needle, capsys):
    assert baseline.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1, err


def test_keys_are_parsed_with_their_types():
    args = cli.cfg_lib.apply_overrides(
        baseline.defaults(), cli.cfg_lib.split_args(["scenario=t1", "episodes=3", "max_seconds=2.5"])
    )
    assert (args.scenario, args.episodes, args.max_seconds) == ("t1", 3, 2.5)
