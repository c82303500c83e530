"""Inverse-kinematics solvers on the SMPL arm chains: the live scalar CCD (``ccd``), the chain
description it works on (``chain``), small geometry helpers; the paper's comparison baselines
(Limb, FABRIK, a reference numpy CCD) are in ``baselines``, used by `virtooair eval ik` only."""
