"""The rows and verdicts of ``cnmpc verify`` as a rich table, Markdown and JSON."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

from rich.table import Table

from cnmpc.bench.targets import Verdict
from cnmpc.bench.verify import VerifyRow


def _dash(fmt: Callable[[Any], str]) -> Callable[[Any], str]:
    return lambda v: "–" if v is None else fmt(v)


def _mm(v: float) -> str:
    return f"{1e3 * v:.3f}"


def _g(v: float) -> str:
    return f"{v:.3g}"


def _yes(v: bool) -> str:
    return "yes" if v else "no"


class Column(NamedTuple):
    """A column of the table: its header and a row's cell."""

    header: str
    cell: Callable[[VerifyRow], str]


def _field(name: str, fmt: Callable[[Any], str]) -> Callable[[VerifyRow], str]:
    return lambda r: "–" if r.error else _dash(fmt)(getattr(r, name))


COLUMNS: tuple[Column, ...] = (
    Column("scenario", lambda r: r.scenario),
    Column("solver", lambda r: r.solver),
    Column("plant", lambda r: r.plant),
    Column("reached", lambda r: "error" if r.error else _yes(r.reached)),
    Column("pos. err. after 1 s [mm]", _field("position_error_after_1s_m", _mm)),
    Column("final [mm]", _field("position_error_final_m", _mm)),
    Column("coll. steps", _field("collision_steps", str)),
    Column("min clear. [mm]", _field("min_clearance_m", lambda v: f"{1e3 * v:.1f}")),
    Column("path progress", _field("path_progress", lambda v: f"{v:.4f}")),
    Column("viol. pos.", _field("position_violation", _g)),
    Column("viol. vel.", _field("velocity_violation", _g)),
    Column("viol. acc.", _field("acceleration_violation", _g)),
    Column("viol. jerk", _field("jerk_violation", _g)),
    Column("max a/a_max", _field("max_acceleration_ratio", lambda v: f"{v:.3f}")),
    Column("max j/j_max", _field("max_jerk_ratio", lambda v: f"{v:.3f}")),
    Column("max step [ms]", _field("solve_ms_max", lambda v: f"{v:.1f}")),
    Column("≤ Ts", lambda r: "–" if r.error else _yes(r.within_period)),
    Column("failed solves", _field("solver_failures", str)),
)


#: The first columns name the case.
KEY_COLUMNS = 3


def _mark(v: Verdict) -> str:
    return {True: "PASS", False: "FAIL", None: "not run"}[v.ok]


def verdict_lines(results: Sequence[Verdict]) -> list[str]:
    """One line per target: ``PASS|FAIL|not run  target: detail``."""
    return [f"{_mark(v):7s}  {v.target}: {v.detail}" for v in results]


def rich_table(rows: Sequence[VerifyRow], title: str = "cnmpc verify") -> Table:
    """The rows as a rich table, one row per run."""
    t = Table(title=title)
    for i, col in enumerate(COLUMNS):
        # The case (scenario, solver, plant) on one line; the figures' headers wrap instead.
        t.add_column(col.header, no_wrap=i < KEY_COLUMNS, overflow="fold")
    for r in rows:
        t.add_row(*(c.cell(r) for c in COLUMNS))
    return t


def markdown_table(rows: Sequence[VerifyRow]) -> str:
    """The rows as a Markdown table."""
    lines = [
        "| " + " | ".join(c.header for c in COLUMNS) + " |",
        "|" + "|".join("---" for _ in COLUMNS) + "|",
    ]
    lines += ["| " + " | ".join(c.cell(r) for c in COLUMNS) + " |" for r in rows]
    return "\n".join(lines)


def meta_lines(meta: dict[str, Any]) -> list[str]:
    """Where and when the runs were made (:func:`cnmpc.bench.machine.machine_info`)."""
    versions = ", ".join(f"{k} {v}" for k, v in meta.get("versions", {}).items())
    partial = []
    if "runs_done" in meta:
        partial = [f"- **partial**: {meta['runs_done']} runs done so far, the others still running"]
    return [
        *partial,
        f"- command: `{meta.get('command', '')}`",
        f"- date: {meta.get('date', '')}",
        f"- machine: {meta.get('cpu', '')}, {meta.get('cores', '')} cores, "
        f"{meta.get('platform', '')}, Python {meta.get('python', '')}",
        f"- versions: {versions}",
        f"- load average (1 min): {meta.get('load_start')} at the start, "
        f"{meta.get('load_end')} at the end",
        *([f"- time budget: {meta['budget']}"] if "budget" in meta else []),
    ]


def to_markdown(rows: Sequence[VerifyRow], results: Sequence[Verdict], meta: dict[str, Any]) -> str:
    """The whole verification as Markdown: machine, table, verdicts."""
    errors = [f"- {r.scenario}/{r.solver}/{r.plant}: {r.error}" for r in rows if r.error]
    out = [
        "# cnmpc verify",
        "",
        *meta_lines(meta),
        "",
        markdown_table(rows),
        "",
        "## Targets",
        "",
        *(f"- **{_mark(v)}** {v.target}: {v.detail}" for v in results),
    ]
    if errors:
        out += ["", "## Errors", "", *errors]
    return "\n".join(out) + "\n"


def to_json(
    rows: Sequence[VerifyRow], results: Sequence[Verdict], meta: dict[str, Any]
) -> dict[str, Any]:
    """The whole verification as a JSON-ready dictionary."""
    return {
        "meta": meta,
        "runs": [dataclasses.asdict(r) | {"within_period": r.within_period} for r in rows],
        "targets": [dataclasses.asdict(v) for v in results],
        "all_hold": all(v.ok is not False for v in results),
    }
