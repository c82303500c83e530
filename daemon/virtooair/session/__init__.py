"""Session files: record a live pipeline to one file, replay it through the same stages
(format: proto/session_v1.md)."""
from .format import NewerFormatError, SessionError
from .reader import Session, SessionReader, load
from .writer import RecordingError, SessionWriter

__all__ = ["NewerFormatError", "RecordingError", "Session", "SessionError", "SessionReader", "SessionWriter",
           "load"]
