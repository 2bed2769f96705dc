"""Closed-loop tables in the layout of the paper's Tables 2 and 3.

One row per mode of the design model: the eigenvalue (re +/- im, one per conjugate pair) and
damping ratio of the uncontrolled structure (the actual plant's open loop, so
that with ``--plant`` the columns compare like with like), of the closed loop
on the design model, and of the closed loop on the actual plant.
"""

from __future__ import annotations

from dataclasses import dataclass

from cmr_kb.control.analysis import Pole, matched_poles
from cmr_kb.control.design import DesignReport

__all__ = ["TableRow", "loop_table", "format_pole", "format_loop_table"]


@dataclass(frozen=True)
class TableRow:
    """Order, then (pole, damping) for the plant's open loop, design closed loop and plant closed loop;
    ``design_open_loop`` is the uncontrolled design model."""

    order: int
    open_loop: Pole | None
    design: Pole | None
    plant: Pole | None
    design_open_loop: Pole | None = None


def format_pole(p: Pole | None) -> str:
    """'-1.313e-02 +/- 1.585e+00j' as in Table 2 ('+ 0.0' for a real pole)."""
    if p is None:
        return "-"
    if p.im == 0:
        return f"{p.re:.4e} + 0.0"
    return f"{p.re:.4e} ± {p.im:.4e}j"


def loop_table(report: DesignReport) -> list[TableRow]:
    """Rows for the design model's modes: each closed loop's pole assigned to the uncontrolled mode it
    moved from (:func:`cmr_kb.control.analysis.matched_poles`), the design model's to its open loop,
    the actual plant's to the plant's."""
    design_rows = matched_poles(report.open_loop, report.design_loop)
    plant_rows = matched_poles(report.uncontrolled, report.plant_loop)
    rows = []
    for i, p_open in enumerate(report.open_loop.poles):
        plant_open = report.uncontrolled.poles[i] if i < len(report.uncontrolled.poles) else None
        rows.append(TableRow(i + 1, plant_open, design_rows[i], plant_rows[i] if i < len(plant_rows) else None, p_open))
    return rows


def format_loop_table(report: DesignReport) -> str:
    """The table as text; the last column is the damping the controller adds on the actual plant
    (closed minus open loop), marked '*' where the closed loop is within 10 % of the open loop."""
    head = (
        f"{'order':>5}  {'uncontrolled plant':>27} {'zeta':>8}  {'closed loop, design model':>27} {'zeta':>8}  "
        f"{'closed loop, actual plant':>27} {'zeta':>8}  {'added':>9}"
    )
    lines = [head]
    added = {row["order"]: row for row in report.added_damping()}
    for row in loop_table(report):
        cells = []
        for p in (row.open_loop, row.design, row.plant):
            cells.append(f"{format_pole(p):>27} {('-' if p is None else f'{p.damping:.5f}'):>8}")
        extra = added.get(row.order)
        cells.append(
            "-".rjust(9) if extra is None else (f"{extra['added']:+.5f}" + ("*" if extra["barely"] else " ")).rjust(9)
        )
        lines.append(f"{row.order:>5}  " + "  ".join(cells))
    return "\n".join(lines)
