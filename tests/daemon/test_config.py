import re
import subprocess
import sys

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


def _declared(cls=config.Config, prefix=""):
    """(key, Literal args or Range) of every field that declares limits."""
    import dataclasses
    from typing import Annotated, Literal, get_args, get_origin, get_type_hints
    hints = get_type_hints(cls, include_extras=True)
    for f in dataclasses.fields(cls):
        typ = hints[f.name]
        if dataclasses.is_dataclass(typ):
            yield from _declared(typ, prefix + f.name + ".")
        elif get_origin(typ) is Literal:
            yield prefix + f.name, get_args(typ)
        elif get_origin(typ) is Annotated:
            limit = next(a for a in get_args(typ)[1:] if isinstance(a, (config.Range, config.OneOf)))
            yield prefix + f.name, limit.choices() if isinstance(limit, config.OneOf) else limit


def _nested(key, val):
    d = val
    for part in reversed(key.split(".")):
        d = {part: d}
    return d


DECLARED = list(_declared())


def test_limits_are_declared_on_the_fields():
    keys = dict(DECLARED)
    assert keys["source.kind"] == ("synthetic", "openvr", "replay")
    assert keys["record.fsync"] == ("chunk", "interval", "never")
    assert keys["legs.background"] == ("adaptive", "recorded", "startup", "none")
    assert keys["publish.port"] == config.Range(1, 65535)
    assert not hasattr(config, "_RANGES") and not hasattr(config, "_CHOICES")


@pytest.mark.parametrize("key,limit", DECLARED, ids=[k for k, _ in DECLARED])
def test_every_declared_limit_is_enforced(key, limit):
    if isinstance(limit, config.Range):
        integral = isinstance(_default(key), int)
        bad = [limit.hi + 1, limit.lo - 1]
        bad = [int(b) for b in bad] if integral else bad
    else:
        bad = ["not-a-choice"]
    for val in bad:
        with pytest.raises(config.ConfigError, match=re.escape(key) + ": "):
            config.from_dict(_nested(key, val))
    if key in NEEDS_OTHER_KEYS:
        return
    for ok in ((limit.lo, limit.hi) if isinstance(limit, config.Range) else limit):
        ok = int(ok) if isinstance(_default(key), int) else ok
        assert _get(config.from_dict(_nested(key, ok)), key) == ok


# Their edge values (or some choices) are valid only with other keys set: a replay file,
# a recorded background, auth files, a backoff ordering.
NEEDS_OTHER_KEYS = {"source.kind", "camera.source", "legs.background", "publish.auth",
                    "supervisor.restart_backoff_s", "supervisor.restart_backoff_max_s"}


def _get(obj, key):
    for part in key.split("."):
        obj = getattr(obj, part)
    return obj


def _default(key):
    return _get(config.Config(), key)


@pytest.mark.parametrize("old,new", [
    ("camera.model_dir", "legs.model_dir"), ("camera.threads", "legs.threads"),
    ("camera.background", "legs.background"), ("camera.startup_background_s", "legs.startup_background_s"),
    ("camera.background_file", "legs.background_file"), ("upper_body.hold_decay_s", "fusion.hold_decay_s"),
])
def test_moved_keys_name_their_new_place(old, new):
    with pytest.raises(config.ConfigError, match=re.escape(f"{old} moved to {new}")):
        config.load(None, {old: _default(new)})


def test_legs_section_keeps_the_old_defaults():
    c = config.Config()
    assert (c.legs.model_dir, c.legs.threads, c.legs.background, c.legs.startup_background_s,
            c.legs.background_file) == ("", 1, "adaptive", 2.0, "")
    assert c.legs.nice == c.camera.nice == 10
    assert c.fusion.hold_decay_s == 0.5
    assert not hasattr(c.upper_body, "hold_decay_s")


def test_print_config_loads_back(tmp_path):
    r = subprocess.run([sys.executable, "-m", "virtooair", "run", "--print-config", "--set", "legs.threads=2",
                        "--set", "camera.nice=5"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    f = tmp_path / "printed.toml"
    f.write_text(r.stdout)
    c = config.load(f)
    assert c.legs.threads == 2 and c.camera.nice == 5 and c.legs.nice == 10
    assert config.to_toml(c) == r.stdout


# ---- metrics bind -------------------------------------------------------------------
def _files(tmp_path):
    from virtooair.metrics import hash_password
    cert, key, auth = tmp_path / "c.pem", tmp_path / "k.pem", tmp_path / "auth"
    cert.write_text("placeholder: validation checks that the file exists, serving loads it")
    key.write_text("placeholder")
    auth.write_text("prom:" + hash_password("s3cret", iterations=1000) + "\n")
    return str(cert), str(key), str(auth)


def test_remote_metrics_need_their_own_opt_in():
    # publish.allow_remote does not open /metrics as well
    with pytest.raises(config.ConfigError, match=r"metrics\.allow_remote"):
        config.from_dict({"metrics": {"host": "0.0.0.0"}, "publish": {"allow_remote": True}})


def test_remote_metrics_need_tls_and_client_auth(tmp_path):
    cert, key, auth = _files(tmp_path)
    m = {"host": "0.0.0.0", "allow_remote": True}
    with pytest.raises(config.ConfigError, match=r"metrics\.tls_cert_file"):
        config.from_dict({"metrics": {**m, "basic_auth_file": auth}})
    with pytest.raises(config.ConfigError, match=r"metrics\.basic_auth_file"):
        config.from_dict({"metrics": {**m, "tls_cert_file": cert, "tls_key_file": key}})
    with pytest.raises(config.ConfigError, match=r"metrics\.tls_key_file"):
        config.from_dict({"metrics": {**m, "tls_cert_file": cert, "basic_auth_file": auth}})
    with pytest.raises(config.ConfigError, match=r"metrics\.tls_client_ca_file: .* is not a file"):
        config.from_dict({"metrics": {**m, "tls_cert_file": cert, "tls_key_file": key,
                                      "tls_client_ca_file": str(tmp_path / "missing.pem")}})
    c = config.from_dict({"metrics": {**m, "tls_cert_file": cert, "tls_key_file": key, "basic_auth_file": auth}})
    assert c.metrics.host == "0.0.0.0" and not c.publish.allow_remote
    c = config.from_dict({"metrics": {**m, "tls_cert_file": cert, "tls_key_file": key, "tls_client_ca_file": cert}})
    assert c.metrics.tls_client_ca_file == cert


@pytest.mark.parametrize("content", ["", "prom", "prom:plain-password", "prom:pbkdf2_sha256$0$00$" + "0" * 64,
                                     "prom:pbkdf2_sha256$1000$zz$" + "0" * 64, "prom:pbkdf2_sha256$1000$00$00",
                                     "a:pbkdf2_sha256$1000$00$" + "0" * 64 + "\nb:x"])
def test_malformed_basic_auth_file_names_the_key(tmp_path, content):
    f = tmp_path / "auth"
    f.write_text(content)
    with pytest.raises(config.ConfigError, match=r"metrics\.basic_auth_file: "):
        config.from_dict({"metrics": {"basic_auth_file": str(f)}})


def test_cli_refuses_remote_metrics_with_exit_2():
    r = subprocess.run([sys.executable, "-m", "virtooair", "run", "--set", "metrics.host=0.0.0.0",
                        "--set", "publish.allow_remote=true"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "metrics.allow_remote" in r.stderr
    r = subprocess.run([sys.executable, "-m", "virtooair", "run", "--set", "metrics.host=0.0.0.0",
                        "--set", "metrics.allow_remote=true"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "metrics.tls_cert_file" in r.stderr
