"""Every shipped tracker against its checked-in baseline (tests/baselines/, written by
``python scripts/tracker_baselines.py --refresh`` after a deliberate change): a tracker that got
worse than its baseline by more than the default tolerances of its kind fails here, so it
fails CI."""

import importlib.util
import json

import pytest
from conftest import REPO
from threadpoolctl import threadpool_limits

from sim.harness.metrics import compare

_spec = importlib.util.spec_from_file_location("tracker_baselines", REPO / "scripts" / "tracker_baselines.py")
tracker_baselines = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tracker_baselines)


@pytest.fixture(scope="module")
def scores(tmp_path_factory):
    with threadpool_limits(limits=1):  # as the command line and the benchmarks run trackers
        return tracker_baselines.current_scores(tmp_path_factory.mktemp("baselines"))


def test_every_shipped_tracker_has_a_baseline():
    import trackers.catalog  # noqa: F401  (registers the shipped trackers)
    from trackers.registry import TRACKERS

    assert sorted(tracker_baselines.CASES) == sorted(TRACKERS)
    for name in TRACKERS:
        assert (REPO / "tests" / "baselines" / f"{name}.json").is_file(), name


@pytest.mark.parametrize("name", sorted(tracker_baselines.CASES))
def test_no_tracker_got_worse_than_its_baseline(scores, name):
    base = json.loads((REPO / "tests" / "baselines" / f"{name}.json").read_text())["summary"]
    assert compare(scores[name], base) == [], "a regression (or refresh the baselines after a deliberate change)"


def test_the_check_fails_a_worse_tracker(scores):
    """The same comparison with the hand tracker's error 3 mm worse than it is must fail."""
    base = json.loads((REPO / "tests" / "baselines" / "ukf-rigid-hand.json").read_text())["summary"]
    worse = dict(scores["ukf-rigid-hand"], keypoint_error_mean_mm=base["keypoint_error_mean_mm"] + 3.0)
    assert any(w.startswith("keypoint_error_mean_mm") for w in compare(worse, base))
