"""The daemon with the synthetic source wearing Vive trackers publishes tracker-driven joints."""
import harness
import numpy as np
import pytest
from virtooair.core import smpl
from virtooair.protocol import v1

pytestmark = pytest.mark.timeout(120)
J = smpl.J


def test_synthetic_trackers_drive_pelvis_and_feet(daemon):
    d = daemon("--set", "upper_body.enabled=false", "--set", "source.synthetic.ground_truth=false",
               "--set", 'source.synthetic.trackers=["hip", "left_foot", "right_foot"]')
    sub = harness.Subscriber(d.zmq_port)
    try:
        assert sub.wait_first(20), d.log()
        poses, _ = sub.frames(2.0)
    finally:
        sub.close()
    harness.assert_flowing(poses, 2.0)
    late = poses[len(poses) // 2:]                       # trackers blended in (0.3 s)
    driven = [f for f in late if f.src[0] == v1.JointSource.TRACKER
              and all(f.src[J[f"{s}_ankle"]] == v1.JointSource.TRACKER for s in ("left", "right"))]
    # a frame without them is one inside a simulated dropout (100 ms now and then)
    assert len(driven) >= 0.7 * len(late), (len(driven), len(late), d.log())
    roots = np.array([f.root for f in driven])
    assert np.all(np.abs(roots[:, 1] - smpl.PELVIS_HEIGHT) < 0.1)      # the pelvis where the body's is
