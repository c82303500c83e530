"""Lower body from the camera: the vision (``vision``), the camera's pose in the universe
(``extrinsics``), landmarks → SMPL leg rotations (``solver``), what the legs stage writes
(``record``), and the synthetic landmark model used to test and evaluate it."""
