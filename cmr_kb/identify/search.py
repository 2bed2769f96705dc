"""Searching the discrimination net for the model that best matches a packet.

Three searches share one result type:

- :func:`best_first`, as Section II describes it: a queue of the first-level
  models sorted by J; while no model is within epsilon, the best one is
  replaced by its children (which include itself, by model propagation),
  until a match or the bottom of the tree.  In a regular well-ordered tree it
  evaluates C = n + (k - 1)(n - 1) models, Eq. (5).
- :func:`astar`, which returns the global minimum of J with an admissible
  lower bound on the J of a node's descendants.
- :func:`exhaustive`, the global-search baseline: every model, C = N, Eq. (4).
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Hashable

from cmr_kb.kb.net import DiscriminationNet, SearchNode

__all__ = ["QueueEntry", "TraceStep", "SearchResult", "best_first", "astar", "exhaustive", "SEARCHES"]

Evaluate = Callable[[str], float]
Bound = Callable[[SearchNode], float]
Refine = Callable[[SearchNode], "float | None"]


@dataclass(frozen=True)
class QueueEntry:
    """A model in the search queue: name, the level it is carried at, and J (or a bound)."""

    model: str
    level: int
    J: float
    bound: bool = False

    @property
    def label(self) -> str:
        """``model@level=J``, with ``~`` before ``=`` when J is a bound (as the CLI and TUI show it)."""
        return f"{self.model}@{self.level}{'~' if self.bound else ''}={self.J:.3g}"


@dataclass(frozen=True)
class TraceStep:
    """One step of a search: the queue after sorting and what the search did."""

    step: int
    queue: tuple[QueueEntry, ...]
    action: str

    @property
    def queue_text(self) -> str:
        """The queue as one line: each entry's :attr:`QueueEntry.label`, comma-separated."""
        return ", ".join(q.label for q in self.queue)


@dataclass(frozen=True)
class SearchResult:
    """What a search found and what it cost.

    Attributes
    ----------
    model : str
        The chosen model.
    J : float
        Its evaluation, Eq. (56).
    match : bool
        Whether J <= epsilon.
    evaluations : int
        Distinct models whose J was computed (C of Eqs. 4-5).
    models_in_space : int
        N, the number of models in R.
    search : str
        "best-first", "astar" or "exhaustive".
    trace : tuple of TraceStep
        The queue with J at each step.
    epsilon : float
        The error bound used.
    modes_used : int or None
        How many measured modes J compared (None: not recorded).
    weak : bool
        The packet held fewer modes than NM: J compared ``modes_used`` modes only, the
        tree's ordering (Eqs. 22-24, established on NM modes) does not hold for it, and
        a J within epsilon on fewer modes does not single out one model (Eq. 26).
    fallback : bool
        Best-first ended with no model within epsilon and A* continued the search
        (:func:`cmr_kb.identify.identify_model` with ``astar_fallback``); ``model`` and
        ``J`` are then the better of the two, and ``trace`` holds both searches.
    """

    model: str
    J: float
    match: bool
    evaluations: int
    models_in_space: int
    search: str
    trace: tuple[TraceStep, ...] = field(repr=False)
    epsilon: float = 0.0
    modes_used: int | None = None
    weak: bool = False
    fallback: bool = False

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (``identify --json``)."""
        return {
            "model": self.model,
            "J": self.J,
            "match": self.match,
            "epsilon": self.epsilon,
            "evaluations": self.evaluations,
            "models_in_space": self.models_in_space,
            "search": self.search,
            "modes_used": self.modes_used,
            "weak": self.weak,
            "fallback": self.fallback,
            "trace": [{"step": s.step, "action": s.action, "queue": [asdict(q) for q in s.queue]} for s in self.trace],
        }

    def text(self, modes: int) -> str:
        """The readable form (``identify``): each step's queue, then the model and its verdict.

        ``modes``: NM, the modes J is meant to compare (the knowledge file's ``modes``).
        """
        lines = [f"step {step.step}: {step.action}\n    queue: {step.queue_text}" for step in self.trace]
        verdict = "match" if self.match else f"no model within epsilon = {self.epsilon:g}; best found"
        if self.weak:
            verdict = f"WEAK {verdict}: J on {self.modes_used} of the {modes} modes, which may not single out one model"
        if self.fallback:
            verdict += "; best-first found none within epsilon and A* continued"
        lines.append(f"model: {self.model}  J = {self.J:.4g}  ({verdict})")
        lines.append(f"{self.search}: {self.evaluations} of {self.models_in_space} models evaluated")
        return "\n".join(lines)


class _Counter:
    """Memoizes J so that propagated copies of a model are not evaluated again."""

    def __init__(self, evaluate: Evaluate):
        self._evaluate = evaluate
        self.values: dict[str, float] = {}

    def __call__(self, name: str) -> float:
        if name not in self.values:
            self.values[name] = float(self._evaluate(name))
        return self.values[name]

    @property
    def count(self) -> int:
        return len(self.values)


def best_first(net: DiscriminationNet, evaluate: Evaluate, epsilon: float) -> SearchResult:
    """Best-first search with model propagation (Sec. II, "Variation of Best-First Search").

    Parameters
    ----------
    net : DiscriminationNet
        The organized model space R.
    evaluate : callable
        ``model name -> J``.
    epsilon : float
        A model with J <= epsilon is a match and ends the search.

    Notes
    -----
    Since each model is among its own children, no model ever leaves the queue
    once introduced; its entry moves down a level when it is expanded.  The
    search ends at a match, or when the best entry is at the bottom of its
    branch (it has no children left).  It finds the optimum when the tree is
    well ordered, Eqs. (22)-(24).
    """
    J = _Counter(evaluate)
    queue: list[SearchNode] = list(net.first_level())
    trace: list[TraceStep] = []
    step = 0
    while True:
        step += 1
        queue.sort(key=lambda node: (J(node[0]), net.level(node[0]), node[0]))
        entries = tuple(QueueEntry(name, level, J(name)) for name, level in queue)
        best = queue[0]
        if J(best[0]) <= epsilon:
            trace.append(TraceStep(step, entries, f"match: {best[0]} has J <= epsilon"))
            break
        children = net.expand(best)
        if not children:
            trace.append(TraceStep(step, entries, f"bottom: {best[0]} has no children; best of the queue"))
            break
        trace.append(TraceStep(step, entries, f"expand {best[0]} at level {best[1]}"))
        queue = children + queue[1:]
    best_name = queue[0][0]
    return SearchResult(
        best_name,
        J(best_name),
        J(best_name) <= epsilon,
        J.count,
        net.models_in_space,
        "best-first",
        tuple(trace),
        epsilon,
    )


def astar(
    net: DiscriminationNet,
    evaluate: Evaluate,
    lower_bound: Bound,
    epsilon: float,
    refine: Refine | None = None,
    response_key: Callable[[str], Hashable] | None = None,
) -> SearchResult:
    # Its parameters are documented as best_first's are (the same net and evaluate): docstrings alike.
    """A* search for the model with the least J in R.

    Parameters
    ----------
    net : DiscriminationNet
        The organized model space R.
    evaluate : callable
        ``model name -> J``.
    lower_bound : callable
        ``search node -> lower bound on J over the models below it``, other
        than the node's own model (``inf`` when there are none).  With
        :meth:`cmr_kb.identify.ModelEvaluator.lower_bound`, the triangle-
        inequality bound of :func:`cmr_kb.identify.heuristic.lower_bound_j`,
        it is admissible for every measurement, not only in well-ordered trees.
    epsilon : float
        Reported as ``match``; A* does not stop early at epsilon, it returns the
        optimum.
    refine : callable, optional
        ``search node -> a tighter admissible bound for the same branch, or None``.
        With it, ``lower_bound`` may be a cheap, loose bound: a branch that comes
        off the frontier is first refined (once) and goes back with the larger of
        its two bounds, and is expanded only if it comes off again.  A branch
        whose cheap bound already exceeds the optimum costs no refinement.
    response_key : callable, optional
        ``model name -> key``, equal exactly when two models have the same response
        (:meth:`cmr_kb.identify.ModelEvaluator.response_key`). With it, a model whose
        response is on the frontier already is not pushed again, and a branch whose
        models have the same set of responses as a branch still on the frontier is
        left to that branch: in a family with a pinned tip, 12 tip-mass branches hold
        the same 12 responses, and one of them is searched.

    Notes
    -----
    The frontier holds two kinds of entries: a model with its exact J, and the
    unexplored part of a branch with its bound.  When a model comes off the
    frontier first, no unexplored model can beat it.  Both bounds being
    admissible, so is their maximum, and the search still returns the least J.

    With ``response_key``, every response of R stays on the frontier: as a model
    entry of that response, or below a branch entry not expanded yet. A branch left
    out has all its responses below a branch entry still waiting, and that entry,
    when expanded, passes them on to its children in turn; so the least J is still
    returned, by the first model of that response to come off (exhaustive may name
    another model of the same response).
    """
    J = _Counter(evaluate)
    tie = itertools.count()
    frontier: list[tuple[float, int, str, SearchNode]] = []

    branch = "coarse" if refine is not None else "branch"
    pushed_responses: set[Hashable] = set()
    # Response sets of the branch entries on the frontier (not expanded yet), with counts.
    waiting: dict[frozenset[Hashable], int] = {}
    waiting_of: dict[SearchNode, frozenset[Hashable]] = {}

    def push_branch(node: SearchNode, dedupe: bool = False) -> None:
        if not net.expand(node):
            return
        responses: frozenset[Hashable] | None = None
        if response_key is not None and dedupe:
            responses = frozenset(response_key(name) for name in net.descendants_below(node))
            if waiting.get(responses, 0) > 0:
                return
        bound = lower_bound(node)
        if bound != float("inf"):
            heapq.heappush(frontier, (bound, next(tie), branch, node))
            if responses is not None:
                waiting[responses] = waiting.get(responses, 0) + 1
                waiting_of[node] = responses

    def push(node: SearchNode, dedupe: bool = False) -> None:
        if response_key is not None:
            key = response_key(node[0])
            if key in pushed_responses:
                push_branch(node, dedupe)
                return
            pushed_responses.add(key)
        heapq.heappush(frontier, (J(node[0]), next(tie), "model", node))
        push_branch(node, dedupe)

    seen: set[str] = set()
    for node in net.first_level():
        seen.add(node[0])
        push(node)
    trace: list[TraceStep] = []
    step = 0
    while True:
        step += 1
        entries = tuple(QueueEntry(n[0], n[1], value, kind != "model") for value, _, kind, n in sorted(frontier))
        value, _, kind, node = heapq.heappop(frontier)
        if kind == "model":
            trace.append(TraceStep(step, entries, f"optimum: {node[0]} has J below every bound left"))
            best = node[0]
            break
        if kind == "coarse" and refine is not None:
            tighter = refine(node)
            if tighter is not None and tighter > value:
                trace.append(
                    TraceStep(
                        step, entries, f"refine the bound of {node[0]} at level {node[1]}: {value:.4g} -> {tighter:.4g}"
                    )
                )
                heapq.heappush(frontier, (tighter, next(tie), "branch", node))
                continue
        trace.append(TraceStep(step, entries, f"expand {node[0]} at level {node[1]} (bound {value:.4g})"))
        responses = waiting_of.pop(node, None)
        if responses is not None:
            waiting[responses] -= 1
        # Children's branches are checked against those waiting (the first level, whose
        # branches hold most of R, is not: the set of responses would cost a slot
        # resolution of every model, as much as the search saves).
        for child in net.expand(node):
            if child[0] == node[0]:
                # The propagated copy: its own J is on the frontier already; only its branch is new.
                push_branch(child, dedupe=True)
                continue
            if child[0] not in seen:
                seen.add(child[0])
                push(child, dedupe=True)
    return SearchResult(best, J(best), J(best) <= epsilon, J.count, net.models_in_space, "astar", tuple(trace), epsilon)


def exhaustive(net: DiscriminationNet, evaluate: Evaluate, epsilon: float) -> SearchResult:
    """Global search: evaluate every model of R and return the least J, Eq. (4)."""
    J = _Counter(evaluate)
    models = net.models
    ranked = sorted(models, key=lambda name: (J(name), net.level(name), name))
    entries = tuple(QueueEntry(name, net.level(name), J(name)) for name in ranked)
    best = ranked[0]
    trace = (TraceStep(1, entries, f"all {len(models)} models evaluated; best {best}"),)
    return SearchResult(best, J(best), J(best) <= epsilon, J.count, net.models_in_space, "exhaustive", trace, epsilon)


SEARCHES = ("best-first", "astar", "exhaustive")
