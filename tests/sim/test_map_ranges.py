"""Map values are range-checked: radii against block sizes, bounds finite and of sane size,
lanes wider than the car, no streets crossing without a junction, no duplicate geometry.
Each error names the file and the field."""

import copy
import tomllib

import pytest

from lcil.sim.dynamics import CAR_WIDTH
from lcil.sim.mapfile import MAX_MAP_SIDE, MapFileError, parse_map, shipped_path


@pytest.fixture(scope="module")
def data():
    with open(shipped_path("warsaw.toml"), "rb") as f:
        return tomllib.load(f)


def _error(data, edit) -> str:
    d = copy.deepcopy(data)
    edit(d)
    with pytest.raises(MapFileError) as e:
        parse_map(d, "bad.toml")
    assert str(e.value).startswith("bad.toml: ")
    return str(e.value)


def _street(d, sid, segments):
    d["streets"].append({"id": sid, "name": sid, "segments": segments})


def test_the_shipped_map_passes_every_range_check(data):
    parse_map(copy.deepcopy(data), "warsaw.toml")


@pytest.mark.parametrize(
    "bounds,says",
    [
        ([0.0, 0.0, float("inf"), 3200.0], "must be finite"),
        ([0.0, 0.0, 1e12, 3200.0], f"{MAX_MAP_SIDE:g} px a side"),
    ],
)
def test_bounds_must_be_finite_and_of_sane_size(data, bounds, says):
    msg = _error(data, lambda d: d["map"].__setitem__("bounds", bounds))
    assert "map.bounds" in msg and says in msg


@pytest.mark.parametrize("width", [1e-9, CAR_WIDTH])
def test_a_lane_must_be_wider_than_the_car(data, width):
    msg = _error(data, lambda d: d["map"].__setitem__("lane_width", width))
    assert "map.lane_width" in msg and "not wider than the car" in msg


def test_a_corner_radius_larger_than_a_block_is_refused(data):
    msg = _error(data, lambda d: d["map"].__setitem__("corner_radius", 1e6))
    assert "map.corner_radius" in msg and "krucza_far_south" in msg


def test_a_turn_radius_larger_than_a_block_is_refused(data):
    msg = _error(data, lambda d: d["turns"].__setitem__("left_radius", 1e5))
    assert "turns.left_radius" in msg and "shortest segment" in msg


def test_streets_crossing_without_a_junction_are_refused(data):
    msg = _error(
        data, lambda d: _street(d, "cut", [{"id": "cut_seg", "from": [1000.0, 500.0], "to": [1000.0, 1500.0]}])
    )
    assert f"streets[{len(data['streets'])}].segments[0]" in msg
    assert "crosses segment 'swietokrzyska_centre'" in msg and "junction" in msg


def test_duplicate_geometry_is_refused(data):
    twin = [{"id": "twin_seg", "from": [2000.0, 2800.0], "to": [2500.0, 2800.0]}]  # on top of unnamed_east

    msg = _error(data, lambda d: _street(d, "twin", twin))
    assert f"streets[{len(data['streets'])}].segments[0]" in msg and "unnamed_east" in msg
