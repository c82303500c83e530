"""Exit codes of every `virtooair` command and stage process, in one place.

The supervisor acts on a stage's code: CONFIG stops the daemon with CONFIG (restarting
cannot help), FINISHED stops it cleanly (a finite stage is done), anything else is a
crash and the stage is restarted.
"""
from __future__ import annotations

OK = 0
"""Success / clean stop."""
FAIL = 1
"""A runtime failure (no frames, a failed check, an unusable result)."""
CONFIG = 2
"""Bad configuration or usage; the message names the problem."""
BUDGET = 3
"""`virtooair replay --budget`: a latency or drop budget was exceeded."""
INCOMPLETE = 4
"""`virtooair record`: the recording ended early (disk full, a write error, the recorder
crashed); the file holds what was kept, and the command says how much."""
FINISHED = 10
"""A finite stage is done (end of a replay, recording duration reached)."""
INTERRUPTED = 130
"""Ctrl-C (SIGINT), as shells report it."""
