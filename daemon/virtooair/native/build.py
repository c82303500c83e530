"""Compile ``native/csrc/*.c`` into one shared library (``python -m virtooair.native.build``).

Plain C11 and libm, no Python headers: any C compiler (Debian's ``gcc``, which ``make``
installs) builds it, and ctypes loads it, so the hot path adds no run-time Python
dependency.  The library's file name carries a hash of the sources and flags: a changed
source gives a new name, so a stale library is never loaded and a rebuild never replaces
a file a running stage has mapped.  Built into the package folder when it is writable,
else into ``$XDG_CACHE_HOME/virtooair`` (an installed, read-only package).

``-ffp-contract=off``: no fused multiply-add, so the C arithmetic rounds exactly as the
Python reference does (``core.scalar``) and the equivalence tests can be strict.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

SRC = Path(__file__).with_name("csrc")
FLAGS = ("-O2", "-std=c11", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra",
         "-Werror")
LIB_PREFIX = "libvirtooair_hot-"


class BuildError(RuntimeError):
    """No C compiler, or the sources do not compile (the message has the compiler output)."""


def sources() -> list[Path]:
    return sorted(SRC.glob("*.c"))


def digest() -> str:
    h = hashlib.sha256(" ".join(FLAGS).encode())
    for p in sorted(SRC.glob("*.[ch]")):
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _dirs() -> list[Path]:
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "virtooair"
    return [Path(__file__).with_name("_lib"), cache]


def library_path() -> Path | None:
    """The built library for the current sources, if there is one."""
    name = f"{LIB_PREFIX}{digest()}.so"
    return next((d / name for d in _dirs() if (d / name).is_file()), None)


def compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def build(force: bool = False) -> Path:
    """The library for the current sources, compiled now if missing (raises BuildError)."""
    have = library_path()
    if have is not None and not force:
        return have
    cc = compiler()
    if cc is None:
        raise BuildError("no C compiler (cc/gcc) found: install gcc (`make` does: apt-get install gcc)")
    name = f"{LIB_PREFIX}{digest()}.so"
    errors = []
    for d in _dirs():
        try:
            d.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=".build-", suffix=".so", dir=d)
            os.close(fd)
        except OSError as e:
            errors.append(f"{d}: {e}")
            continue
        try:
            cmd = [cc, *FLAGS, "-o", tmp, *map(str, sources()), "-lm"]
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
            if res.returncode != 0:
                raise BuildError(f"{' '.join(cmd)} failed:\n{res.stderr.strip()}")
            os.replace(tmp, d / name)        # atomic: concurrent builders never see half a file
            for old in d.glob(f"{LIB_PREFIX}*.so"):
                if old.name != name:
                    old.unlink(missing_ok=True)   # a running process keeps its mapping
            return d / name
        finally:
            Path(tmp).unlink(missing_ok=True)
    raise BuildError("cannot write the library: " + "; ".join(errors))


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    try:
        path = build(force="--force" in args)
    except BuildError as e:
        print(f"virtooair native: {e}", file=sys.stderr)
        return 1
    print(f"virtooair native: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
