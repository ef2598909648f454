"""Lockstep at the pace of the slowest recorder (sim_bridge.recorder_pace), without ROS."""

from sim_bridge.recorder_pace import RecorderPace

MS = 1_000_000


def test_a_step_is_held_only_past_the_lag_behind_the_slowest_recorder():
    pace = RecorderPace(lag_ns=50 * MS)
    assert pace.holding(10_000 * MS) is None  # no recorder reported: nobody to wait for
    pace.report('/fast', 990 * MS)
    pace.report('/slow', 900 * MS)
    assert pace.holding(950 * MS) is None  # 50 ms ahead of /slow: still allowed
    assert pace.holding(951 * MS) == '/slow'
    pace.report('/slow', 960 * MS)
    assert pace.holding(1010 * MS) is None and pace.holding(1011 * MS) == '/slow'
    pace.keep_only({'/fast'})  # /slow left the graph
    assert pace.holding(1040 * MS) is None and pace.holding(1041 * MS) == '/fast'
    pace.forget()
    assert pace.holding(10_000 * MS) is None


def test_after_a_reset_the_reports_go_back_with_the_time_and_lag_zero_never_holds():
    pace = RecorderPace(lag_ns=50 * MS)
    pace.report('/recorder', 5_000 * MS)
    assert pace.holding(0) is None  # sim time went back to 0: far ahead of the graph
    pace.report('/recorder', 10 * MS)  # the newest report counts, not the largest
    assert pace.holding(61 * MS) == '/recorder'
    pace.lag_ns = 0
    assert pace.holding(10_000 * MS) is None
