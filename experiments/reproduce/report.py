"""The reproductions' shared report: markdown tables "paper vs ours", notes, plots, all written atomically.

A :class:`Report` is one reproduction's result: its set-up, its tables (:class:`Table`: a title, a source, columns,
rows of already formatted cells, notes) and the machine-readable comparisons (:class:`Comparison`: one paper
number and our numbers for it). :func:`write_report` writes into the run folder

- ``report.md``: the markdown (what the command prints);
- ``results.json``: every comparison as plain data (paper value, our values, units, where the paper prints it);
- the report's plots (PNG, matplotlib Agg), each saved to a temporary file in the folder and renamed.

Numbers are formatted by :func:`fmt` (ours: 3 significant digits) and :func:`fmt_paper` (the paper's, exactly as
transcribed: ``repr``-like shortest form), so the paper column shows the transcribed value unchanged.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from armbench.core.files import to_plain, write_text_atomically

#: what a missing number looks like in a table
MISSING = "—"


def fmt(x: float | None, digits: int = 3) -> str:
    """One of our numbers: ``digits`` significant digits (``:g``), ``—`` for ``None``; ``inf``/``nan`` spelled out."""
    if x is None:
        return MISSING
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g}"


def fmt_pm(mean: float, std: float, n: int, digits: int = 3) -> str:
    """``mean ± std`` over ``n`` seeds (just the mean for one seed)."""
    return fmt(mean, digits) if n <= 1 else f"{fmt(mean, digits)} ± {fmt(std, 2)}"


def fmt_paper(x: float | str | None) -> str:
    """A paper's number as transcribed (shortest exact form, e.g. ``2.276e-05``), or its text claim."""
    if x is None:
        return MISSING
    if isinstance(x, str):
        return x
    return f"{float(x):g}" if float(x) == float(f"{float(x):g}") else repr(float(x))


def fmt_joints(values: Sequence[float], digits: int = 3) -> str:
    """Per-joint values as ``a / b / c``."""
    return " / ".join(fmt(v, digits) for v in values)


def fmt_paper_joints(values: Sequence[float]) -> str:
    """A paper's per-joint values as ``a / b / c``."""
    return " / ".join(fmt_paper(v) for v in values)


@dataclasses.dataclass
class Table:
    """One markdown table.

    :param title: heading.
    :param columns: column headers.
    :param rows: formatted cells, one list per row (same length as ``columns``).
    :param source: where the paper's numbers come from (paper, section, table/page).
    :param notes: bullets printed under the table.
    """

    title: str
    columns: list[str]
    rows: list[list[str]] = dataclasses.field(default_factory=list)
    source: str = ""
    notes: list[str] = dataclasses.field(default_factory=list)

    def add(self, cells: Sequence[Any]) -> None:
        """Append a row (cells converted with ``str``); its length must match :attr:`columns`."""
        if len(cells) != len(self.columns):
            raise ValueError(f"table {self.title!r}: a row has {len(cells)} cells, expected {len(self.columns)}")
        self.rows.append([str(c) for c in cells])

    def to_markdown(self) -> str:
        """The table as GitHub markdown (``|`` in cells escaped)."""
        def row(cells: Sequence[str]) -> str:
            return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

        lines = [f"### {self.title}", ""]
        if self.source:
            lines += [f"Paper: {self.source}.", ""]
        lines += [row(self.columns), "|" + "|".join("---" for _ in self.columns) + "|"]
        lines += [row(r) for r in self.rows]
        if self.notes:
            lines += [""] + [f"- {n}" for n in self.notes]
        return "\n".join(lines)


@dataclasses.dataclass
class Comparison:
    """One paper number and ours (plain data for ``results.json`` and the tests).

    :param table: the table it appears in.
    :param item: which row/case (e.g. ``"Table 3 row 1"``).
    :param quantity: what is compared (e.g. ``"RMS error"``), with its unit.
    :param paper: the paper's value as transcribed (number, list, text claim, or ``None``).
    :param ours: our values by plant (``{"analytic": …, "pybullet": …}``), numbers or lists.
    :param source: where the paper prints it.
    """

    table: str
    item: str
    quantity: str
    paper: Any
    ours: dict[str, Any]
    source: str = ""


@dataclasses.dataclass
class Report:
    """One paper's reproduction (see the module docstring).

    :param name: the reproduction's name (``"fpga-smc"``, ``"ctc-matlab"``, ``"prob-dob-ismc"``, ``"fuzzy-gdo"``).
    :param title: the reproduction's subject, one line.
    :param paper: the paper the numbers were transcribed from: its title (docs/references.md lists the papers).
    :param setup: bullets: what we ran and every choice the paper leaves open.
    :param tables: the tables.
    :param differences: bullets: where ours differ from the paper's and why.
    :param not_run: bullets: what was not run and why.
    :param comparisons: the machine-readable comparisons.
    :param plots: ``(file name, draw function(path))`` of each plot.
    :param budget: the budget's name.
    """

    name: str
    title: str
    paper: str
    setup: list[str] = dataclasses.field(default_factory=list)
    tables: list[Table] = dataclasses.field(default_factory=list)
    differences: list[str] = dataclasses.field(default_factory=list)
    not_run: list[str] = dataclasses.field(default_factory=list)
    comparisons: list[Comparison] = dataclasses.field(default_factory=list)
    plots: list[tuple[str, Callable[[Path], None]]] = dataclasses.field(default_factory=list)
    budget: str = "full"

    def to_markdown(self, command: str | None = None) -> str:
        """The whole report as markdown."""
        lines = [f"## {self.name}: {self.title}", ""]
        if command:
            lines += ["```", command, "```", ""]
        lines += [f"Paper: \"{self.paper}\" (docs/references.md). Budget: {self.budget}.", ""]
        if self.setup:
            lines += ["**Set-up**", ""] + [f"- {s}" for s in self.setup] + [""]
        for table in self.tables:
            lines += [table.to_markdown(), ""]
        if self.differences:
            lines += ["**Where ours differ from the paper, and why**", ""] + [f"- {d}" for d in self.differences]
            lines += [""]
        if self.not_run:
            lines += ["**Not run**", ""] + [f"- {d}" for d in self.not_run] + [""]
        if self.plots:
            lines += ["**Plots**: " + ", ".join(f"`{name}`" for name, _ in self.plots), ""]
        return "\n".join(lines).rstrip() + "\n"

    def to_json(self) -> dict[str, Any]:
        """The comparisons and the set-up as plain data."""
        return {"name": self.name, "title": self.title, "paper": self.paper, "budget": self.budget,
                "setup": self.setup, "differences": self.differences, "not_run": self.not_run,
                "comparisons": [to_plain(dataclasses.asdict(c)) for c in self.comparisons]}


def write_report(report: Report, out: str | Path, command: str | None = None) -> dict[str, Path]:
    """Write ``report.md``, ``results.json`` and the plots into ``out`` (created); returns the paths by name."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"report": out / "report.md", "results": out / "results.json"}
    for name, draw in report.plots:
        path = out / name
        draw(path)
        paths[name] = path
    write_text_atomically(paths["results"], json.dumps(report.to_json(), indent=2, ensure_ascii=False) + "\n")
    write_text_atomically(paths["report"], report.to_markdown(command))
    return paths


__all__ = ["Comparison", "MISSING", "Report", "Table", "fmt", "fmt_joints", "fmt_paper", "fmt_paper_joints",
           "fmt_pm", "write_report"]
