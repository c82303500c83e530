"""Upper-body inverse kinematics: the learned model (paper §3.2), its input builder,
the ONNX runtime wrapper, and the analytic / iterative solvers (Limb, CCD, FABRIK)."""
