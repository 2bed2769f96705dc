"""Frames and slot inheritance.

A frame is one model family: a name, the frame it ``is_a``, and the slots it
sets itself.  Every slot it does not set is inherited from the nearest ancestor
that sets it (an own value overrides; list slots such as ``masses`` are replaced
as a whole, not merged).  The level of a frame in the discrimination net and its
level of abstraction, Eq. (3), both follow from the ordered distinguishing
characteristics of the knowledge file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

from cmr_kb.errors import UnknownFrameError
from cmr_kb.kb.rulespec import RuleSpec
from cmr_kb.kb.schema import KnowledgeHeader, MonitoringSettings, ParameterBounds

__all__ = ["Frame", "SlotValue", "KnowledgeBase", "InheritanceCount", "ancestor_chain"]


def ancestor_chain(name: str, parent_of: Callable[[str], str | None]) -> list[str]:
    """The frames above ``name`` in an ``is_a`` tree, nearest first.

    ``parent_of`` gives a frame's parent (None at the root); the knowledge base and
    the discrimination net each pass their own table.
    """
    chain = []
    parent = parent_of(name)
    while parent is not None:
        chain.append(parent)
        parent = parent_of(parent)
    return chain


@dataclass(frozen=True)
class Frame:
    """One frame of the knowledge file.

    Attributes
    ----------
    name : str
        Frame name, the key of ``[frames.<name>]``.
    parent : str or None
        The ``is_a`` frame; None for the root.
    slots : dict
        The slots this frame sets itself (plain Python values).
    doc : str
        Free text.
    line : int or None
        Line of the frame's table header in the knowledge file.
    """

    name: str
    parent: str | None
    slots: dict[str, Any]
    doc: str = ""
    line: int | None = None


@dataclass(frozen=True)
class SlotValue:
    """An effective slot value and the frame it comes from."""

    value: Any
    origin: str


@dataclass(frozen=True)
class InheritanceCount:
    """Stored slot values with and without inheritance.

    ``without_inheritance`` counts a value for every slot of every frame, as a
    system without inheritance must store them (Eq. 6); ``with_inheritance``
    counts only the values frames set themselves, each stored once in the
    highest frame that defines it (Eq. 7).
    """

    without_inheritance: int
    with_inheritance: int

    @property
    def saved_fraction(self) -> float:
        if self.without_inheritance == 0:
            return 0.0
        return 1.0 - self.with_inheritance / self.without_inheritance


@dataclass
class KnowledgeBase:
    """A validated model space R: header and frames, with inheritance.

    Build it with :func:`cmr_kb.kb.load_knowledge`; the loader guarantees a
    single root, known parents and no cycles, so the methods here may walk the
    ``is_a`` chain freely.
    """

    header: KnowledgeHeader
    frames: dict[str, Frame]
    path: Path | None = None
    monitoring: MonitoringSettings = field(default_factory=MonitoringSettings)
    #: ``[parameters]`` tables: None -> the file's top-level table, frame name -> its own table.
    parameter_tables: dict[str | None, dict[str, ParameterBounds]] = field(default_factory=dict)
    #: The declarative monitoring rules of the file's ``[[rules]]`` tables, in file order.
    rules: tuple[RuleSpec, ...] = ()
    _children: dict[str, list[str]] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        self._children = {name: [] for name in self.frames}
        for frame in self.frames.values():
            if frame.parent is not None and frame.parent in self._children:
                self._children[frame.parent].append(frame.name)

    # -- structure -----------------------------------------------------------------
    @property
    def root(self) -> str:
        """Name of the frame with no parent."""
        return next(f.name for f in self.frames.values() if f.parent is None)

    @property
    def characteristics(self) -> list[str]:
        """Display names of the distinguishing characteristics, in level order."""
        return self.header.characteristic_names

    def frame(self, name: str) -> Frame:
        try:
            return self.frames[name]
        except KeyError:
            raise UnknownFrameError(name, list(self.frames)) from None

    def children(self, name: str) -> list[str]:
        """Frames whose ``is_a`` is ``name``, in file order."""
        self.frame(name)
        return list(self._children[name])

    def ancestors(self, name: str) -> list[str]:
        """The ``is_a`` chain above ``name``, nearest first."""
        self.frame(name)
        return ancestor_chain(name, lambda frame: self.frames[frame].parent)

    def __iter__(self) -> Iterator[str]:
        return iter(self.frames)

    def __len__(self) -> int:
        return len(self.frames)

    # -- inheritance ---------------------------------------------------------------
    def effective_slots(self, name: str) -> dict[str, SlotValue]:
        """Every slot of ``name``, own or inherited, with the frame it comes from."""
        result: dict[str, SlotValue] = {}
        for frame_name in [name, *self.ancestors(name)]:
            for slot, value in self.frames[frame_name].slots.items():
                result.setdefault(slot, SlotValue(value, frame_name))
        return result

    def slot_values(self, name: str) -> dict[str, Any]:
        """Effective slot values of ``name`` without their origin."""
        return {slot: sv.value for slot, sv in self.effective_slots(name).items()}

    def declared_parameters(self, name: str) -> dict[str, tuple[ParameterBounds, str | None]]:
        """The slots parameter identification may change in frame ``name``.

        The top-level ``[parameters]`` table applies to every frame; a frame's
        own ``[frames.<name>.parameters]`` adds entries or replaces inherited
        ones (nearest frame wins, as for slots), and ``free = false`` removes
        one.  Values are (bounds, the frame that declares them or None for the
        top-level table).  A file that declares no parameter at all gets the
        stiffness scale alone, ``EI = { scale = [0.25, 4.0] }``.
        """
        if not any(self.parameter_tables.values()):
            return {"EI": (ParameterBounds(scale=[0.25, 4.0]), None)}
        out: dict[str, tuple[ParameterBounds, str | None]] = {}
        for origin in [None, *reversed(self.ancestors(name)), name]:
            for slot, bounds in self.parameter_tables.get(origin, {}).items():
                if bounds.free:
                    out[slot] = (bounds, origin)
                else:
                    out.pop(slot, None)
        return out

    def _defined_levels(self, name: str) -> list[int]:
        slots = self.effective_slots(name)
        return [i + 1 for i, group in enumerate(self.header.characteristic_groups) if any(s in slots for s in group)]

    def defined_characteristics(self, name: str) -> list[str]:
        """The distinguishing characteristics v_j the frame has, own or inherited."""
        names = self.header.characteristic_names
        return [names[i - 1] for i in self._defined_levels(name)]

    def level(self, name: str) -> int:
        """Search level of a frame: the position of its deepest characteristic.

        The order of the characteristics defines the levels of the tree
        (Sec. II): a frame that has characteristic number i (1-based) and none
        after it sits on level i.  The root, which has none, is on level 0.
        """
        return max(self._defined_levels(name), default=0)

    def level_of_abstraction(self, name: str) -> int:
        """LA = C(v) - C(v_j), Eq. (3)."""
        return len(self.header.characteristics) - len(self.defined_characteristics(name))

    def is_candidate(self, name: str) -> bool:
        """Whether the frame is a model of R (every frame but the root)."""
        return self.frame(name).parent is not None

    def candidates(self) -> list[str]:
        return [n for n in self.frames if self.is_candidate(n)]

    def inheritance_count(self) -> InheritanceCount:
        """Stored slot values with full inheritance against none (Eqs. 6 and 7)."""
        without = sum(len(self.effective_slots(n)) for n in self.frames)
        with_ = sum(len(f.slots) for f in self.frames.values())
        return InheritanceCount(without, with_)
