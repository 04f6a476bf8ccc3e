"""The one progress-bar helper of FunArt: a rich bar on a terminal, silent otherwise (CI, pipes).

Every long step reports through ``progress_bar``: capture and integration per frame
(``sequence_progress``), CoACD per body, sweeps per joint, prediction per object, training per
optimiser step. Library functions take ``progress: bool`` and the commands pass
``not args.quiet``; off a terminal the bar is never drawn.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator

Tick = Callable[[str], None]
"""``advance(description)``: one step done, ``description`` says which (an object, a frame, an epoch)."""


def stream():
    """Where progress is drawn: stderr (tests put a terminal there)."""
    return sys.stderr


def on_terminal() -> bool:
    """Whether progress can be drawn: stderr is a terminal."""
    return stream().isatty()


def _no_tick(_desc: str) -> None:
    return None


@contextlib.contextmanager
def progress_bar(total: int, label: str, enabled: bool = True, completed: int = 0) -> Iterator[Tick]:
    """Yield ``advance(description)``; draws a bar only when ``enabled`` and stderr is a TTY.

    completed: steps already done before this call (a resumed training run starts its bar there).
    """
    if not enabled or total <= completed or not on_terminal():
        yield _no_tick
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    terminal = stream()
    with Progress(
        TextColumn(f"[bold]{label}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn(), TextColumn("{task.description}"),
        console=Console(file=terminal), transient=False,
    ) as bar, _logs_above_the_bar(terminal):
        task = bar.add_task("", total=total, completed=completed)

        def advance(desc: str) -> None:
            bar.update(task, advance=1, description=desc)

        yield advance


@contextlib.contextmanager
def _logs_above_the_bar(terminal) -> Iterator[None]:
    """Log handlers writing to the bar's terminal write through rich's stderr proxy while the bar
    is drawn (rich redirects sys.stderr), so a log line prints above the bar, not into it."""
    import logging

    moved = [h for h in logging.getLogger().handlers
             if isinstance(h, logging.StreamHandler) and not isinstance(h, logging.FileHandler) and h.stream is terminal and sys.stderr is not terminal]
    for h in moved:
        h.setStream(sys.stderr)
    try:
        yield
    finally:
        for h in moved:
            h.setStream(terminal)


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
