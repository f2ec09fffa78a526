"""The hybrid state tree T: nodes h = (s, x) joined by refined actions.

A :class:`HybridNode` holds its discrete state (a node of the state graph), its continuous state
(a simulator :class:`~kinotamp.model.state.Snapshot` plus the object poses and arm configuration in
plain numbers), the action and sampled parameters that led to it, and every refinement tried from
it with its outcome. :meth:`HybridTree.to_json` is the tree as a guide (or a person) reads it:
each node with its name, discrete and continuous state, each edge with its action label,
feasibility and sampled parameters; :meth:`HybridTree.from_json` reads it back.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from kinotamp.model.refinement import Refinement
from kinotamp.model.state import Snapshot
from kinotamp.model.violations import Violation

__all__ = ["Attempt", "HybridNode", "HybridTree"]


@dataclass(slots=True)
class Attempt:
    """One refinement tried from a node: the action, the round it was tried in (0 first, then
    the retries), its sampled parameters and outcome, and the child it produced when it worked."""

    action: str
    target_state: int
    round: int
    params: dict
    violation: Violation | None
    child: int | None = None
    motion_cost: float = 0.0
    sim_seconds: float = 0.0

    @property
    def feasible(self) -> bool:
        """Whether the refinement worked (no violation)."""
        return self.violation is None

    def to_dict(self) -> dict:
        """Plain data, as in ``tree.json``'s edges."""
        return {
            "action": self.action,
            "target_state": self.target_state,
            "round": self.round,
            "feasible": self.feasible,
            "violation": None if self.violation is None else self.violation.to_dict(),
            "child": self.child,
            "params": self.params,
            "motion_cost": round(self.motion_cost, 4),
            "sim_seconds": round(self.sim_seconds, 4),
        }

    @classmethod
    def from_dict(cls, d: dict) -> Attempt:
        """The attempt :meth:`to_dict` wrote."""
        v = d.get("violation")
        return cls(
            d["action"],
            d["target_state"],
            d["round"],
            d.get("params", {}),
            None if v is None else Violation.from_dict(v),
            d.get("child"),
            d.get("motion_cost", 0.0),
            d.get("sim_seconds", 0.0),
        )


@dataclass(slots=True)
class HybridNode:
    """A node h = (s, x) of the hybrid tree: its discrete state (a state graph node and its atoms),
    its continuous state (object poses, arm joints, finger opening, drawers' joints, and the
    simulator snapshot),
    the action that led here, and the refinements tried from here."""

    id: int
    state: int  # node of the state graph
    atoms: frozenset[str]
    objects: dict[str, list[float]]  # name -> [x, y, z, qw, qx, qy, qz]
    robot: list[float]  # arm joint angles
    gripper: float  # finger opening, m
    fixtures: dict[str, float] = field(default_factory=dict)  # drawer -> its slide joint, m out
    parent: int | None = None
    action: str | None = None  # the action from the parent
    params: dict = field(default_factory=dict)  # its sampled continuous parameters
    depth: int = 0
    distance: int | None = None  # to the nearest goal in the state graph
    children: list[int] = field(default_factory=list)
    attempts: list[Attempt] = field(default_factory=list)
    rounds: int = 0  # expansion rounds run here (the first and its retries, since the last backtrack)
    total_rounds: int = 0
    backtracked_to: int = 0  # how often a guide chose this node to resume from
    exhausted: bool = False  # out of retries
    notes: list[str] = field(default_factory=list)  # the guide's words on choosing this node
    deferred: list[str] = field(default_factory=list)  # actions tried last from here (a guide's avoid)
    replans: list[dict] = field(default_factory=list)  # symbolic replanning asked for from here
    snapshot: Snapshot | None = None  # not part of the JSON
    refinement: Refinement | None = None  # the refinement that led here (segments), not part of the JSON

    @property
    def name(self) -> str:
        """``h<id>``, the node's name in the tree and in a guide's prompts."""
        return f"h{self.id}"

    def violations(self) -> list[Violation]:
        """Why the refinements tried from here failed, in the order they were tried."""
        return [a.violation for a in self.attempts if a.violation is not None]

    def to_dict(self) -> dict:
        """Plain data, as in ``tree.json`` (the snapshot and the refinement left out)."""
        return {
            "name": self.name,
            "id": self.id,
            "parent": self.parent,
            "depth": self.depth,
            "discrete_state": {"graph_node": self.state, "atoms": sorted(self.atoms)},
            "continuous_state": {
                "objects": {k: [round(float(x), 5) for x in v] for k, v in self.objects.items()},
                "robot": [round(float(x), 5) for x in self.robot],
                "gripper": round(float(self.gripper), 5),
                **(
                    {"fixtures": {k: round(float(v), 5) for k, v in self.fixtures.items()}}
                    if self.fixtures
                    else {}
                ),
            },
            "action": self.action,
            "params": self.params,
            "distance_to_goal": self.distance,
            "children": list(self.children),
            "rounds": self.total_rounds,
            "backtracked_to": self.backtracked_to,
            "exhausted": self.exhausted,
            "notes": list(self.notes),
            "deferred": list(self.deferred),
            "replans": list(self.replans),
            "edges": [a.to_dict() for a in self.attempts],
        }

    @classmethod
    def from_dict(cls, d: dict) -> HybridNode:
        """The node :meth:`to_dict` wrote (without a snapshot or a refinement)."""
        cs = d["continuous_state"]
        return cls(
            id=d["id"],
            state=d["discrete_state"]["graph_node"],
            atoms=frozenset(d["discrete_state"]["atoms"]),
            objects={k: list(v) for k, v in cs["objects"].items()},
            robot=list(cs["robot"]),
            gripper=cs["gripper"],
            fixtures=dict(cs.get("fixtures", {})),
            parent=d["parent"],
            action=d["action"],
            params=d.get("params", {}),
            depth=d["depth"],
            distance=d.get("distance_to_goal"),
            children=list(d["children"]),
            attempts=[Attempt.from_dict(a) for a in d.get("edges", [])],
            total_rounds=d.get("rounds", 0),
            backtracked_to=d.get("backtracked_to", 0),
            exhausted=d.get("exhausted", False),
            notes=list(d.get("notes", [])),
            deferred=list(d.get("deferred", [])),
        )


class HybridTree:
    """Nodes by id (the root is 0); children are added, never removed."""

    def __init__(self) -> None:
        self.nodes: list[HybridNode] = []

    def __len__(self) -> int:
        return len(self.nodes)

    def __getitem__(self, i: int) -> HybridNode:
        return self.nodes[i]

    @property
    def root(self) -> HybridNode:
        """The node h0: the initial discrete and continuous state."""
        return self.nodes[0]

    def add(self, node: HybridNode) -> HybridNode:
        """Append ``node`` (its id must be the next one) and link it to its parent."""
        if node.id != len(self.nodes):
            raise ValueError(f"node id {node.id} out of order (next is {len(self.nodes)})")
        self.nodes.append(node)
        if node.parent is not None:
            self.nodes[node.parent].children.append(node.id)
        return node

    def path_to(self, i: int) -> list[HybridNode]:
        """The nodes from the root to node ``i``."""
        out = []
        node: HybridNode | None = self.nodes[i]
        while node is not None:
            out.append(node)
            node = None if node.parent is None else self.nodes[node.parent]
        return out[::-1]

    def to_dict(self) -> dict:
        """``{"nodes": [...]}``, every node's plain data."""
        return {"nodes": [n.to_dict() for n in self.nodes]}

    def to_json(self, indent: int | None = 1) -> str:
        """``tree.json``: :meth:`to_dict` as sorted JSON."""
        return json.dumps(self.to_dict(), indent=indent, sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict) -> HybridTree:
        """The tree :meth:`to_dict` wrote."""
        tree = cls()
        for d in data["nodes"]:
            node = HybridNode.from_dict(d)
            tree.nodes.append(node)  # children come with the node
        return tree

    @classmethod
    def from_json(cls, text: str) -> HybridTree:
        """The tree :meth:`to_json` wrote."""
        return cls.from_dict(json.loads(text))
