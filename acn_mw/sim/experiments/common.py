"""What every ``acn sweep`` experiment writes: a CSV, a PNG and a markdown page, and where its
independent runs go.

The markdown page puts our measured figure beside the thesis's (figure number and what the
thesis reports) so a reader can compare without opening the thesis. :func:`run_pool` runs a
sweep's tasks in a local process pool, one worker per core, or — inside
:func:`on_dask_cluster` (``acn sweep --executor dask --scheduler ADDRESS``) — on the workers of
a Dask distributed cluster (the optional extra ``acn_mw[cluster]``); either way the results
come back in task order, so the files are the same.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from acn_mw.progress import Progress


@dataclass(frozen=True)
class Experiment:
    """One ``acn sweep NAME``: ``run(out_dir, quick, seed)`` returns the files it wrote;
    ``replot(out_dir)``, if given, redraws the plots and the page from the CSV a run wrote there.
    An experiment with ``profiles`` runs each point once per DRofACN profile, and its ``run``
    also takes ``profiles=`` (a subset: the other profiles' rows are kept from the CSV in ``out_dir``)."""

    help: str
    run: Callable[..., list[Path]]
    replot: Callable[[Path], list[Path]] | None = None
    profiles: tuple[str, ...] = ()


_dask_client = None  # the Dask client while a sweep runs inside on_dask_cluster


class ClusterError(RuntimeError):
    """The Dask cluster cannot be used: the extra is missing, or the scheduler does not answer."""


@contextmanager
def on_dask_cluster(scheduler: str, timeout_s: float = 10.0) -> Iterator[Any]:
    """Inside this block :func:`run_pool` sends its tasks to the workers of the Dask scheduler at
    ``scheduler`` (``tcp://HOST:8786``). The workers must have acn_mw installed, as the tasks
    are its functions."""
    global _dask_client
    try:
        from distributed import Client
    except ImportError:
        raise ClusterError("the Dask executor needs the cluster extra: pip install 'acn_mw[cluster]'") from None
    try:
        client = Client(scheduler, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ClusterError(f"no Dask scheduler answers at {scheduler!r}: {exc}") from None
    previous, _dask_client = _dask_client, client
    try:
        yield client
    finally:
        _dask_client = previous
        client.close()


def run_pool(work: Callable[[Any], Any], tasks: Sequence[Any], progress: Progress, done: int = 0,
             journal: Path | None = None) -> list[Any]:
    """``work`` over ``tasks`` in worker processes (one per core, or the Dask cluster's workers
    inside :func:`on_dask_cluster`), results in task order; ``progress`` advances from ``done``
    as tasks finish.

    With a ``journal`` (JSON-lines; the tasks and results must be JSON), each result is written
    there the moment it comes back, and tasks already there are not run again: an interrupted
    sweep goes on where it stopped. The caller deletes the journal once its files are written."""
    results: list[Any] = [None] * len(tasks)
    pending = list(range(len(tasks)))
    if journal is not None:
        pending = _resume(journal, tasks, results)
        done += len(tasks) - len(pending)
        progress.update(done)
    record = _journal_writer(journal, tasks)
    if _dask_client is not None:
        from distributed import as_completed as finished_futures

        submitted = [_dask_client.submit(work, tasks[k], pure=False) for k in pending]
        index = {future.key: k for k, future in zip(pending, submitted)}
        for finished, future in enumerate(finished_futures(submitted, loop=_dask_client.loop), done + 1):
            results[index[future.key]] = record(index[future.key], future.result())
            progress.update(finished)
        return results
    workers = max(1, min(os.cpu_count() or 1, len(pending)))
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(work, tasks[k]): k for k in pending}
        for finished, future in enumerate(as_completed(futures), done + 1):
            results[futures[future]] = record(futures[future], future.result())
            progress.update(finished)
    return results


def _resume(journal: Path, tasks: Sequence[Any], results: list[Any]) -> list[int]:
    """Fill ``results`` from the journal of an earlier, interrupted run of the same tasks; the
    indices still to run. A line that does not parse (the run was killed while writing it) or
    whose task is not one of these is passed over."""
    index = {task: k for k, task in enumerate(tasks)}
    found: set[int] = set()
    if journal.is_file():
        for line in journal.read_text(encoding="utf-8").splitlines():
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue
            k = index.get(entry.get("task")) if isinstance(entry, dict) and "result" in entry else None
            if k is not None:
                results[k] = entry["result"]
                found.add(k)
    return [k for k in range(len(tasks)) if k not in found]


def _journal_writer(journal: Path | None, tasks: Sequence[Any]) -> Callable[[int, Any], Any]:
    """``record(k, result)``: appends task ``k``'s result to the journal (if any), returns it."""
    if journal is None:
        return lambda k, result: result
    if journal.is_file() and not journal.read_bytes().endswith(b"\n") and journal.stat().st_size:
        with journal.open("a", encoding="utf-8") as f:
            f.write("\n")  # end the line a kill cut short, so the next result is a line of its own

    def record(k: int, result: Any) -> Any:
        with journal.open("a", encoding="utf-8") as f:
            f.write(json.dumps({"task": tasks[k], "result": result}) + "\n")
        return result

    return record


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    """The rows under the union of their keys, in first-seen order (rows kept from an older CSV
    may lack a column added since: their cell is left empty)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as out:
        writer = csv.DictWriter(out, fieldnames=list(dict.fromkeys(k for row in rows for k in row)))
        writer.writeheader()
        writer.writerows(rows)
    return path


def read_csv(path: Path) -> list[dict[str, Any]]:
    """The rows :func:`write_csv` wrote, numbers as int or float again."""

    def value(text: str) -> Any:
        for kind in (int, float):
            try:
                return kind(text)
            except ValueError:
                pass
        return {"True": True, "False": False}.get(text, text)

    with path.open(newline="", encoding="utf-8") as f:
        return [{k: value(v) for k, v in row.items()} for row in csv.DictReader(f)]


def line_plot(path: Path, series: dict[str, tuple[Sequence[float], Sequence[float]]], xlabel: str,
              ylabel: str, title: str, logx: bool = False, hlines: dict[str, float] | None = None,
              reference: dict[str, tuple[Sequence[float], Sequence[float]]] | None = None,
              vlines: dict[str, float] | None = None) -> Path:
    """One line per series {label: (xs, ys)}; ``hlines`` / ``vlines`` draw labelled reference
    levels, ``reference`` labelled points without lines (the thesis's own figures)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
    for label, (xs, ys) in series.items():
        ax.plot(xs, ys, marker="o", markersize=3, label=label)
    for label, (xs, ys) in (reference or {}).items():
        ax.plot(xs, ys, linestyle="none", marker="*", markersize=11, markeredgecolor="black", label=label)
    for label, level in (hlines or {}).items():
        ax.axhline(level, linestyle="--", linewidth=1, color="grey")
        ax.annotate(label, (ax.get_xlim()[0], level), fontsize=8, color="grey", va="bottom")
    for label, level in (vlines or {}).items():
        ax.axvline(level, linestyle="--", linewidth=1, color="grey")
        ax.annotate(label, (level, ax.get_ylim()[1]), fontsize=8, color="grey", va="top", rotation=90)
    if logx:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    if series or reference:
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def markdown_table(rows: Sequence[dict[str, Any]], digits: int = 3) -> str:
    if not rows:
        return "(no rows)\n"
    keys = list(rows[0].keys())

    def cell(v: Any) -> str:
        return f"{v:.{digits}f}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(cell(r[k]) for k in keys) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def write_markdown(path: Path, title: str, thesis: str, body: str, figures: Sequence[Path] = ()) -> Path:
    """``thesis``: which figure of the thesis this reproduces and what it reports."""
    parts = [f"# {title}\n", f"**Thesis:** {thesis}\n", body.rstrip() + "\n"]
    parts += [f"![{p.stem}]({p.name})\n" for p in figures]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
