"""Replay tooling around session files: a supervisor that reports (``run``), the frame
collector on the published stream (``collect``) and the latency report (``latency_report``).
The file format itself is ``virtooair.session``."""
