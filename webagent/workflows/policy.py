"""The workflow policy pi_w (paper section 4): pick a demo, walk its lattice, act uniformly inside each step.

Per episode: choose demo ``d`` by goal similarity; at lattice vertex ``i`` sample an edge from
softmax(psi[d][i]); a skip edge moves the cursor without acting, a step edge yields an action drawn uniformly
from ``step(obs)`` (an empty set ends the episode): a Click, DoubleClick, Hover, Press (with the step's key) or Type
on an element its kind can act on, so every action pi_w takes is valid on the page it saw. An until edge acts so
on each page until the page shows its goal field, then moves on (at once, if the page already shows it); an each
edge acts once on each element its step selects that the episode has not acted on, then moves on.
Learning is REINFORCE on ``log sum_z p(a|z) pi(z)`` with a tabular EMA baseline per (demo, vertex):

    psi[d][i] += lr * (posterior(z | a) - pi(z)) * (G - V[d][i]),   posterior(z|a) ∝ p(a|z) pi(z)

The greedy (test) mode takes the most probable executable edge at every vertex.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from webagent.core.actions import Action, Terminate
from webagent.core.errors import WebAgentError
from webagent.core.files import atomic_write_text, read_text
from webagent.core.goal import Goal, closed_fields
from webagent.core.observation import Observation
from webagent.workflows.induction_config import WorkflowPolicyConfig
from webagent.workflows.lattice import Edge, WorkflowLattice
from webagent.workflows.scene import Scene, scene_of


class WorkflowScoresError(WebAgentError, ValueError):
    """A saved score file that does not fit the policy's lattices (other demos, other induction settings)."""


@dataclass(eq=False)
class TraceStep:
    """One choice at a vertex: ``likelihood[k]`` is p(a | edge k) for the action taken (one-hot for skips/stops)."""

    vertex: int
    chosen: int
    likelihood: np.ndarray
    allowed: np.ndarray | None = None  # edges pi was restricted to (executable_only); None = all

    def __eq__(self, other: object) -> bool:  # by value (the dataclass default compares arrays ambiguously)
        if not isinstance(other, TraceStep):
            return NotImplemented
        same_allowed = (self.allowed is None) == (other.allowed is None) and (
            self.allowed is None or np.array_equal(self.allowed, other.allowed))
        return (self.vertex, self.chosen) == (other.vertex, other.chosen) and same_allowed \
            and np.array_equal(self.likelihood, other.likelihood)


@dataclass
class WorkflowTrace:
    demo: int
    steps: list[TraceStep] = field(default_factory=list)


def goal_similarity_weights(goal: Goal, demo_goals: Sequence[Goal],
                            closed: Mapping[str, tuple[str, ...]] | None = None) -> np.ndarray:
    """Uniform over demos with the same field keys and, among those, the same values of the closed fields (the
    goal's kind: a demo that adds a todo says nothing about deleting one); otherwise weights
    1 / (|symmetric key difference| + 1)^2. ``closed``: the demo goals' closed fields (computed when None)."""
    same = np.array([g.keys == goal.keys for g in demo_goals], dtype=float)
    if same.any():
        closed = closed_fields(demo_goals) if closed is None else closed
        kind = {k: goal.fields[k].strip().lower() for k in closed if k in goal.fields}
        alike = same * np.array([all(g.fields.get(k, "").strip().lower() == v for k, v in kind.items())
                                 for g in demo_goals], dtype=float)
        chosen = alike if alike.any() else same
        return chosen / chosen.sum()
    weights = np.array([1.0 / (len(g.keys ^ goal.keys) + 1) ** 2 for g in demo_goals])
    return weights / weights.sum()


def softmax(logits: np.ndarray, allowed: np.ndarray | None = None) -> np.ndarray:
    """softmax(logits), restricted to ``allowed`` (a boolean mask with at least one True) when given."""
    if allowed is not None:
        logits = np.where(allowed, logits, -np.inf)
    z = np.exp(logits - logits.max())
    return z / z.sum()


class WorkflowActor:
    """Walks one lattice for one episode and records what the update needs."""

    def __init__(self, policy: WorkflowPolicy, demo: int, rng: np.random.Generator, greedy: bool) -> None:
        self.policy = policy
        self.lattice = policy.lattices[demo]
        self.rng = rng
        self.greedy = greedy
        self.cursor = 0
        self.trace = WorkflowTrace(demo)
        self.done = False
        self.repeating: int | None = None  # the until or each edge being repeated at the cursor, how often it
        self.repeats = 0                   # acted, its last action, and what an each edge has acted on
        self.repeated: Action | None = None
        self.taken: set[Action] = set()

    def _choose(self, obs: Observation, probs: np.ndarray) -> int:
        if not self.greedy:
            return int(self.rng.choice(len(probs), p=probs))
        edges = self.lattice.edges[self.cursor]
        for k in np.argsort(-probs, kind="stable"):
            if _executable(edges[k], scene_of(obs)):
                return int(k)
        return int(np.argmax(probs))

    def act(self, obs: Observation) -> Action:
        scene = scene_of(obs)
        while not self.done and self.cursor < self.lattice.n_steps:
            edges = self.lattice.edges[self.cursor]
            if self.repeating is not None:  # an until or each edge chosen here: no new choice, no new trace step
                edge = edges[self.repeating]
                if edge.kind == "each":
                    actions = self._untaken(edge.step.actions(obs))
                    if not actions or self.repeats >= self.policy.config.max_repeats:
                        self.repeating, self.cursor = None, edge.target
                        continue
                    self.repeats += 1
                    self.repeated = actions[int(self.rng.integers(len(actions)))]
                    self.taken.add(self.repeated)
                    return self.repeated
                if scene.shows(edge.until) or self.repeats >= self.policy.config.max_repeats:
                    self.repeating, self.cursor = None, edge.target
                    continue
                actions = edge.step.actions(obs)
                if not actions:
                    break
                self.repeats += 1
                # the same element again while the step still selects it: a step that selects both arrows of a
                # spinner would otherwise walk at random instead of counting up
                same = [a for a in actions if a == self.repeated]
                self.repeated = same[0] if same else actions[int(self.rng.integers(len(actions)))]
                return self.repeated
            allowed = None
            if self.policy.config.executable_only and not self.greedy:
                allowed = np.array([_executable(e, scene) for e in edges])
                allowed = allowed if allowed.any() else None
            probs = softmax(self.policy.logits[self.trace.demo][self.cursor], allowed)
            k = self._choose(obs, probs)
            edge = edges[k]
            if edge.step is None or (edge.until is not None and scene.shows(edge.until)):
                self.trace.steps.append(TraceStep(self.cursor, k, np.eye(len(edges))[k], allowed))
                self.cursor = edge.target
                continue
            actions = edge.step.actions(obs)
            if edge.kind == "each" and actions:
                actions = self._untaken(actions)
                if not actions:  # the episode already acted on each: done
                    self.trace.steps.append(TraceStep(self.cursor, k, np.eye(len(edges))[k], allowed))
                    self.cursor = edge.target
                    continue
            if not actions:
                self.trace.steps.append(TraceStep(self.cursor, k, np.eye(len(edges))[k], allowed))
                break
            action = actions[int(self.rng.integers(len(actions)))]
            likelihood = np.zeros(len(edges))
            for j, other in enumerate(edges):
                if other.step is not None and other.step.contains(scene, action):
                    likelihood[j] = max(1.0 / other.step.size(scene), self.policy.config.min_action_prob)
            self.trace.steps.append(TraceStep(self.cursor, k, likelihood, allowed))
            if edge.kind in ("until", "each"):
                self.repeating, self.repeats, self.repeated = k, 1, action
            else:
                self.cursor = edge.target
            self.taken.add(action)
            return action
        self.done = True
        return Terminate()


    def _untaken(self, actions: list[Action]) -> list[Action]:
        """Those of an each edge's ``actions`` this episode has not done yet (clicking a shade twice unselects it)."""
        return [a for a in actions if a not in self.taken]


def _executable(edge: Edge, scene: Scene) -> bool:
    """Whether taking ``edge`` on this page does something or moves on: a skip, a step that selects an element,
    an until edge whose field the page already shows."""
    return edge.step is None or edge.step.size(scene) > 0 or (edge.until is not None and scene.shows(edge.until))


class WorkflowPolicy:
    """pi_w over a set of lattices (one per demo). Implements ``webagent.core.policy.Policy``."""

    def __init__(self, lattices: Sequence[WorkflowLattice], config: WorkflowPolicyConfig = WorkflowPolicyConfig()) -> None:
        if not lattices:
            raise WebAgentError("WorkflowPolicy needs at least one workflow lattice (no demos given?)")
        self.lattices = list(lattices)
        self.config = config
        self.logits: list[list[np.ndarray]] = [
            [np.array([e.init_logit for e in out], dtype=float) for out in lat.edges] for lat in self.lattices
        ]
        self.baseline: list[np.ndarray] = [np.zeros(lat.n_steps) for lat in self.lattices]
        self.closed = closed_fields(lat.goal for lat in self.lattices)

    def choose_demo(self, goal: Goal, rng: np.random.Generator) -> int:
        weights = goal_similarity_weights(goal, [lat.goal for lat in self.lattices], self.closed)
        return int(rng.choice(len(weights), p=weights))

    def start(self, goal: Goal, rng: np.random.Generator) -> WorkflowActor:
        return WorkflowActor(self, self.choose_demo(goal, rng), rng, self.config.greedy)

    def greedy(self) -> WorkflowPolicy:
        """A view in test mode that shares this policy's scores."""
        view = WorkflowPolicy.__new__(WorkflowPolicy)
        view.lattices, view.logits, view.baseline, view.closed = self.lattices, self.logits, self.baseline, self.closed
        view.config = self.config.model_copy(update={"greedy": True})
        return view

    def probabilities(self, demo: int, vertex: int) -> np.ndarray:
        return softmax(self.logits[demo][vertex])

    def update(self, trace: WorkflowTrace, episode_return: float) -> None:
        """One REINFORCE step from an episode's trace; every step gets the episode return (gamma = 1)."""
        lr, alpha = self.config.learning_rate, self.config.baseline_alpha
        for step in trace.steps:
            logits = self.logits[trace.demo][step.vertex]
            pi = softmax(logits, step.allowed)
            joint = step.likelihood * pi
            posterior = joint / joint.sum() if joint.sum() > 0 else np.eye(len(pi))[step.chosen]
            advantage = episode_return - self.baseline[trace.demo][step.vertex]
            logits += lr * (posterior - pi) * advantage
            self.baseline[trace.demo][step.vertex] += alpha * advantage

    # ------------------------------------------------------------ persistence

    def scores_json(self) -> dict:
        return {
            "format": "webagent.workflow-scores",
            "version": 1,
            "demos": [
                {
                    "source": lat.source,
                    "vertices": [
                        {"baseline": float(self.baseline[d][i]),
                         "edges": [[str(e), e.target, float(x)] for e, x in zip(out, self.logits[d][i])]}
                        for i, out in enumerate(lat.edges)
                    ],
                }
                for d, lat in enumerate(self.lattices)
            ],
        }

    def save_scores(self, path: str | Path) -> Path:
        return atomic_write_text(path, json.dumps(self.scores_json()))

    def load_scores(self, path: str | Path) -> None:
        data = json.loads(read_text(path))
        demos = data.get("demos", [])
        if data.get("format") != "webagent.workflow-scores" or len(demos) != len(self.lattices):
            raise WorkflowScoresError(f"{path}: not workflow scores for these {len(self.lattices)} demos")
        for d, (lat, saved) in enumerate(zip(self.lattices, demos)):
            if len(saved["vertices"]) != lat.n_steps:
                raise WorkflowScoresError(f"{path}: demo {d} ({lat.source}) has {lat.n_steps} steps, file has {len(saved['vertices'])}")
            for i, (out, vertex) in enumerate(zip(lat.edges, saved["vertices"])):
                if [[str(e), e.target] for e in out] != [row[:2] for row in vertex["edges"]]:
                    raise WorkflowScoresError(f"{path}: demo {d} ({lat.source}) vertex {i}: edges differ from the induced lattice")
                self.logits[d][i][:] = [row[2] for row in vertex["edges"]]
                self.baseline[d][i] = vertex["baseline"]
