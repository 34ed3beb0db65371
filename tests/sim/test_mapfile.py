"""Map files: loading the shipped map and rejecting malformed ones (lcil.sim.mapfile)."""

import copy
import tomllib

import numpy as np
import pytest

from lcil.sim.mapfile import MapFileError, load_map, parse_map, shipped_path
from lcil.sim.route import ReferencePath

SHIPPED = shipped_path("warsaw.toml")


@pytest.fixture(scope="module")
def data():
    with open(SHIPPED, "rb") as f:
        return tomllib.load(f)


def test_default_map_is_loaded_once_and_equals_the_file():
    m = load_map()
    assert load_map() is m
    again = load_map(SHIPPED)
    assert again is not m
    assert again.element_ids == m.element_ids
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 3000, (5000, 2))
    np.testing.assert_array_equal(again.labels(xy), m.labels(xy))


def bad(data, edit, field_match, problem_match):
    d = copy.deepcopy(data)
    edit(d)
    with pytest.raises(MapFileError) as e:
        parse_map(d, "bad.toml")
    msg = str(e.value)
    assert msg.startswith("bad.toml: "), msg
    assert field_match in msg, msg
    assert problem_match in msg, msg
    return msg


def test_missing_field(data):
    bad(data, lambda d: d["map"].pop("lane_width"), "map.lane_width", "missing required field")
    bad(data, lambda d: d["streets"][2]["segments"][0].pop("to"), "streets[2].segments[0].to", "missing")
    bad(data, lambda d: d["junctions"][1].pop("at"), "junctions[1].at", "missing")
    bad(data, lambda d: d.pop("turns"), "turns", "missing")


def test_wrong_type(data):
    bad(data, lambda d: d["map"].__setitem__("lane_width", "wide"), "map.lane_width", "expected a number")
    bad(data, lambda d: d["junctions"][0].__setitem__("at", [1.0]), "junctions[0].at", "expected [x, y]")
    bad(
        data,
        lambda d: d["streets"][1]["segments"][0].__setitem__("from", [0.0, "a"]),
        "streets[1].segments[0].from",
        "expected [x, y]",
    )
    bad(data, lambda d: d["streets"][0].__setitem__("name", 3), "streets[0].name", "expected a string")
    bad(data, lambda d: d["map"].__setitem__("bounds", [0, 0, 10]), "map.bounds", "four numbers")


def test_reference_to_unknown_node(data):
    msg = bad(
        data,
        lambda d: d["streets"][1]["segments"][1].__setitem__("to", "krucza_alley"),
        "streets[1].segments[1].to",
        "unknown node 'krucza_alley'",
    )
    assert "alley_krucza" in msg  # lists the known nodes
    bad(
        data,
        lambda d: d["ambiguous_area"].__setitem__("junction", "nowhere"),
        "ambiguous_area.junction",
        "unknown junction",
    )


def test_duplicate_ids_and_bad_values(data):
    bad(
        data,
        lambda d: d["streets"][0]["segments"][1].__setitem__("id", "marszalkowska_north"),
        "streets[0].segments[1].id",
        "duplicate id",
    )
    bad(data, lambda d: d["turns"].__setitem__("right_radius", 60.0), "turns.right_radius", "minimum turning radius")
    bad(data, lambda d: d["roundabout"].__setitem__("lane_radius", 300.0), "roundabout.lane_radius", "island_radius <")
    bad(data, lambda d: d["junctions"][0].__setitem__("at", [-5.0, 1000.0]), "junctions[0].at", "outside map.bounds")
    bad(data, lambda d: d["map"].__setitem__("lane_widht", 100.0), "map.lane_widht", "unknown field")


def test_geometry_errors_name_the_file(data):
    # A junction whose arms do not meet at a right angle.
    def skew(d):
        d["junctions"].append({"id": "skew", "at": [2500.0, 1500.0]})
        d["streets"].append(
            {
                "id": "diag",
                "name": "Diagonal",
                "segments": [
                    {"id": "diag_a", "from": [2300.0, 1300.0], "to": "skew"},
                    {"id": "diag_b", "from": "skew", "to": [2900.0, 1500.0]},
                ],
            }
        )

    bad(data, skew, "junction 'skew'", "right angle")

    # A segment shorter than its junction boxes.
    def short(d):
        d["junctions"][1]["at"] = [700.0, 1000.0]

    bad(data, short, "segment", "shorter")


def test_file_errors_name_the_path(tmp_path):
    text = SHIPPED.read_text()
    p = tmp_path / "mymap.toml"
    p.write_text(text.replace('to = "alley_krucza" }', 'to = "no_such_junction" }', 1))
    with pytest.raises(MapFileError, match=r"mymap\.toml: streets\[1\]\.segments\[1\]\.to: unknown node"):
        load_map(p)
    p.write_text(text.replace("[turns]", "[turns"))
    with pytest.raises(MapFileError, match=r"mymap\.toml: invalid TOML"):
        load_map(p)
    with pytest.raises(FileNotFoundError):
        load_map(tmp_path / "missing.toml")


def test_a_user_can_add_a_street(data, tmp_path):
    d = copy.deepcopy(data)
    d["junctions"].append({"id": "hoza_marszalkowska", "at": [600.0, 2800.0]})
    # Marszalkowska's south segment now ends at the new junction and continues beyond it.
    for st in d["streets"]:
        if st["id"] == "marszalkowska":
            st["segments"][2]["to"] = "hoza_marszalkowska"
            st["segments"].append(
                {"id": "marszalkowska_far_south", "from": "hoza_marszalkowska", "to": [600.0, 3200.0]}
            )
    d["streets"].append(
        {
            "id": "hoza",
            "name": "Hoza",
            "segments": [{"id": "hoza_west", "from": "hoza_marszalkowska", "to": [1200.0, 2800.0]}],
        }
    )
    m = parse_map(d, "extended.toml")
    assert m.locate(np.array([[900.0, 2800.0]])) == ["hoza_west"]
    assert m.manoeuvre("marszalkowska_south:S", "hoza_west:E") == "left"
    path = ReferencePath.for_route(("alley_centre:W", "marszalkowska_south:S", "hoza_west:E"), m)
    assert m.on_road(path.points).all()
