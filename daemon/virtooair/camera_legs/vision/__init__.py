"""Camera vision for the legs: BlazePose (ONNX) person detection and landmarks, background
masks, ROI tracking and frame-quality checks.  Each module has one responsibility;
``camera_legs.from_camera`` (run by the legs stage) composes them."""
