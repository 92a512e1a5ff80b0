"""Terminal output: a progress bar over a run and a one-screen summary (rich)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

console = Console(stderr=True)


@contextmanager
def progress(label: str, total: int) -> Iterator[Callable[[], None]]:
    """A progress bar of ``total`` steps; yields a function that advances it by one."""
    bar = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=False,
    )
    with bar:
        task = bar.add_task(label, total=total)
        yield lambda: bar.advance(task)


def _fmt(value: Any, scale: float = 1.0, unit: str = "") -> str:
    return "n/a" if value is None else f"{value * scale:.3g}{unit}"


def summary(m: dict[str, Any], out: Path | None = None) -> None:
    """Print the key metrics of a run."""
    t = Table(
        title=f"{m['scenario']} · {m['robot']} ({m['n_joints']} joints) · {m['solver']}",
        show_header=False,
    )
    t.add_column(style="bold")
    t.add_column()
    st = m["solve_time_ms"]
    t.add_row("steps", f"{m['steps']} × Ts {m['Ts']} s, horizon {m['horizon']}")
    t.add_row(
        "solve time",
        f"median {st['median']:.2f} ms · p95 {st['p95']:.2f} · max {st['max']:.2f} · first {st['first']:.2f}",
    )
    pe, oe = m["position_error_m"], m["orientation_error_rad"]
    t.add_row(
        "position error",
        f"final {_fmt(pe['final'], 1e3, ' mm')} · max after 1 s {_fmt(pe['max_after_1s'], 1e3, ' mm')}",
    )
    t.add_row(
        "orientation error",
        f"final {_fmt(oe['final'], 1, ' rad')} · max {_fmt(oe['max'], 1, ' rad')}",
    )
    lv = m["limit_violation"]
    stream = (
        f" · acceleration {lv['acceleration']:.3g} · jerk {lv['jerk']:.3g}"
        if lv.get("acceleration") is not None
        else ""
    )
    t.add_row(
        "limit violation",
        f"position {lv['position']:.3g} · velocity {lv['velocity']:.3g}{stream}",
    )
    if m.get("min_clearance_m") is not None:
        t.add_row(
            "clearance",
            f"min {m['min_clearance_m'] * 1e3:.1f} mm · collision steps {m['collision_steps']}"
            + (f" · guarded steps {m['guarded_steps']}" if m.get("guarded_steps") else ""),
        )
    if m.get("min_self_clearance_m") is not None:
        t.add_row(
            "self clearance",
            f"min {m['min_self_clearance_m'] * 1e3:.1f} mm · "
            f"self-collision steps {m['self_collision_steps']}",
        )
    if m.get("path_progress") is not None:
        pd = m["path_distance_m"]
        t.add_row(
            "path",
            f"progress {m['path_progress']:.4f} · distance max {pd['max'] * 1e3:.2f} mm, mean {pd['mean'] * 1e3:.2f} mm",
        )
    t.add_row(
        "solver failures", f"{m['solver_failures']} (fallback steps {m.get('fallback_steps', 0)})"
    )
    t.add_row("reached", "[green]yes[/green]" if m["reached"] else "[red]no[/red]")
    if out is not None:
        t.add_row("outputs", str(out))
    console.print(t)
