"""The learned lower body: features from the devices and the delayed camera legs, the
ONNX model that maps them to the pelvis and the SMPL leg rotations (live side)."""
