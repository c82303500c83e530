"""Session.bind: the IOBinding run the compiled hot path uses equals the plain run."""
import numpy as np
import pytest

import committed

from virtooair.learned_legs import features as LF
from virtooair.learned_legs.model import LowerBodyModel, LowerBodyModelError
from virtooair.upper_body.onnx_model import IKModel


@pytest.mark.parametrize("kind", ["ik", "lower"])
def test_bound_run_reads_and_writes_the_callers_buffers(kind):
    path = committed.model("ik_upper.onnx" if kind == "ik" else "lower_body.onnx")
    m = IKModel(path, warmup=1) if kind == "ik" else LowerBodyModel(path, warmup=1)
    n_in = m.n_inputs if kind == "ik" else LF.N_INPUTS
    x = np.zeros(n_in, np.float32)
    y = np.zeros(32 if kind == "ik" else LF.N_OUTPUTS, np.float32)
    stateful = kind == "lower" and m.stateful
    if stateful:                  # a recurrent lower body: the state goes in and comes out through buffers too
        h, h_out = m.initial_state(), m.initial_state()
        with pytest.raises(LowerBodyModelError, match="stateful"):
            m.bound(x, y)
        run = m.bound(x, y, h, h_out)
    else:
        run = m.bound(x, y)
    rng = np.random.default_rng(0)
    for _ in range(50):
        x[:] = rng.normal(scale=0.3, size=n_in)        # refilled in place, never rebound
        if stateful:
            want, want_h = m.step(x.reshape(1, -1), h.copy())
            run()
            assert np.array_equal(y, want[0]) and np.array_equal(h_out, want_h)
            h[:] = h_out                                # fed back as the compiled fusion does
        else:
            run()
            assert np.array_equal(y, m.run(x.reshape(1, -1))[0])


def test_bind_refuses_buffers_it_cannot_share():
    path = committed.model("ik_upper.onnx")
    m = IKModel(path, warmup=1)
    with pytest.raises(ValueError, match="float32"):
        m.bound(np.zeros(m.n_inputs), np.zeros(32, np.float32))
    with pytest.raises(ValueError, match=f"holds 10 values; the model wants {m.n_inputs}"):
        m.bound(np.zeros(10, np.float32), np.zeros(32, np.float32))      # a 10-input buffer for the hands network
    with pytest.raises(ValueError, match="contiguous"):
        m.bound(np.zeros(2 * m.n_inputs, np.float32)[::2], np.zeros(32, np.float32))
