"""The compiled library is loadable by users other than the one who built it (issue 30:
the image builds it as root and runs as uid 10001), and a library this process cannot
read is said so, with the mode, the owner and what to do."""
from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from conftest import ROOT
from virtooair import native
from virtooair.native import build

pytestmark = pytest.mark.timeout(120)
SETPRIV = shutil.which("setpriv")
NOBODY = ["--reuid=nobody", "--regid=nogroup", "--clear-groups"]


def _as_nobody(*argv: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    assert SETPRIV is not None
    return subprocess.run([SETPRIV, *NOBODY, *argv], capture_output=True, text=True, timeout=90,
                          env=env if env is not None else {"PATH": os.environ.get("PATH", "/usr/bin:/bin")})


def _nobody_python() -> str:
    """A Python the unprivileged user can execute (a pyenv under /root is not one)."""
    for exe in (sys.executable, "/usr/bin/python3"):
        if Path(exe).exists() and _as_nobody(exe, "-I", "-c", "pass").returncode == 0:
            return exe
    pytest.skip("no Python interpreter that user nobody may execute")


needs_root = pytest.mark.skipif(
    os.geteuid() != 0 or SETPRIV is None,
    reason="loading the library as another user needs root (to switch to nobody) and setpriv (util-linux)")


@pytest.fixture
def shared_dir():
    """A directory every user can enter (pytest's tmp_path is 0700, root's)."""
    d = Path(tempfile.mkdtemp(prefix="virtooair-perm-"))
    d.chmod(0o755)
    yield d
    shutil.rmtree(d, ignore_errors=True)


def test_the_built_library_is_readable_by_every_user(monkeypatch, tmp_path):
    monkeypatch.setattr(build, "_dirs", lambda: [tmp_path / "lib"])
    path = build.build(force=True)
    assert path.parent == tmp_path / "lib"
    assert stat.S_IMODE(path.stat().st_mode) == build.LIB_MODE == 0o755
    assert not list((tmp_path / "lib").glob(".build-*"))


@needs_root
def test_an_unprivileged_user_loads_a_copy(shared_dir):
    exe = _nobody_python()
    lib = shared_dir / "lib.so"
    shutil.copy(build.build(), lib)        # copy keeps the mode the build gave it
    load = ["-I", "-c", "import ctypes, sys; print(ctypes.CDLL(sys.argv[1]).vt_abi_version())", str(lib)]
    r = _as_nobody(exe, *load)
    assert r.returncode == 0 and r.stdout.strip() == str(native.ABI_VERSION), r.stderr
    # the control: what mkstemp + the linker used to leave (rwx--x--x) is refused to nobody
    lib.chmod(0o711)
    r = _as_nobody(exe, *load)
    assert r.returncode != 0 and "Permission denied" in r.stderr


@needs_root
def test_an_unreadable_library_is_named_and_replaced(shared_dir):
    """As nobody: the package's copy (root's, 0711) is skipped with a line saying why; with
    a compiler a readable one is built in the cache, without one the reason is kept."""
    exe = _nobody_python()
    pkg, cache = shared_dir / "pkg", shared_dir / "cache"
    pkg.mkdir(mode=0o755)
    cache.mkdir()
    shutil.chown(cache, "nobody", "nogroup")
    bad = pkg / build.library_path().name
    shutil.copy(build.build(), bad)
    bad.chmod(0o711)
    probe = ("import sys; from pathlib import Path; from virtooair.native import build; import virtooair.native as n; "
             "build._dirs = lambda: [Path(sys.argv[1]), Path(sys.argv[2])]; "
             "lib = n.load('auto'); print('LOADED' if lib else 'REASON ' + str(n.unavailable_reason()))")
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "PYTHONPATH": str(ROOT / "daemon"),
           "PYTHONDONTWRITEBYTECODE": "1", "CC": "/bin/false"}
    r = _as_nobody(exe, "-c", probe, str(pkg), str(cache), env=env)
    assert r.returncode == 0, r.stderr
    assert "REASON" in r.stdout and f"{bad} is not readable by this process (uid 65534" in r.stdout, r.stdout
    assert "mode -rwx--x--x, owner uid 0" in r.stdout and "chmod 0755" in r.stdout
    cc = build.compiler()
    if cc is None or not os.access(cc, os.X_OK):
        return
    env["CC"] = shutil.which(cc) or cc
    r = _as_nobody(exe, "-c", probe, str(pkg), str(cache), env=env)
    assert r.returncode == 0 and "LOADED" in r.stdout, r.stdout + r.stderr
    built = cache / bad.name
    assert built.is_file() and built.stat().st_uid == 65534
    assert "built a readable library" in r.stderr and "skipped an unreadable one" in r.stderr


def test_load_errors_say_why(monkeypatch, tmp_path):
    lib = tmp_path / "x.so"
    lib.write_bytes(b"")
    monkeypatch.setattr(build, "_readable", lambda p: False)
    why = build.describe_load_error(lib, OSError(f"{lib}: cannot open shared object file: Permission denied"))
    assert f"{lib} is not readable by this process (uid {os.getuid()}" in why and "--force" in why
    monkeypatch.setattr(build, "_readable", lambda p: True)
    why = build.describe_load_error(lib, OSError(f"{lib}: failed to map segment from shared object"))
    assert "noexec" in why and str(lib) in why
