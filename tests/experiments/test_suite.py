"""experiments/suite.py: which oceans a run scores."""

import pytest

from experiments.suite import FIRST_SEED, arguments


def test_the_suite_scores_its_own_oceans_or_the_seeds_given():
    assert arguments([]).seeds is None and FIRST_SEED == 100  # the default: --oceans from seed 100 up
    assert arguments(["--seeds", "0", "7"]).seeds == [0, 7]  # e.g. the demo's ocean against its own truth
    with pytest.raises(SystemExit):
        arguments(["--seeds", "-1"])

