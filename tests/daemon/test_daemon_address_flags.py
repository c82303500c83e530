"""One name for the daemon's address (issue 30): listen, view and relay take run's
--zmq-host / --zmq-port and the daemon's own --config, so the file the daemon runs with
tells the tools where it is; listen's old --host / --port still work, with a line."""
import pytest

from virtooair.cli import build_parser
from virtooair.commands import _config_args, relay

TOOLS = ("listen", "view", "relay")


def _resolve(*argv):
    args = build_parser().parse_args(list(argv))
    cfg, code = _config_args.resolve_daemon(args)
    assert cfg is not None, code
    return cfg.publish.host, cfg.publish.port


@pytest.fixture
def daemon_toml(tmp_path):
    """What a user runs the daemon with: a wildcard bind on a non-default port."""
    p = tmp_path / "daemon.toml"
    p.write_text('[publish]\nhost = "0.0.0.0"\nport = 6123\nallow_remote = true\nauth = "ip"\n'
                 'allow_ips = ["192.168.1.20"]\n')
    return p


@pytest.mark.parametrize("tool", TOOLS)
def test_every_tool_takes_runs_flags(tool):
    assert _resolve(tool) == ("127.0.0.1", 5556)                       # the daemon's default
    assert _resolve(tool, "--zmq-port", "6000") == ("127.0.0.1", 6000)
    # a connect address is not a bind: a remote daemon or a host name needs no allow_remote
    assert _resolve(tool, "--zmq-host", "192.168.1.7", "--zmq-port", "6000") == ("192.168.1.7", 6000)
    assert _resolve(tool, "--zmq-host", "tracker-pc.local") == ("tracker-pc.local", 5556)
    assert _resolve(tool, "--set", "publish.port=6001") == ("127.0.0.1", 6001)


@pytest.mark.parametrize("tool", TOOLS)
def test_the_daemons_config_says_where_it_is(tool, daemon_toml):
    assert _resolve(tool, "--config", str(daemon_toml)) == ("127.0.0.1", 6123)     # 0.0.0.0: on loopback
    assert _resolve(tool, "--config", str(daemon_toml), "--zmq-port", "6200") == ("127.0.0.1", 6200)


def test_the_same_file_starts_the_daemon(daemon_toml):
    """run reads it as it is (a bind on 0.0.0.0:6123); the tools connect to 127.0.0.1:6123."""
    args = build_parser().parse_args(["run", "--config", str(daemon_toml)])
    cfg, _ = _config_args.resolve(args)
    assert (cfg.publish.host, cfg.publish.port) == ("0.0.0.0", 6123)


def test_listens_old_spelling_works_with_a_deprecation_line(capsys):
    assert _resolve("listen", "--port", "6000") == ("127.0.0.1", 6000)
    assert "virtooair listen: --port is deprecated, use --zmq-port" in capsys.readouterr().err
    assert _resolve("listen", "--host", "10.0.0.2", "--port", "6001") == ("10.0.0.2", 6001)
    err = capsys.readouterr().err
    assert "--host is deprecated, use --zmq-host" in err and "--port is deprecated" in err
    assert _resolve("listen", "--zmq-port", "6002") == ("127.0.0.1", 6002)
    assert "deprecated" not in capsys.readouterr().err


@pytest.mark.parametrize("tool", TOOLS)
@pytest.mark.parametrize("bad", ["0", "70000", "x"])
def test_bad_ports_are_usage_errors(tool, bad, capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args([tool, "--zmq-port", bad])
    assert e.value.code == 2 and "--zmq-port" in capsys.readouterr().err


def test_a_bad_daemon_config_is_a_config_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[publish]\nport = 99999\n")
    args = build_parser().parse_args(["listen", "--config", str(bad)])
    assert _config_args.resolve_daemon(args) == (None, 2)


def test_relay_upstreams(daemon_toml):
    def ups(*argv):
        got, code = relay.upstreams(build_parser().parse_args(["relay", *argv]))
        assert code == 0
        return got
    assert ups() == ["tcp://127.0.0.1:5556"]                                   # no --upstream: the local daemon
    assert ups("--upstream", "tcp://10.0.0.3:5556") == ["tcp://10.0.0.3:5556"]  # only those named
    assert ups("--upstream", "tcp://10.0.0.3:5556", "--config", str(daemon_toml)) == \
        ["tcp://10.0.0.3:5556", "tcp://127.0.0.1:6123"]
    assert ups("--zmq-host", "::1", "--zmq-port", "6300") == ["tcp://[::1]:6300"]
    # the relay's own address keeps its flags (as view's page does)
    args = build_parser().parse_args(["relay", "--port", "5561", "--zmq-port", "6000"])
    assert (args.port, args.daemon_port) == (5561, 6000)
