"""Camera vision: BlazePose (ONNX) person detection and landmarks, background masks,
ROI tracking and frame-quality checks.  Each module has one responsibility; the
camera stage composes them."""
