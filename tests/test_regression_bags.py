"""Issue 8: regression tests from bags. Each bag under tests/bags (recorded from a simulated scene by
`launch_scripts/bag_regression make`) is replayed through contour and grasp_point over DDS; their outputs
must match the outputs stored in the same bag within the tolerances stated in bag_regression.py. A
perception parameter changed on purpose must make the check fail."""
from pathlib import Path

import pytest

from conftest import ROOT

pytestmark = pytest.mark.timeout(300)
BAGS = sorted(p for p in Path(ROOT, "tests", "bags").iterdir() if (p / "metadata.yaml").exists())


def test_the_bags_are_small_and_hold_inputs_and_outputs():
    from bag_regression import OUTPUTS, read_bag
    assert len(BAGS) >= 3
    total = sum(f.stat().st_size for b in BAGS for f in b.iterdir())
    assert total < 10e6, total
    for b in BAGS:
        stored = read_bag(b)
        assert len(stored["/pincer/camera/image"]) >= 3, b
        for t in OUTPUTS:
            assert set(stored[t]) & set(stored["/pincer/camera/image"]), (b, t)


@pytest.mark.parametrize("bag", BAGS, ids=[b.name for b in BAGS])
def test_replayed_perception_matches_the_bag(bag):
    from bag_regression import check
    checked, problems = check(bag)
    assert checked >= 6 and not problems, problems


def test_a_changed_parameter_is_caught():
    from bag_regression import check
    # grasp_point averages its 5 best candidates into the grasp pixel; with 1 the pixel moves
    checked, problems = check(BAGS[0], overrides=[("grasp_point", "consensus_k:=1")])
    assert checked >= 6 and any("grasp pixel" in p for p in problems), problems
