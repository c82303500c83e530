"""Files committed with the project that tests need.  A missing one is a broken checkout:
the test fails, saying so, and is never skipped (issue 31: no silent skips)."""
from __future__ import annotations

from pathlib import Path

import pytest

from virtooair.model_files import model_path


def model(name: str) -> Path:
    """The committed ``models/<name>`` where the daemon looks for it; fails the calling test
    when it is not there."""
    p = model_path(name)
    if not p.is_file():
        pytest.fail(f"{p} is committed with the project and missing here: a broken checkout "
                    "(or $VIRTOOAIR_MODELS points elsewhere)", pytrace=False)
    return p
