"""The one progress-bar helper of FunArt: a rich bar on a terminal, silent otherwise (CI, pipes)."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator


@contextlib.contextmanager
def progress_bar(total: int, label: str, enabled: bool = True) -> Iterator[Callable[[str], None]]:
    """Yield ``advance(description)``; draws a bar only when ``enabled`` and stderr is a TTY."""
    if not enabled or total == 0 or not sys.stderr.isatty():
        yield lambda _desc: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    with Progress(
        TextColumn(f"[bold]{label}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn(), TextColumn("{task.description}"),
        console=Console(stderr=True), transient=False,
    ) as bar:
        task = bar.add_task("", total=total)

        def advance(desc: str) -> None:
            bar.update(task, advance=1, description=desc)

        yield advance


@contextlib.contextmanager
def sequence_progress(sequence, label: str, enabled: bool = True) -> Iterator:
    """Yield ``sequence`` (a ``funart.datasets.rgbd.RGBDSequence``) whose frame loads advance a
    progress bar, one step per frame: capture renders and map integrations show their pace."""
    import dataclasses

    with progress_bar(len(sequence), label, enabled) as advance:
        load = sequence.load_frame

        def load_counted(i: int):
            frame = load(i)
            advance(frame.name)
            return frame

        yield dataclasses.replace(sequence, load_frame=load_counted)
