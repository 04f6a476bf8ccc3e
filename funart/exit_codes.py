"""The exit codes of ``funart`` (documented in the README): what a script can tell from them.

A command that checks something says in its exit code whether the pipeline ran and, when it
did, whether the result is verified: ``funart run`` and ``funart check`` return ``VERDICT_EXIT``
of their verdict (``funart.pipeline.report.verdict``).
"""

from __future__ import annotations

OK = 0
"""ran; every joint it checked is verified (or the command checks nothing)"""
NO = 1
"""ran; the answer asked for is no: ``plan`` found a motion blocked, ``check --fail-below`` a joint below it"""
ERROR = 2
"""nothing or a failed result was produced: bad input, option or output path (one line on
stderr), or a run that stopped at a stage with an error"""
FLAGGED = 3
"""ran; at least one joint was flagged by the simulation checks: the twin is not verified"""
EMPTY = 4
"""ran; the result is empty: no objects, or no movable part (the report says the likely cause)"""
NOT_CHECKED = 5
"""ran; some joints were not checked (``--no-sim``, or nothing could be swept) and none flagged"""
INTERRUPTED = 130
"""stopped by Ctrl-C (SIGINT)"""

VERDICT_EXIT = {"verified": OK, "failed": ERROR, "flagged": FLAGGED, "empty": EMPTY, "not checked": NOT_CHECKED}
