"""Lower body from camera landmarks: the solver (landmarks -> SMPL leg rotations) and
the synthetic landmark model used to test and evaluate it."""
