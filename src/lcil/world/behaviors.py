"""The driving behaviours of the thesis (§7.2.1), read from `scenarios/behaviors.toml`.

`BEHAVIORS` maps each id to its `Behavior`, in file order (an id's prefix is its collection):

| id | route |
|---|---|
| `multi/straight_to_roundabout` | west on the Alley, straight through Krucza, to the roundabout |
| `multi/right_at_krucza` | west on the Alley, right onto Krucza, to Swietokrzyska |
| `multi/left_at_krucza` | west on the Alley, left onto Krucza, to the next intersection |
| `multi/uturn_at_krucza` | west on the Alley, U-turn at Krucza, back east |
| `multi/roundabout_first_exit` | into the roundabout, first exit (north on Marszalkowska) |
| `multi/roundabout_second_exit` | into the roundabout, second exit (on along the Alley) |
| `composite/u_shape` | north on Krucza, left onto Swietokrzyska, left onto Marszalkowska |
| `composite/second_right` | west on Swietokrzyska past Krucza, right at Marszalkowska |
| `ambiguous/second_left` | west on Swietokrzyska past Krucza, left at Marszalkowska |
| `recombination/left_then_straight` | west on Swietokrzyska, left onto Krucza, straight through the Alley |
| `recombination/straight_then_straight` | west on Swietokrzyska, straight through Krucza and Marszalkowska |
| `recombination/straight_then_right` | south on Krucza through Swietokrzyska, right onto the Alley |
| `recombined/left_then_right` | west on Swietokrzyska, left onto Krucza, right onto the Alley |
| `transfer/right_at_marszalkowska` | west on Swietokrzyska from Krucza, right onto Marszalkowska |
| `transfer/straight_at_marszalkowska` | west on Swietokrzyska from Krucza, straight through Marszalkowska |
| `transfer/straight_at_alley` | south on Krucza from Swietokrzyska, straight through the Alley |
| `transferred/right_at_alley` | south on Krucza from Swietokrzyska, right onto the Alley |

`recombined/left_then_right` is the recombination split's test behaviour (trained on the
`recombination` collection), `transferred/right_at_alley` the transfer split's (trained on
`transfer`).

A test-only behaviour may name, as `instructed_as`, a behaviour whose instruction it
shares (the transfer split's right turn at a new junction): CIL, which reads a behaviour
id, is then given that behaviour's (`lcil.policy`, `lcil.train.data`).

A route is an ordered tuple of directed lane ids of the map (see `lcil.sim.road`); the
loader checks that consecutive lanes meet and that every listed decision matches the turn
the route makes there (the k-th decision at a node, its k-th pass there). A behaviour may
instead give its `entry` lane and a decision at every node it reaches: the lane-graph
planner (`lcil.sim.planner.plan_route`) then lays its route, as for any route. A user
adds a behaviour by editing a copy of the file and calling `load_behaviors(path)`.

`Behavior.path(roadmap)` is the behaviour's `lcil.sim.route.ReferencePath`, the line the
simulator, the expert and the verifier follow; the simulator itself knows routes, never
behaviours. Ids are resolved once, where they enter (`get_behavior`); everything below
takes `Behavior` objects.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from lcil.sim.mapfile import Fields, MapFileError, PathLike, load_map, read_toml, shipped_path
from lcil.sim.planner import PlanError, plan_route
from lcil.sim.road import RoadMap
from lcil.sim.route import ReferencePath, RouteError

#: The behaviour collections, in the thesis's order.
COLLECTIONS = ("multi", "composite", "ambiguous", "recombination", "recombined", "transfer", "transferred")
#: The thesis's collections (its nine behaviours); recombination / recombined and
#: transfer / transferred are the recombination and transfer splits' (beyond the thesis).
THESIS_COLLECTIONS = COLLECTIONS[:3]
DEFAULT_BEHAVIORS = "behaviors.toml"


class UnknownBehaviorError(KeyError):
    """A behaviour id that is not in BEHAVIORS; the message lists the valid ids."""

    def __str__(self) -> str:  # KeyError would print the repr of the message
        return str(self.args[0]) if self.args else ""


@dataclass(frozen=True)
class Decision:
    """A point where the route must choose: a junction or the roundabout, and the branch."""

    at: str
    """node id (a junction's id or the roundabout's)"""
    branch: str
    """'straight', 'left', 'right', 'uturn' at a junction; 'exit1', 'exit2', ... at the roundabout"""
    lane_in: str
    """the lane the route arrives on"""
    lane_out: str
    """the lane the route leaves on (the branch, as a lane)"""


@dataclass(frozen=True)
class Behavior:
    """A named driving behaviour: a route on the map and where it decides."""

    id: str
    """'<collection>/<name>'"""
    collection: str
    """'multi', 'composite' or 'ambiguous'"""
    description: str
    """the thesis's wording; the default instruction"""
    route: tuple[str, ...]
    """directed lane ids, in driving order"""
    decisions: tuple[Decision, ...] = ()
    instructed_as: str | None = None
    """the behaviour whose instruction this one shares (CIL is given its id), or None"""

    def path(self, roadmap: RoadMap | None = None) -> ReferencePath:
        """The reference path of the route on `roadmap` (None: the shipped map).

        Cached: the path is built once per behaviour and map (in the map's path cache,
        keyed by the route), and every call returns that same object.
        """
        return ReferencePath.for_route(self.route, roadmap)


def _parse(data: dict, source: str, roadmap: RoadMap) -> dict[str, Behavior]:
    f = Fields(source)
    f.table(data, "(top level)")
    f.known(data, "", {"behavior"})
    items = f.get(data, "behavior", "", "list")
    out: dict[str, Behavior] = {}
    for i, bt in enumerate(items):
        w = f"behavior[{i}]"
        bt = f.table(bt, w)
        f.known(bt, w, {"id", "collection", "description", "route", "entry", "decisions", "instructed_as"})
        bid = f.get(bt, "id", w, "str")
        if bid in out:
            raise f.error(f"{w}.id", f"duplicate behaviour id {bid!r}")
        coll = f.get(bt, "collection", w, "str")
        if coll not in COLLECTIONS:
            raise f.error(f"{w}.collection", f"unknown collection {coll!r}; valid collections: {list(COLLECTIONS)}")
        desc = f.get(bt, "description", w, "str")
        route = _planned(f, bt, w, roadmap) if "entry" in bt else f.get(bt, "route", w, "list")
        if not route:
            raise f.error(f"{w}.route", "a route needs at least one lane")
        for k, lid in enumerate(route):
            if not isinstance(lid, str):
                raise f.error(f"{w}.route[{k}]", f"expected a lane id string, got {lid!r}")
            if lid not in roadmap.lanes:
                seg = lid.split(":")[0]
                if seg in roadmap.segments:
                    valid = sorted(lane for lane in roadmap.lanes if lane.startswith(seg + ":"))
                    raise f.error(f"{w}.route[{k}]", f"segment {seg!r} has no lane {lid!r}; its lanes: {valid}")
                raise f.error(
                    f"{w}.route[{k}]",
                    f"unknown segment {seg!r} (lane ids are '<segment>:<heading>'); "
                    f"known segments: {sorted(roadmap.segments)}",
                )
        passed: dict[str, list[tuple[str, str, str]]] = {}  # node → every pass: (branch, lane in, lane out)
        for k in range(1, len(route)):
            try:
                kind = roadmap.manoeuvre(route[k - 1], route[k])
            except ValueError as e:
                raise f.error(f"{w}.route[{k}]", str(e)) from None
            passed.setdefault(roadmap.lanes[route[k - 1]].to_node, []).append((kind, route[k - 1], route[k]))
        decisions = []
        told_at: dict[str, int] = {}  # decisions so far per node: the k-th there is its k-th pass
        for k, dt in enumerate(f.get(bt, "decisions", w, "list", [])):
            wd = f"{w}.decisions[{k}]"
            dt = f.table(dt, wd)
            f.known(dt, wd, {"at", "branch"})
            at = f.get(dt, "at", wd, "str")
            branch = f.get(dt, "branch", wd, "str")
            if at not in passed:
                raise f.error(f"{wd}.at", f"the route does not pass through {at!r}; it passes {list(passed)}")
            nth = told_at[at] = told_at.get(at, -1) + 1
            if nth >= len(passed[at]):
                raise f.error(f"{wd}.at", f"the route passes {at!r} {len(passed[at])} time(s), not {nth + 1}")
            kind, lin, lout = passed[at][nth]
            if branch != kind:
                raise f.error(f"{wd}.branch", f"the route goes {kind!r} at {at!r}, not {branch!r}")
            decisions.append(Decision(at, branch, lin, lout))
        told = f.get(bt, "instructed_as", w, "str", None)
        if told is not None and told not in out:
            raise f.error(
                f"{w}.instructed_as", f"{told!r} is no behaviour defined before {bid!r}; defined: {list(out)}"
            )
        b = Behavior(bid, coll, desc, tuple(route), tuple(decisions), told)
        try:  # the geometry must work too (turns fit into their segments)
            b.path(roadmap)
        except RouteError as e:
            raise f.error(f"{w}.route", str(e)) from None
        out[bid] = b
    if not out:
        raise f.error("behavior", "no behaviours defined")
    return out


def _planned(f: Fields, bt: dict, w: str, roadmap: RoadMap) -> list[str]:
    """The route of a behaviour given as an entry lane and a branch at every node it reaches."""
    if "route" in bt:
        raise f.error(f"{w}.entry", "give a route or an entry lane with its decisions, not both")
    entry = f.get(bt, "entry", w, "str")
    branches = []
    for k, dt in enumerate(f.get(bt, "decisions", w, "list", [])):
        branches.append(f.get(f.table(dt, f"{w}.decisions[{k}]"), "branch", f"{w}.decisions[{k}]", "str"))
    try:
        return list(plan_route(roadmap, entry, branches))
    except PlanError as e:
        raise f.error(f"{w}.entry", str(e)) from None


def load_behaviors(path: PathLike | None = None, roadmap: RoadMap | None = None) -> dict[str, Behavior]:
    """Read and validate a behaviours file against a map (defaults: the shipped ones)."""
    data, source = read_toml(shipped_path(DEFAULT_BEHAVIORS) if path is None else path)
    return _parse(data, source, roadmap if roadmap is not None else load_map())


#: Every shipped behaviour by id, in file order (read-only).
BEHAVIORS: Mapping[str, Behavior] = MappingProxyType(load_behaviors())


def get_behavior(behavior_id: str | Behavior) -> Behavior:
    """The behaviour with this id (a `Behavior` passes through); UnknownBehaviorError otherwise."""
    if isinstance(behavior_id, Behavior):
        return behavior_id
    try:
        return BEHAVIORS[behavior_id]
    except (KeyError, TypeError):
        raise UnknownBehaviorError(f"unknown behaviour {behavior_id!r}; valid ids: {list(BEHAVIORS)}") from None


def load_behavior_sentences(path: PathLike, key: str) -> dict[str, list[str]]:
    """{behaviour id: its sentences}, in file order, from a file of `[[behavior]]` tables
    with an `id` and a list of sentences under `key`; a clear error for a bad file."""
    data, source = read_toml(path)
    f = Fields(source)
    f.known(data, "", {"behavior"})
    out: dict[str, list[str]] = {}
    for i, bt in enumerate(f.get(data, "behavior", "", "list")):
        w = f"behavior[{i}]"
        bt = f.table(bt, w)
        f.known(bt, w, {"id", key})
        bid = f.get(bt, "id", w, "str")
        if bid not in BEHAVIORS:
            raise f.error(f"{w}.id", f"unknown behaviour {bid!r}; valid ids: {list(BEHAVIORS)}")
        items = f.get(bt, key, w, "list")
        if not items or not all(isinstance(s, str) and s.strip() for s in items):
            raise f.error(f"{w}.{key}", "expected a non-empty list of sentences")
        out.setdefault(bid, []).extend(items)
    return out


def collection_behaviors(name: str) -> list[Behavior]:
    """The behaviours of one collection, in file order; ValueError for an unknown name."""
    if name not in COLLECTIONS:
        raise ValueError(f"unknown collection {name!r}; valid collections: {list(COLLECTIONS)}")
    return [b for b in BEHAVIORS.values() if b.collection == name]


__all__ = [
    "BEHAVIORS",
    "COLLECTIONS",
    "THESIS_COLLECTIONS",
    "Behavior",
    "Decision",
    "MapFileError",
    "UnknownBehaviorError",
    "collection_behaviors",
    "get_behavior",
    "load_behavior_sentences",
    "load_behaviors",
]
