"""`drive(policy, sentence)`: one closed-loop episode from a sentence, and what the verifier saw.

The sentence goes to the policy as typed; the policy's unknown-word policy decides what
its learner reads (`lcil.Policy.rewrite`). The episode is `lcil.evaluate.closed_loop` of
one car — the same rollout, time limit and verifier — of the behaviour the sentence is
read as (`lcil.drive.intent`), from a start consistent with it. Besides that behaviour's
verdict, the result names every known behaviour whose route equals the lanes driven.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lcil.drive.intent import Intent, behaviors_starting_on, infer_behavior, run_behaviors, start_state
from lcil.evaluate.closed_loop import closed_loop, policy_conditioning
from lcil.evaluate.verifier import NONE_BRANCH, EpisodeOutcome
from lcil.lang.tokenizer import tokenize
from lcil.lang.unknown import Rewrite
from lcil.policy import Policy
from lcil.sim.road import RoadMap
from lcil.world.behaviors import BEHAVIORS, get_behavior


@dataclass
class Drive:
    """One driven sentence: what was read, where it started, what the verifier said."""

    sentence: str
    rewrite: Rewrite
    """what the learner read (words changed by the unknown-word policy)"""
    intent: Intent
    """the behaviour the sentence was read as"""
    start: np.ndarray
    """(4,) start state"""
    outcome: EpisodeOutcome
    trajectory: np.ndarray
    """(steps, 4) states, one per step (before its action)"""
    matches: tuple[str, ...]
    """known behaviours whose route is exactly the lanes driven"""
    algo: str = ""

    @property
    def behavior(self) -> str:
        return self.intent.behavior

    @property
    def steps(self) -> int:
        return self.outcome.steps

    @property
    def result(self) -> str:
        """ "success", "off_road", "stalled", "wrong_branch" or "timeout"."""
        return "success" if self.outcome.success else str(self.outcome.failure)

    def verdict(self) -> dict:
        """The verdict as plain data (the web page's JSON)."""
        o = self.outcome
        return {
            "sentence": self.sentence,
            "read_as": self.rewrite.text,
            "changes": self.rewrite.describe(),
            "behavior": self.behavior,
            "intent": self.intent.method,
            "result": self.result,
            "success": bool(o.success),
            "followed": bool(o.followed),
            "lanes": list(o.lanes),
            "decisions": [
                {
                    "at": d.at,
                    "instructed": d.instructed,
                    "executed": d.executed if d.executed is not None else NONE_BRANCH,
                }
                for d in o.decisions
            ],
            "matches": list(self.matches),
            "steps": int(o.steps),
            "progress": float(o.progress),
        }

    def summary(self) -> str:
        """The verdict in one sentence (`summarize`)."""
        return summarize(self.behavior, self.outcome)

    def read_words(self) -> list[dict]:
        """The sentence's words, each with what the learner read of it: `{"word", "read",
        "changed"}` (`read` None: dropped); under "encoder" every word was replaced."""
        changes = dict(self.rewrite.changes)
        whole = self.rewrite.policy == "encoder" and self.rewrite.changed
        out = []
        for w in tokenize(self.sentence):
            if whole:
                out.append({"word": w, "read": None, "changed": True})
            elif w in changes:
                out.append({"word": w, "read": changes[w], "changed": True})
            else:
                out.append({"word": w, "read": w, "changed": False})
        return out

    def describe(self) -> str:
        """The verdict in a few lines, as `lcil drive` prints it."""
        o = self.outcome
        lines = [
            f"instruction: {self.sentence}",
            f"words changed: {self.rewrite.describe()}"
            + (f" (read as: {self.rewrite.text})" if self.rewrite.changed else ""),
            f"read as behaviour: {self.behavior} ({self.intent.method}, score {self.intent.score:.2f})",
            f"start: x={self.start[0]:.0f} y={self.start[1]:.0f} θ={self.start[2]:.2f}",
            f"lanes driven: {' → '.join(o.lanes) if o.lanes else '(none)'}",
        ]
        for d in o.decisions:
            ex = d.executed if d.executed is not None else NONE_BRANCH
            lines.append(f"at {d.at}: {ex} (instructed {d.instructed})")
        lines.append(f"matches known behaviour: {', '.join(self.matches) if self.matches else 'none'}")
        lines.append(
            f"result: {self.result} after {o.steps} steps (route progress {o.progress:.0%})"
            + (", stood still" if o.stalled and not o.success else "")
        )
        return "\n".join(lines)


_BRANCH_WORDS = {
    "left": "turned left",
    "right": "turned right",
    "straight": "went straight on",
    "uturn": "made a U-turn",
    "exit1": "took the first exit",
    "exit2": "took the second exit",
    "exit3": "took the third exit",
}
_BRANCH_NOUNS = {
    "left": "a left turn",
    "right": "a right turn",
    "straight": "going straight on",
    "uturn": "a U-turn",
    "exit1": "the first exit",
    "exit2": "the second exit",
    "exit3": "the third exit",
}
_ENDINGS = {
    "off_road": "left the road",
    "stalled": "stopped",
    "timeout": "ran out of time",
}


def _street(roadmap: RoadMap, lane: str | None) -> str:
    seg = roadmap.segments.get(lane.split(":")[0]) if lane else None
    return seg.name if seg is not None and seg.name else ""


def _node_name(roadmap: RoadMap, node: str) -> str:
    if roadmap.roundabout is not None and node == roadmap.roundabout.id:
        return roadmap.roundabout.name or "the roundabout"
    j = roadmap.junctions.get(node)
    if j is None or not j.name:
        return f"the junction {node}"
    return "the junction of " + " and ".join(n.strip() for n in j.name.split("×"))


def summarize(behavior: str, outcome: EpisodeOutcome) -> str:
    """What the car did, in one sentence: "Turned right onto Krucza, then stopped 52 % along
    the route: it stood still." """
    roadmap = get_behavior(behavior).path().roadmap
    parts: list[str] = []
    before = ""  # the decision point the car never reached
    for d in outcome.decisions:
        where = _node_name(roadmap, d.at)
        if d.executed is None:
            if d.reached:
                parts.append(f"reached {where}")
            else:
                before = where
            break
        lane_out = next((lane for node, _, lane in outcome.transitions if node == d.at), None)
        street = _street(roadmap, lane_out)
        did = _BRANCH_WORDS.get(d.executed, f"took the {d.executed} branch")
        if d.at == getattr(roadmap.roundabout, "id", None):
            did += " at the roundabout"
        if street and d.executed != "uturn":
            did += f" along {street}" if d.executed == "straight" else f" onto {street}"
        if d.executed != d.instructed:
            did += f" instead of {_BRANCH_NOUNS.get(d.instructed, d.instructed)}"
        parts.append(did)
    progress = f"{round(outcome.progress * 100)} % along the route"
    stood = outcome.failure == "stalled" or (outcome.stalled and not outcome.success)
    if outcome.success:
        end = "completed the route"
    elif outcome.failure == "wrong_branch":
        end = f"the wrong way, {progress}"
    else:
        end = f"{_ENDINGS.get(str(outcome.failure), 'stopped')} {progress}"
        end += f", before {before}" if before else ""
        end += ": it stood still" if stood else ""
    if not parts:
        text = end
    elif outcome.success:
        text = ", ".join(parts) + " and " + end
    elif outcome.failure == "wrong_branch":
        text = ", ".join(parts) + ": " + end
    else:
        text = ", ".join(parts) + ", then " + end
    return text[0].upper() + text[1:] + "."


def matching_behaviors(lanes: Sequence[str]) -> tuple[str, ...]:
    """Known behaviours whose route is exactly `lanes`."""
    return tuple(b.id for b in BEHAVIORS.values() if tuple(b.route) == tuple(lanes))


def instruction_for(policy: object, behavior: str, sentence: str) -> str:
    """What `closed_loop` gives the policy: the sentence (language learners), the behaviour
    id (CIL) or nothing it reads (BC)."""
    cond = policy_conditioning(policy)
    return behavior if cond == "behavior" else sentence


def drive(
    policy: Policy,
    sentence: str,
    seed: int = 0,
    start: str | None = None,
    behavior: str | None = None,
    max_steps: int | None = None,
) -> Drive:
    """Drive `sentence` once with `policy` (one seed); see the module docstring.

    `start`: None (the evaluation's start distribution, drawn with `seed`), a lane id or
    "x,y,θ". `behavior`: judge against this behaviour instead of the one inferred.
    `max_steps`: the step limit (default: the verifier's time limit).
    """
    if not isinstance(sentence, str) or not tokenize(sentence):
        raise ValueError(f"an instruction needs at least one word, got {sentence!r}")
    if policy_conditioning(policy) == "sentence":
        (rw,) = policy.rewrite([sentence])  # raises for an unknown word under "refuse"
    else:
        rw = Rewrite(sentence, tuple(tokenize(sentence)))
    if behavior is not None:
        intent = Intent(get_behavior(behavior).id, "given", 1.0)
    else:
        cands = run_behaviors(policy)
        if start is not None and start.strip() in get_behavior(cands[0]).path().roadmap.lanes:
            cands = behaviors_starting_on(start.strip(), cands) or cands
        intent = infer_behavior(policy, sentence, cands, rw.tokens)
    s0 = start_state(intent.behavior, start, seed)
    res = closed_loop(
        policy,
        intent.behavior,
        1,
        seed,
        instruction_for(policy, intent.behavior, sentence),
        starts=s0[None],
        max_steps=max_steps,
        keep_trajectories=True,
    )
    ((outcome,),) = res.outcomes
    assert res.trajectories is not None  # kept: keep_trajectories=True
    traj = np.asarray(res.trajectories[0][0], dtype=np.float32)
    return Drive(
        sentence, rw, intent, s0, outcome, traj, matching_behaviors(outcome.lanes), str(getattr(policy, "algo", ""))
    )
