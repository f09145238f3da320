"""Tables as Markdown: ours as ``mean ± std [95 % interval]`` over seeds, the paper's rows in italics, labelled *paper*."""

from __future__ import annotations

from mtnav.report.tables import Cell, Row, Table


def fmt_cell(cell: Cell | float | None, source: str, digits: int = 2) -> str:
    if isinstance(cell, Cell):
        if cell.mean is None:
            return "—"
        text = f"{cell.mean:.{digits}f}" if cell.std is None else f"{cell.mean:.{digits}f} ± {cell.std:.{digits}f}"
        if cell.low is not None and cell.high is not None:
            text += f" [{cell.low:.{max(digits - 1, 1)}f}, {cell.high:.{max(digits - 1, 1)}f}]"
        return text
    if cell is None:
        return ""
    if source == "delta":
        return f"{cell:+.{digits}f}"
    return f"*{cell:.{digits}f}*"


def _digits(column: str) -> int:
    """Seconds per episode are small: three decimals, as the paper prints them."""
    return 3 if "Time" in column else 2


def _label(row: Row) -> str:
    if row.source == "paper":
        return "*paper*"
    label = row.label
    if row.missing:
        label += f" (missing: {', '.join(row.missing)})"
    return label


def table_markdown(table: Table) -> str:
    head = [*table.lead, *table.columns]
    lines = [f"### {table.title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in table.rows:
        lead = [_label(row), *row.lead] if len(table.lead) > 1 else [_label(row)]
        lead = (lead + [""] * len(table.lead))[: len(table.lead)]
        lines.append("| " + " | ".join(lead + [fmt_cell(c, row.source, _digits(col)) for c, col in zip(row.cells, table.columns)]) + " |")
    for note in table.notes:
        lines += ["", f"_{note}_"]
    return "\n".join(lines)
