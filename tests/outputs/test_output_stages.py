"""Output stages in a running daemon: all three (VMC, VRChat OSC, VMT) send decodable frames; a receiver that goes
away is counted (send errors), never fatal; an output stage SIGKILLed is restarted by
the supervisor while the ZeroMQ stream goes on without a seq gap; on stop VMT's trackers
are disabled."""
import os
import signal
import time
import urllib.request

import decode
import harness
import numpy as np
import pytest
from prometheus_client.parser import text_string_to_metric_families

pytestmark = pytest.mark.timeout(180)


def _metrics(port: int) -> dict[tuple[str, str], float]:
    text = urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=5).read().decode()
    out = {}
    for fam in text_string_to_metric_families(text):
        for s in fam.samples:
            if "stage" in s.labels:
                out[(s.name, s.labels["stage"])] = s.value
    return out


def _wait(pred, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.05)
    return False


def test_outputs_send_survive_a_gone_receiver_and_restart_without_touching_the_stream(daemon):
    vmc, vrc, vmt = decode.Receiver(), decode.Receiver(), decode.Receiver()
    d = daemon("--set", "outputs.vmt.enabled=true", "--set", f"outputs.vmt.port={vmt.port}",
               "--set", "outputs.vmc.enabled=true", "--set", f"outputs.vmc.port={vmc.port}",
               "--set", "outputs.vrchat_osc.enabled=true", "--set", f"outputs.vrchat_osc.port={vrc.port}",
               "--set", "outputs.vrchat_osc.send_unreliable=true", "--set", "outputs.vmc.rate_hz=30")
    sub = harness.Subscriber(d.zmq_port)
    try:
        assert sub.wait_first(30), d.log()
        assert _wait(lambda: min(len(r.addresses()) for r in (vmc, vrc, vmt)) > 100, 20), d.log()
        # what a receiver decodes: VMC bundles of OK, T, root and 22 bones; VRChat's 9 trackers
        got = vmc.take()
        assert {a for a, _ in got} == {"/VMC/Ext/OK", "/VMC/Ext/T", "/VMC/Ext/Root/Pos", "/VMC/Ext/Bone/Pos"}
        hips = [args for a, args in got if a == "/VMC/Ext/Bone/Pos" and args[0] == "Hips"]
        q = np.array(hips[-1][4:])
        assert abs(np.linalg.norm(q) - 1) < 1e-4 and 0.5 < hips[-1][2] < 1.3
        addrs = {a for a, _ in vrc.take()}
        trackers = [*range(1, 9), "head"]
        assert addrs == {f"/tracking/trackers/{n}/{k}" for n in trackers for k in ("position", "rotation")}

        tracked = vmt.take()
        assert {a for a, _ in tracked} == {"/VMT/Room/Driver"} and {args[0] for _, args in tracked} == set(range(8))

        pids = harness.stage_pids(sub)
        assert {"output_vmc", "output_vrchat_osc", "output_vmt"} <= set(pids)
        sub.frames(0.3)
        t0 = time.monotonic()
        vrc.close()  # the VRChat receiver goes away: ICMP port unreachable from now on
        os.kill(pids["output_vmc"], signal.SIGKILL)
        vmc.take()
        assert _wait(lambda: len(vmc.addresses()) > 20, 15), f"the VMC output never came back\n{d.log()}"
        poses, _ = sub.frames(max(0.5, 3.0 - (time.monotonic() - t0)))
        seen = harness.stage_pids(sub)
        assert seen["output_vmc"] != pids["output_vmc"]
        assert seen["output_vrchat_osc"] == pids["output_vrchat_osc"]  # refused sends are no crash
        harness.assert_flowing(poses, 0.5)

        m = _metrics(d.metrics_port)
        assert m[("virtooair_output_send_errors_total", "output_vrchat_osc")] > 0
        assert m[("virtooair_output_messages_sent_total", "output_vmc")] > 0
        assert m[("virtooair_stage_restarts_total", "output_vmc")] >= 1
        assert m[("virtooair_stage_restarts_total", "fusion")] == 0
        assert 0 <= m[("virtooair_output_last_send_age_seconds", "output_vmc")] < 10
        assert m[("virtooair_stage_errors_total", "fusion")] == 0
        vmt.take()
        d.stop()
        assert d.proc.returncode == 0 and d.segments() == [], d.log()
        last = {}

        def disabled() -> bool:      # the receiver thread may still be decoding what was sent before the exit
            for _, args in vmt.take():
                last[args[0]] = args[1]
            return last == dict.fromkeys(range(8), 0)
        assert _wait(disabled, 10), last  # every tracker's last message disables it
    finally:
        sub.close()
        vmc.close()
        vmt.close()
