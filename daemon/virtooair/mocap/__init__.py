"""Mocap loading: CMU ASF/AMC and cgspeed BVH flavours → SMPL local rotations.

Modules: ``source`` (the common parsed-skeleton type), ``asfamc`` and ``bvh`` (parsers +
forward kinematics), ``profiles`` (bone-name mapping per skeleton flavour),
``retarget`` (source → SMPL at the default size), ``loader`` (folders, frame rates,
skips).
"""
