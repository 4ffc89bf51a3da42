import numpy as np
import pytest

from massprops_env.core.physics.maneuvers import MANEUVERS, Maneuver, Segment
from massprops_env.core.physics.safer import COMMAND_NAMES


def test_triple_spin_up_timeline_at_one_second():
    index = MANEUVERS["triple"].command_per_interval(1.0)
    names = [COMMAND_NAMES[i] for i in index]
    assert len(names) == 60
    assert names[:5] == ["+roll"] * 5 and names[5:15] == ["coast"] * 10
    assert names[15:20] == ["+pitch"] * 5 and names[30:35] == ["+yaw"] * 5
    assert names[35:] == ["coast"] * 25


def test_thrusting_at_the_gyro_rate():
    index = MANEUVERS["thrusting"].command_per_interval(0.02)
    assert index.size == 3200
    assert COMMAND_NAMES[index[99]] == "+roll" and COMMAND_NAMES[index[100]] == "+x"
    assert COMMAND_NAMES[index[-1]] == "-z"


@pytest.mark.parametrize(
    ("segments", "duration", "message"),
    [
        ((Segment("+w", 0, 1),), 10, "unknown jet command '\\+w'"),
        ((Segment("+x", 2, 1),), 10, "negative duration"),
        ((Segment("+x", 1, 1),), 10, "zero or negative duration"),
        ((Segment("+x", 0, 5), Segment("+y", 4, 6)), 10, "overlap"),
        ((Segment("+x", 0, 12),), 10, "outside"),
        ((), -1, "duration must be positive"),
        ((Segment("+x", 0, np.nan),), 10, "non-finite"),
    ],
)
def test_bad_timelines_are_refused_with_the_reason(segments, duration, message):
    with pytest.raises(ValueError, match=message):
        Maneuver("bad", segments, duration)


def test_off_grid_boundary_is_refused():
    maneuver = Maneuver("odd", (Segment("+x", 0.0, 0.5),), 2.0)
    assert maneuver.command_per_interval(0.5).tolist()[:2] == [COMMAND_NAMES.index("+x"), 0]
    with pytest.raises(ValueError, match="not a multiple"):
        maneuver.command_per_interval(0.3)
