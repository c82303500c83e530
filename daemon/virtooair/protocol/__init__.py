"""Wire protocol v1 (defined in proto/v1/README.md and proto/v1/schema.json)."""
from .v1 import (  # noqa: F401
    DEFAULT_USER,
    POSE_TOPIC,
    SCHEMA_VERSION,
    STATUS_TOPIC,
    Flag,
    JointSource,
    PoseFrame,
    ProtocolError,
    StatusFrame,
    decode_pose,
    decode_status,
    encode_pose,
    encode_status,
)
