"""Compile ``native/csrc/*.c`` into one shared library (``python -m virtooair.native.build``).

Plain C11 and libm, no Python headers: any C compiler (Debian's ``gcc``, which ``make``
installs) builds it, and ctypes loads it, so the hot path adds no run-time Python
dependency.  The library's file name carries a hash of the sources and flags: a changed
source gives a new name, so a stale library is never loaded and a rebuild never replaces
a file a running stage has mapped.  Built into the package folder when it is writable,
else into ``$XDG_CACHE_HOME/virtooair`` (an installed, read-only package).

``-ffp-contract=off``: no fused multiply-add, so the C arithmetic rounds exactly as the
Python reference does (``core.scalar``) and the equivalence tests can be strict.

The library is made readable by every user (mode 0755, set before the atomic rename):
``mkstemp`` creates it 0600, and the user who builds it (root in an image's build stage,
a packager) is often not the one who runs the daemon (the image's uid 10001).  A library
this process cannot read is skipped with a warning saying why (mode, owner, our uid),
and a fresh one is built where we can write.
"""
from __future__ import annotations

import hashlib
import logging
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

SRC = Path(__file__).with_name("csrc")
FLAGS = ("-O2", "-std=c11", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra",
         "-Werror")
LIB_PREFIX = "libvirtooair_hot-"
LIB_MODE = 0o755
"""rwxr-xr-x: whoever builds it, every user can load it."""
log = logging.getLogger("virtooair.native")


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


def _readable(p: Path) -> bool:
    return os.access(p, os.R_OK)


def describe_unreadable(p: Path) -> str:
    """Why this process cannot read the library at ``p``, and what to do."""
    try:
        st = p.stat()
        who = f"mode {stat.filemode(st.st_mode)}, owner uid {st.st_uid} gid {st.st_gid}"
    except OSError as e:
        who = f"stat failed: {e.strerror or e}"
    return (f"{p} is not readable by this process (uid {os.getuid()}, gid {os.getgid()}; {who}): rebuild it "
            "with `python -m virtooair.native.build --force` (it is made readable by every user) or "
            f"`chmod 0755 {p}`")


def describe_load_error(p: Path, e: OSError) -> str:
    """A clear line for a library that exists but does not load (``ctypes.CDLL`` failed)."""
    if not _readable(p):
        return describe_unreadable(p)
    text = str(e)
    if "ermission denied" in text or "failed to map segment" in text:
        return (f"cannot map {p} ({text}): its mode allows reading, so a mount without exec (noexec) or a "
                "security module (SELinux, AppArmor) refuses it; build it on an exec-able path "
                "(XDG_CACHE_HOME) or allow it")
    return text if str(p) in text else f"cannot load {p}: {text}"


def library_path() -> Path | None:
    """The built library for the current sources that this process can read, if any."""
    name = f"{LIB_PREFIX}{digest()}.so"
    return next((d / name for d in _dirs() if (d / name).is_file() and _readable(d / name)), None)


def unreadable_libraries() -> list[Path]:
    """Libraries for the current sources that exist but this process cannot read."""
    name = f"{LIB_PREFIX}{digest()}.so"
    return [d / name for d in _dirs() if (d / name).is_file() and not _readable(d / name)]


def compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def _share(p: Path) -> None:
    """Make a library built before the mode was set (0711 from mkstemp) readable by all,
    when it is ours to change."""
    try:
        st = p.stat()
        if st.st_uid == os.geteuid() and stat.S_IMODE(st.st_mode) != LIB_MODE:
            os.chmod(p, LIB_MODE)
    except OSError:
        pass


def build(force: bool = False) -> Path:
    """The library for the current sources, compiled now if missing (raises BuildError)."""
    have = library_path()
    if have is not None and not force:
        _share(have)
        return have
    skipped = "" if have is not None else "".join(f"; {describe_unreadable(p)}" for p in unreadable_libraries())
    cc = compiler()
    if cc is None:
        raise BuildError("no C compiler (cc/gcc) found: install gcc (`make` does: apt-get install gcc)" + skipped)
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
                raise BuildError(f"{' '.join(cmd)} failed:\n{res.stderr.strip()}{skipped}")
            os.chmod(tmp, LIB_MODE)          # mkstemp made it 0600 (+x from the linker): others could not load it
            os.replace(tmp, d / name)        # atomic: concurrent builders never see half a file
            for old in d.glob(f"{LIB_PREFIX}*.so"):
                if old.name != name:
                    old.unlink(missing_ok=True)   # a running process keeps its mapping
            if skipped:
                log.warning("built a readable library at %s (skipped an unreadable one%s)", d / name, skipped)
            return d / name
        finally:
            Path(tmp).unlink(missing_ok=True)
    raise BuildError("cannot write the library: " + "; ".join(errors) + skipped)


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
