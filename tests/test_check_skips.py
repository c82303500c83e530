"""tests/check_skips.py, the judge of `make test`'s skips, on a real pytest -rs summary."""
import subprocess
import sys
from pathlib import Path

import check_skips as cs

SCRIPT = Path(__file__).with_name("check_skips.py")


def _pytest_log(tmp_path: Path, body: str) -> str:
    f = tmp_path / "test_sample.py"
    f.write_text("import pytest\n" + body)
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", str(f)],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120)
    return r.stdout


def test_reads_the_real_rs_summary_and_judges_each_skip(tmp_path):
    log = _pytest_log(tmp_path, '''
@pytest.mark.parametrize("i", range(3))
def test_cmu(i):
    pytest.skip("CMU data not at /nowhere")

def test_prom():
    pytest.skip("the prometheus server is not installed (Debian package 'prometheus')")

def test_mystery():
    pytest.skip("flaky today")

def test_runs():
    pass
''')
    skips = cs.parse(log)
    assert sorted((s.count, s.reason) for s in skips) == [
        (1, "flaky today"), (1, "the prometheus server is not installed (Debian package 'prometheus')"),
        (3, "CMU data not at /nowhere")]
    by = {s.reason[:5]: s for s in skips}
    assert cs.verdict(by["CMU d"], ci=True)[0] and cs.verdict(by["CMU d"], ci=False)[0]
    assert cs.verdict(by["the p"], ci=False)[0] and not cs.verdict(by["the p"], ci=True)[0]
    assert not cs.verdict(by["flaky"], ci=False)[0]                 # unexplained: never acceptable


def test_exit_status_follows_ci(tmp_path):
    log = tmp_path / "log"
    log.write_text("SKIPPED [2] tests/x.py:9: CMU data not at /x\n"
                   "SKIPPED [1] tests/y.py:3: needs the openssl CLI\n")
    run = lambda ci: subprocess.run([sys.executable, str(SCRIPT), str(log)], capture_output=True, text=True,
                                    env={"CI": ci, "PATH": "/usr/bin:/bin"}, timeout=60)
    ok, ci = run(""), run("true")
    assert ok.returncode == 0 and "3 skipped" in ok.stdout
    assert ci.returncode == 1 and "must not happen in CI" in ci.stdout and "openssl" in ci.stdout
    log.write_text("3 passed in 0.1s\n")
    assert run("true").returncode == 0                                # no skip at all
    log.write_text("\x1b[33mSKIPPED\x1b[0m [1] tests/y.py:3: needs the openssl CLI\n")     # a coloured summary
    assert run("true").returncode == 1
    assert subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "none")], capture_output=True,
                          timeout=60).returncode == 2
