"""The discrimination net: frames as a networkx tree, with model propagation.

Two graphs are kept.  ``frame_graph`` is the ``is_a`` tree itself (an
arborescence rooted at the root frame).  ``search_graph`` is the tree the
searches walk, in which every model, once introduced, is carried down: a node
is ``(frame, level)`` and each model is among its own children at the next
level where its family adds members (Sec. II, "Organizing the Model Space";
Fig. 2).  In a regular tree with branching n and depth k this gives N = n^k
distinct models at the bottom level.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import networkx as nx

from cmr_kb.errors import InvalidArgumentError
from cmr_kb.kb.frames import KnowledgeBase, ancestor_chain

__all__ = ["DiscriminationNet", "SearchNode", "FrameSummary"]

#: A node of the search graph: a frame carried to a level.
SearchNode = tuple[str, int]


@dataclass(frozen=True)
class FrameSummary:
    """One row of the net: what ``kb tree`` prints for a frame."""

    name: str
    parent: str | None
    level: int
    level_of_abstraction: int
    candidate: bool
    depth: int


class DiscriminationNet:
    """A model space R organized for heuristic search.

    Parameters
    ----------
    parents : mapping
        ``name -> parent name`` (None for the root), in display order.
    levels : mapping
        ``name -> search level``; each child's level exceeds its parent's.
    abstraction : mapping, optional
        ``name -> level of abstraction`` (Eq. 3); defaults to depth-based values.
    kb : KnowledgeBase, optional
        The knowledge base the tree came from, when there is one.

    Use :meth:`from_knowledge` for a knowledge base.
    """

    def __init__(
        self,
        parents: Mapping[str, str | None],
        levels: Mapping[str, int],
        abstraction: Mapping[str, int] | None = None,
        kb: KnowledgeBase | None = None,
    ):
        self.kb = kb
        self._order_index = {name: i for i, name in enumerate(parents)}
        self._parents = dict(parents)
        self._levels = dict(levels)
        roots = [n for n, p in parents.items() if p is None]
        if len(roots) != 1:
            raise InvalidArgumentError(f"a discrimination net needs exactly one root, got {len(roots)}")
        self.root = roots[0]
        depth_max = max(self._levels.values())
        self.frame_graph = nx.DiGraph()
        for name in parents:
            self.frame_graph.add_node(
                name,
                level=self._levels[name],
                level_of_abstraction=(abstraction[name] if abstraction else depth_max - self._levels[name]),
                candidate=name != self.root,
            )
        for name, parent in parents.items():
            if parent is not None:
                if self._levels[name] <= self._levels[parent]:
                    raise InvalidArgumentError(f"frame {name}: level {self._levels[name]} is not below its parent's")
                self.frame_graph.add_edge(parent, name)
        if not nx.is_arborescence(self.frame_graph):
            raise InvalidArgumentError("the frames do not form a tree")
        self._children = {n: sorted(self.frame_graph.successors(n), key=self._order_index.__getitem__) for n in parents}
        self.search_graph = self._propagate()
        self._below: dict[SearchNode, frozenset[str]] = {}

    @classmethod
    def from_knowledge(cls, kb: KnowledgeBase) -> "DiscriminationNet":
        """The net of a validated knowledge base."""
        parents = {name: frame.parent for name, frame in kb.frames.items()}
        levels = {name: kb.level(name) for name in kb.frames}
        abstraction = {name: kb.level_of_abstraction(name) for name in kb.frames}
        return cls(parents, levels, abstraction, kb)

    def _propagate(self) -> nx.DiGraph:
        g = nx.DiGraph()
        level = self._levels
        root_node = (self.root, 0)
        g.add_node(root_node)
        for child in self._children[self.root]:
            g.add_edge(root_node, (child, level[child]))
        for name in self._parents:
            if name == self.root:
                continue
            # The levels where this family gains members; the model is carried through each.
            kids = self._children[name]
            levels = sorted({level[name]} | {level[c] for c in kids})
            g.add_node((name, levels[0]))
            for here, below in zip(levels, levels[1:]):
                g.add_edge((name, here), (name, below))
                for child in kids:
                    if level[child] == below:
                        g.add_edge((name, here), (child, below))
        return g

    # -- queries ---------------------------------------------------------------------
    @property
    def models(self) -> list[str]:
        """The candidate models of R, in file order."""
        return [n for n in self._parents if n != self.root]

    @property
    def models_in_space(self) -> int:
        return len(self.models)

    @property
    def depth(self) -> int:
        """Number of search levels below the root."""
        return max((lvl for _, lvl in self.search_graph.nodes), default=0)

    def first_level(self) -> list[SearchNode]:
        """The first queue of best-first search: the root's children."""
        return sorted(self.search_graph.successors((self.root, 0)), key=self._order)

    def expand(self, node: SearchNode) -> list[SearchNode]:
        """Children of a search node, the model itself among them; [] at the bottom."""
        return sorted(self.search_graph.successors(node), key=self._order)

    def descendants_below(self, node: SearchNode) -> frozenset[str]:
        """Models reachable from ``node`` other than its own model.

        Memoized: the net does not change after construction, and A* asks for
        the same branches on every packet (a walk of the whole branch each
        time cost more than the search itself on large nets).
        """
        names = self._below.get(node)
        if names is None:
            names = frozenset(name for name, _ in nx.descendants(self.search_graph, node)) - {node[0]}
            self._below[node] = names
        return names

    def children(self, name: str) -> list[str]:
        """Frame children (``is_a``) of ``name``."""
        return list(self._children[name])

    def level(self, name: str) -> int:
        return self._levels[name]

    def parent(self, name: str) -> str | None:
        return self._parents[name]

    def ancestors(self, name: str) -> list[str]:
        """Frames above ``name``, nearest first."""
        return ancestor_chain(name, self._parents.__getitem__)

    def _order(self, node: SearchNode) -> int:
        return self._order_index[node[0]]

    def summary(self) -> list[FrameSummary]:
        """Frames in depth-first order, with level and level of abstraction (Eq. 3)."""
        rows = []
        for name in nx.dfs_preorder_nodes(
            self.frame_graph, self.root, sort_neighbors=lambda ns: sorted(ns, key=self._order_index.__getitem__)
        ):
            attrs = self.frame_graph.nodes[name]
            rows.append(
                FrameSummary(
                    name=name,
                    parent=self._parents[name],
                    level=attrs["level"],
                    level_of_abstraction=attrs["level_of_abstraction"],
                    candidate=attrs["candidate"],
                    depth=nx.shortest_path_length(self.frame_graph, self.root, name),
                )
            )
        return rows

    def text(self) -> str:
        """The readable form (``kb tree``): the frames indented by depth, levels, inheritance savings.

        Needs the knowledge base the net was made from (:meth:`from_knowledge`).
        """
        if self.kb is None:
            raise InvalidArgumentError("the text of a net needs its knowledge base (DiscriminationNet.from_knowledge)")
        data = self.to_dict()
        lines = [
            f"{self.kb.header.name}: {data['models_in_space']} models in {data['levels']} levels; "
            f"characteristics: {', '.join(data['characteristics'])}",
            f"{'frame':<24} {'level':>5} {'LA':>3}",
        ]
        for row in data["frames"]:
            label = "  " * row["depth"] + row["name"] + ("" if row["candidate"] else " (root)")
            lines.append(f"{label:<24} {row['level']:>5} {row['level_of_abstraction']:>3}")
        inh = data["inheritance"]
        lines.append(
            f"stored slot values: {inh['values_without_inheritance']} without inheritance (every model "
            f"stores all its slots; the paper's Eq. 6), {inh['values_with_inheritance']} with (each frame stores "
            f"only what it adds; Eq. 7), {100 * inh['saved_fraction']:.0f}% saved"
        )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """The net with level and level of abstraction per frame (``kb tree --json``).

        With a knowledge base, it also counts stored slot values without and
        with inheritance (Eqs. 6 and 7).
        """
        out: dict[str, Any] = {
            "frames": [
                {
                    "name": r.name,
                    "parent": r.parent,
                    "level": r.level,
                    "level_of_abstraction": r.level_of_abstraction,
                    "candidate": r.candidate,
                    "depth": r.depth,
                }
                for r in self.summary()
            ],
            "models_in_space": self.models_in_space,
            "levels": self.depth,
        }
        if self.kb is not None:
            count = self.kb.inheritance_count()
            out["characteristics"] = self.kb.characteristics
            out["inheritance"] = {
                "values_without_inheritance": count.without_inheritance,
                "values_with_inheritance": count.with_inheritance,
                "saved_fraction": count.saved_fraction,
            }
        return out
