import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED_CMU = Path(os.environ.get("VIRTOOAIR_CMU", ROOT.parent / "shared" / "data" / "cmu"))
