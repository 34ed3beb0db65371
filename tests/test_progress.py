"""Progress lines: one per finished unit where no bar is drawn, with elapsed and time left."""

import re

from lcil.progress import Progress, duration


def test_one_line_per_unit_with_elapsed_and_time_left():
    lines = []
    with Progress(3, "runs", log=lines.append, bar=False, total_weight=4.0) as p:
        p.step("finished a", weight=1.0)
        p.step("finished b", weight=2.0)
        p.step("finished c", weight=1.0)
    assert [re.sub(r"\(.*\)", "()", line) for line in lines] == ["[1/3] finished a ()", "[2/3] finished b ()",
                                                                  "[3/3] finished c ()"]
    assert all("elapsed" in line for line in lines)
    assert "left" in lines[0] and "left" in lines[1] and "left" not in lines[2]  # nothing is left at the end


def test_time_left_follows_the_weight_done():
    p = Progress(2, "runs", log=None, bar=False, total_weight=4.0)
    assert p.left() is None
    p.t0 -= 10.0  # as if 10 s had passed when the first quarter of the weight was done
    p.step("a", weight=1.0)
    assert 29.0 < p.left() < 31.5  # 10 s per unit of weight, 3 to go


def test_quiet_writes_nothing_and_durations_read_well():
    p = Progress(1, "runs", log=None)
    p.step("x")
    assert p.bar is None
    assert [duration(s) for s in (4.4, 65, 7260)] == ["4 s", "1 min 05 s", "2 h 01 min"]
