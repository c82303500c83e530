import pytest

from virtooair import config


def test_defaults_are_valid_and_loopback():
    c = config.load(None)
    assert c.publish.host == "127.0.0.1" and c.metrics.host == "127.0.0.1"
    assert c.source.kind == "synthetic" and c.source.rate_hz == 90.0


@pytest.mark.parametrize("data,key", [
    ({"nope": {}}, "nope"),
    ({"source": {"kind": "kinect"}}, "source.kind"),
    ({"source": {"rate_hz": True}}, "source.rate_hz"),
    ({"source": {"rate_hz": 0}}, "source.rate_hz"),
    ({"publish": {"port": "5556"}}, "publish.port"),
    ({"publish": {"host": "example.com"}}, "publish.host"),
    ({"metrics": {"host": "10.0.0.1"}}, "metrics.host"),
    ({"daemon": {"instance": "Bad_Name"}}, "daemon.instance"),
    ({"daemon": {"user": ""}}, "daemon.user"),
    ({"source": {"synthetic": {"sed": 1}}}, "source.synthetic.sed"),
    ({"source": 3}, "source"),
    ({"supervisor": {"restart_backoff_s": 2.0, "restart_backoff_max_s": 1.0}}, "restart_backoff_max_s"),
])
def test_invalid_values_name_the_key(data, key):
    with pytest.raises(config.ConfigError, match=key.replace(".", r"\.")):
        config.from_dict(data)


def test_remote_bind_needs_explicit_opt_in():
    with pytest.raises(config.ConfigError, match="publish.auth"):
        config.from_dict({"publish": {"host": "0.0.0.0", "allow_remote": True}})
    c = config.from_dict({"publish": {"host": "0.0.0.0", "allow_remote": True, "auth": "ip",
                                      "allow_ips": ["192.168.1.20"]}})
    assert c.publish.host == "0.0.0.0"


def test_overrides_and_toml_round_trip(tmp_path):
    k, v = config.parse_override("publish.send_hwm=4")
    assert (k, v) == ("publish.send_hwm", 4)
    assert config.parse_override("daemon.user=alice") == ("daemon.user", "alice")
    c = config.load(None, {"publish.send_hwm": 4, "source.rate_hz": 60})
    f = tmp_path / "c.toml"
    f.write_text(config.to_toml(c))
    assert config.load(f) == c
    with pytest.raises(config.ConfigError):
        config.parse_override("novalue")
