"""The compiled hot path's library: it builds, loads, and computes as core.scalar does."""
from __future__ import annotations

import ctypes

import numpy as np
import pytest

from virtooair import native
from virtooair.core import scalar as S
from virtooair.native import build


def test_library_builds_and_has_our_abi():
    lib = native.load("on")
    assert lib is not None
    assert lib.vt_abi_version() == native.ABI_VERSION
    assert build.library_path() is not None and build.digest() in build.library_path().name


def test_shared_header_rounds_exactly_as_the_python_reference():
    lib = native.load("on")
    rng = np.random.default_rng(0)
    fn = lib.vt_selftest_rotate_mul
    fn.argtypes = [ctypes.c_void_p] * 5
    fn.restype = None
    out_v, out_q = np.zeros(3), np.zeros(4)
    for _ in range(2000):
        q, b = rng.normal(size=4), rng.normal(size=4)
        q, b = q / np.linalg.norm(q), b / np.linalg.norm(b)
        v = rng.normal(size=3)
        args = [np.ascontiguousarray(a) for a in (q, v, b)]
        fn(*(native.address(a) for a in args), native.address(out_v), native.address(out_q))
        assert tuple(out_v.tolist()) == S.rotate(S.quat(q), S.vec(v))       # bit for bit: no FMA
        assert tuple(out_q.tolist()) == S.mul(S.quat(q), S.quat(b))


def test_off_means_python_and_bad_modes_are_refused():
    assert native.load("off") is None
    with pytest.raises(ValueError, match="hot_path.compiled"):
        native.load("fast")


def test_a_broken_compiler_is_a_clear_build_error(monkeypatch):
    monkeypatch.setenv("CC", "/bin/false")
    with pytest.raises(build.BuildError, match="failed"):
        build.build(force=True)
    assert not list(build.SRC.parent.joinpath("_lib").glob(".build-*"))   # no temporary left behind


def test_non_contiguous_buffers_are_refused():
    with pytest.raises(ValueError, match="C-contiguous"):
        native.address(np.zeros((4, 4))[:, 1])


def _unbuildable(monkeypatch):
    def fail(force: bool = False):
        raise build.BuildError("no C compiler (cc/gcc) found")
    monkeypatch.setattr(build, "build", fail)
    monkeypatch.setattr(native, "_lib", None)
    monkeypatch.setattr(native, "_why", None)


def test_doctor_reports_the_library(monkeypatch):
    from virtooair import config, diagnostics
    ok = diagnostics.check_native(config.from_dict({}))
    assert ok[0].status == diagnostics.OK and "libvirtooair_hot-" in ok[0].message
    _unbuildable(monkeypatch)
    warn = diagnostics.check_native(config.from_dict({}))
    assert warn[0].status == diagnostics.WARN and "apt-get install gcc" in warn[0].fix
    assert diagnostics.check_native(config.from_dict({"hot_path": {"compiled": "on"}}))[0].status == diagnostics.FAIL


def test_topology_decides_compiled_once(monkeypatch):
    from virtooair import config, pipeline
    assert pipeline.resolve(config.from_dict({})).parts.compiled
    assert not pipeline.resolve(config.from_dict({"hot_path": {"compiled": "off"}})).parts.compiled
    _unbuildable(monkeypatch)
    assert not pipeline.resolve(config.from_dict({})).parts.compiled          # auto: the Python reference
    with pytest.raises(native.NativeUnavailable, match="no C compiler"):
        pipeline.resolve(config.from_dict({"hot_path": {"compiled": "on"}}))


def test_daemon_refuses_compiled_on_without_the_library(monkeypatch, tmp_path):
    from virtooair import config, exit_codes
    from virtooair.supervisor import Supervisor
    _unbuildable(monkeypatch)
    cfg = config.from_dict({"hot_path": {"compiled": "on"}, "daemon": {"instance": "nativetest"}})
    assert Supervisor(cfg).run() == exit_codes.CONFIG
