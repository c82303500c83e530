"""Session files (format: proto/session_v1.md): the chunk format, record codecs, the
append-only writer and the tolerant reader.  Replay tooling is ``virtooair.replay``."""
from .format import NewerFormatError, SessionError
from .reader import Session, SessionReader, load
from .writer import RecordingError, SessionWriter

__all__ = ["NewerFormatError", "RecordingError", "Session", "SessionError", "SessionReader", "SessionWriter",
           "load"]
