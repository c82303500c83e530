"""The one typed configuration of the daemon.

Loaded from a TOML file (every key optional; defaults below are the documented
defaults, `virtooair run --print-config` shows them), then CLI overrides.  Validation
is strict: an unknown key, a wrong type or a value out of range raises ``ConfigError``
naming the key, which the CLI turns into exit code 2.

Each field declares its own limits in its type, so a field and its bounds cannot drift
apart: a choice is a ``Literal[...]`` (or ``OneOf`` for choices another module owns)
and a range is ``Annotated[int | float, Range(lo, hi)]``.  ``Annotated`` (rather than
``field(metadata=...)``) keeps the bound beside the type on the same line and is
invisible to type checkers, which see a plain number.
``validate`` reads both generically; only checks that involve several keys or the
filesystem (remote binds, auth files, paths) are written out below.  A key that moved
to another section is listed in ``_MOVED`` and names its new place.
"""
from __future__ import annotations

import dataclasses
import ipaddress
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, get_args, get_origin, get_type_hints

from .fusion import one_euro


class ConfigError(ValueError):
    """Bad configuration; the message names the key."""


@dataclass(frozen=True)
class Range:
    """Inclusive bounds of a numeric field, declared in its ``Annotated`` type."""
    lo: float
    hi: float


@dataclass(frozen=True)
class OneOf:
    """Choices of a string field that another module owns (``Annotated[str, OneOf(f)]``,
    ``f()`` returns them): the source kinds are the source registry's, so adding a source
    needs no edit here."""
    choices: Callable[[], tuple[str, ...]]


def _source_kinds() -> tuple[str, ...]:
    from .sources import registry  # import-light: names only, no driver
    return registry.kinds()


@dataclass
class DaemonConfig:
    instance: str = "default"
    """Names the shared-memory segments; two daemons need different instances."""
    user: str = "local"
    """User id put in every published frame."""


@dataclass
class SyntheticConfig:
    seed: int = 0
    """Seed of the procedural motion (walk in place, turn, reach, wave)."""
    ground_truth: bool = True
    """Carry the body's ground truth with each sample.  false: devices only, as a real
    Vive gives them — the fusion stage then does all it does on real hardware (legs
    fallback or camera, spine, grounding); the latency benchmarks use that."""
    trackers: list[str] = field(default_factory=list)
    """Simulated Vive trackers worn by the synthetic body, by role (hip, left_foot,
    right_foot): typical mounting, ~2 mm / 0.5° jitter, occasional 100 ms dropouts."""


@dataclass
class OpenVRConfig:
    trackers: list[str] = field(default_factory=list)
    """Vive trackers by serial number: "SERIAL=role", role one of hip, left_foot, right_foot,
    chest, left_elbow, right_elbow, left_knee, right_knee, camera (`virtooair doctor` lists serials)."""
    retry_max_s: Annotated[float, Range(0.5, 600.0)] = 10.0
    """SteamVR not running: reconnect attempts back off from 0.5 s up to this."""


@dataclass
class CalibrationConfig:
    file: str = ""
    """Per-user calibration JSON; "" = $XDG_CONFIG_HOME/virtooair/calibration/<daemon.user>.json."""
    live: bool = True
    """Both triggers held 1 s in a T-pose re-calibrate while the daemon runs (and save the file)."""


@dataclass
class UpperBodyConfig:
    enabled: bool = True
    """Run the learned upper-body stage (ONNX IK + CCD).  With the synthetic source it only
    runs when the model file exists; with openvr a missing model stops the daemon (exit 2)."""
    model: str = "ik_upper.onnx"
    """ONNX model; a relative path is looked up in $VIRTOOAIR_MODELS, else the repository's models/."""
    ccd_tol_mm: Annotated[float, Range(0.01, 50.0)] = 0.5
    ccd_max_iter: Annotated[int, Range(1, 1000)] = 40
    prewarm_lead_ms: Annotated[float, Range(0.0, 20.0)] = 1.0
    """Re-run the solve on the previous sample this long before the next is due, so the real
    one finds warm caches (0 = off)."""
    chest_smoothing_ms: Annotated[float, Range(0.0, 1000.0)] = 160.0
    """Time constant of the chest's low-pass relative to the head's heading, and of the neck's that
    hangs spine3 below the head (``upper_body.chest``: turning stays immediate, the network's wobble
    goes; 0 = off, the network's spine3 and neck frame by frame)."""
    arm_swivel: Annotated[float, Range(0.0, 1.0)] = 1.0
    """The share of the learned swivel each arm turns by about its shoulder → wrist line, after CCD
    (``upper_body.swivel``: fitted with the network by ``train ik`` from the controller's rotation and
    the solved arm; a network without it: a quarter of the hand's vote).  The hands stay on the
    controllers; 0 = CCD's arm as it is, 1 = all of the learned turn."""


@dataclass
class ReplayConfig:
    file: str = ""
    """Session file (proto/session_v1.md) that source.kind = "replay" plays; "demo" = the embedded demo."""
    speed: Annotated[float, Range(0.0, 1000.0)] = 1.0
    """1 = the recording's own timing, N = N times faster, 0 = as fast as the stages go (lossless)."""
    loop: bool = False


@dataclass
class RecordConfig:
    file: str = ""
    """Record every tracker sample (and camera frame) to this session file; "" = off."""
    duration_s: Annotated[float, Range(0.0, 7 * 86400.0)] = 0.0
    """Stop the daemon after recording this long; 0 = until stopped."""
    fsync: Literal["chunk", "interval", "never"] = "interval"
    """chunk | interval (at most 1/s) | never; a clean stop always fsyncs."""
    overwrite: bool = False
    camera_codec: Literal["jpeg", "png"] = "jpeg"
    """jpeg | png (lossless)."""
    jpeg_quality: Annotated[int, Range(1, 100)] = 90


@dataclass
class CameraConfig:
    enabled: bool = False
    """Run the camera and legs stages (a webcam pointed at the user drives the legs)."""
    source: Literal["v4l2", "video", "session"] = "v4l2"
    """v4l2 (a webcam) | video (a file, for tests and demos) | session (the camera frames
    of source.replay.file)."""
    device: str = "0"
    """/dev/videoN, /dev/v4l/by-id/..., or an index."""
    devices: list[str] = field(default_factory=list)
    """Several cameras, no calibration: one entry per camera (v4l2: a device path or an
    index as a string; video: a file), each its own capture and legs process with its
    orientation learned from the upper body.  [] = the one ``device`` / ``video_path``."""
    width: Annotated[int, Range(16, 4096)] = 640
    height: Annotated[int, Range(16, 4096)] = 480
    fps: Annotated[float, Range(1.0, 480.0)] = 30.0
    fourcc: str = "MJPG"
    buffer_size: Annotated[int, Range(1, 16)] = 1
    """Frames queued in the driver; 1 = lowest latency."""
    exposure: float = -1.0
    """-1 = auto; else the driver's exposure_absolute units."""
    focus: float = -1.0
    """-1 = autofocus; else the driver's focus units."""
    video_path: str = ""
    video_loop: bool = True
    nice: Annotated[int, Range(0, 19)] = 10
    """Niceness added to the camera process: the 90 Hz headset path preempts it instead
    of queueing behind it (0 = same priority)."""
    slots: Annotated[int, Range(2, 64)] = 4


@dataclass
class LegsConfig:
    """The legs stage: the pose model that turns camera frames into leg rotations."""
    model_dir: str = ""
    """Directory of pose_detection.onnx and pose_landmark_<model>.onnx; "" = the repository's models/."""
    model: Literal["lite", "full", "heavy", "lite_int8", "full_int8", "heavy_int8"] = "full"
    """BlazePose GHUM landmark model: lite (fastest) | full | heavy (most accurate, ~2.5x full's cost);
    <model>_int8: an int8 encoding made by models/convert_blazepose.py --int8 (not shipped: less
    accurate, models/blazepose.md), used, and a frame-budget rung, only where its file is."""
    provider: Literal["auto", "cpu", "cuda", "directml", "coreml"] = "auto"
    """onnxruntime execution provider of the pose models: auto (CUDA or DirectML when the installed
    onnxruntime build has it, else the CPU) | cpu | cuda (onnxruntime-gpu) | directml
    (onnxruntime-directml) | coreml (macOS, only when asked for); one the build lacks falls back
    to the CPU, logged once (`virtooair doctor` lists what is available)."""
    threads: Annotated[int, Range(1, 16)] = 1
    """onnxruntime intra-op threads of the pose model."""
    nice: Annotated[int, Range(0, 19)] = 10
    """Niceness added to the legs process: the 90 Hz headset path preempts the 30 fps
    pose model instead of queueing behind it (0 = same priority)."""
    background: Literal["adaptive", "recorded", "startup", "none"] = "adaptive"
    """adaptive (MOG2, learns while running) | recorded (background_file) | startup (the
    first ``startup_background_s`` of frames, nobody in view) | none."""
    startup_background_s: Annotated[float, Range(0.2, 60.0)] = 2.0
    background_file: str = ""
    """Empty-scene model from `virtooair camera background` (used when it exists)."""
    adapt: bool = True
    """Watch the frame budget and step down (no background model while tracked, lighter
    model, fewer frames) when the pose model falls behind the camera, back up when there
    is room; false = always the configured model at the camera's rate.  Off while
    replaying a session's camera frames (they replay losslessly)."""
    min_fps: Annotated[float, Range(1.0, 60.0)] = 10.0
    """The lowest rate the frame budget steps down to."""


@dataclass
class FusionConfig:
    floor_y: Annotated[float, Range(-5.0, 5.0)] = 0.0
    """Floor height in the standing universe (m).  The feet are grounded on it, and the upper
    body never hangs the torso higher above it than the standing legs reach."""
    ground_feet: bool = True
    """Foot-contact IK: planted feet do not slide, no foot goes through the floor."""
    legs_max_age_s: Annotated[float, Range(0.01, 5.0)] = 0.25
    """Camera legs older than this count as lost."""
    legs_min_confidence: Annotated[float, Range(0.0, 1.0)] = 0.3
    legs_blend_s: Annotated[float, Range(0.0, 5.0)] = 0.5
    """Lost legs blend to a standing pose (and found ones back) within this time."""
    pelvis_from_camera: bool = True
    """Tilt the pelvis so the hips hang where the calibrated camera sees them (fusion.pelvis)."""
    predict_alpha: Annotated[float, Range(0.01, 1.0)] = 0.6
    """Alpha-beta filter of the camera joints (fusion.predict): rotation gain ..."""
    predict_beta: Annotated[float, Range(0.0, 1.0)] = 0.02
    """... and angular-velocity gain (small: velocities of noisy 30 Hz estimates do not
    extrapolate 40-70 ms well); a still joint's noise variance falls to 43 %."""
    predict_horizon_s: Annotated[float, Range(0.0, 0.5)] = 0.1
    """Camera joints are extrapolated to the tracker sample's time, at most this far."""
    tracker_smoothing_hz: Annotated[float, Range(0.0, 30.0)] = one_euro.Params.min_cutoff_hz
    """One-Euro filter of the Vive trackers' joints (fusion.one_euro): the cutoff of a still
    tracker (lower smooths its jitter more; 0 = off, the trackers as measured) ..."""
    tracker_smoothing_beta: Annotated[float, Range(0.0, 1000.0)] = one_euro.Params.beta
    """... plus this many Hz per m/s of the tracker's speed (higher follows a moving tracker
    closer): it lags 1 / (2π (hz + beta · speed)) (``models/legs.md``, Vive trackers)."""
    hold_publish: bool = True
    """When input stops (a stage restarting, a stalled source), keep publishing the last
    pose at the sample rate, flagged STALE_INPUT | DEGRADED, joints HELD."""
    hold_decay_s: Annotated[float, Range(0.01, 60.0)] = 0.5
    """Confidence of a held pose (fusion's when input stops, the upper body's on bad input)
    decays as exp(-age / hold_decay_s)."""
    prewarm_lead_ms: Annotated[float, Range(0.0, 20.0)] = 3.0
    """Warm the composition and encoder this long before the next input is due (0 = off);
    earlier than upper_body's, so the two never compete for the CPU."""


@dataclass
class LowerBodyConfig:
    enabled: bool = True
    """Drive the pelvis and legs by the learned lower body (fusion.learned_legs) from the
    devices and the camera legs; a missing model falls back to the camera filter + stance,
    flagged DEGRADED."""
    model: str = "lower_body.onnx"
    """ONNX model; a relative path is looked up in $VIRTOOAIR_MODELS, else the repository's models/."""
    with_camera: bool = True
    """Also while the camera sees the person: the learned legs blended with the camera's
    fresh confident joints, smoothed.  False: the camera stage's legs there, unsmoothed (4 mm
    more accurate at the knee, 13 mm at the foot, but 2.4× the jitter and 1.5× the foot skating:
    the default is the row with the better ``eval legs`` user score, models/lower_body.md), the
    learned legs where that stage would blend to the standing stance."""
    contacts: Literal["learned", "estimated"] = "estimated"
    """Which foot contacts drive the grounding: the model's contact head (``learned``) or the
    grounding's estimate from the shown ankles' height and speed (``estimated``; also what a
    missing model gives)."""


@dataclass
class ViewConfig:
    """`virtooair view`: the browser view's bridge (it subscribes to publish.host/port)."""
    host: str = "127.0.0.1"
    port: Annotated[int, Range(1, 65535)] = 8090
    allow_remote: bool = False
    """Must be true to serve the view on a non-loopback address; every browser then needs the
    access token in the URL (``?token=...``)."""
    token: str = ""
    """Access token for a non-loopback view ("" = a random one per start, printed with the URL);
    at least 16 characters when set."""
    max_hz: Annotated[float, Range(1.0, 60.0)] = 60.0
    """Most frames per second pushed to each browser (always the newest frame)."""


@dataclass
class SourceConfig:
    kind: Annotated[str, OneOf(_source_kinds)] = "synthetic"
    rate_hz: Annotated[float, Range(1.0, 1000.0)] = 90.0
    """Tracker sample rate."""
    synthetic: SyntheticConfig = field(default_factory=SyntheticConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    openvr: OpenVRConfig = field(default_factory=OpenVRConfig)


@dataclass
class PublishConfig:
    host: str = "127.0.0.1"
    port: Annotated[int, Range(1, 65535)] = 5556
    send_hwm: Annotated[int, Range(1, 100000)] = 8
    """ZeroMQ send high-water mark (messages): a slow subscriber loses frames, never blocks us."""
    status_hz: Annotated[float, Range(0.0, 100.0)] = 1.0
    allow_remote: bool = False
    """Must be true to bind to a non-loopback address (which then also needs ``auth``)."""
    auth: Literal["none", "curve", "ip"] = "none"
    """none | curve | ip.  curve: CURVE encryption + client public keys from
    ``curve_clients_dir`` (daemon-to-daemon, relays); ip: NULL mechanism with a ZAP IP
    allow-list (clients that cannot do CURVE, e.g. the Unity package)."""
    curve_secret_key: str = ""
    """Server key file made by `virtooair keys` (the ``.key_secret`` file)."""
    curve_clients_dir: str = ""
    """Directory of allowed clients' public ``.key`` files."""
    allow_ips: list[str] = field(default_factory=list)
    """Client addresses accepted with auth = "ip"."""


@dataclass
class MetricsConfig:
    enabled: bool = True
    host: str = "127.0.0.1"
    port: Annotated[int, Range(1, 65535)] = 9108
    allow_remote: bool = False
    """Must be true to serve /metrics on a non-loopback address (independent of
    publish.allow_remote); a remote endpoint also needs TLS and client authentication."""
    tls_cert_file: str = ""
    """PEM certificate (chain) of the endpoint; with ``tls_key_file`` /metrics is HTTPS."""
    tls_key_file: str = ""
    tls_client_ca_file: str = ""
    """PEM CA bundle: only scrapers with a client certificate it signed are served (mutual TLS)."""
    basic_auth_file: str = ""
    """One line ``user:pbkdf2_sha256$iterations$salt_hex$hash_hex`` (made by
    ``virtooair.metrics.hash_password``): scrapers must send that user and password."""


@dataclass
class RingsConfig:
    tracker_slots: Annotated[int, Range(4, 1 << 16)] = 256
    pose_slots: Annotated[int, Range(4, 1 << 16)] = 256


@dataclass
class SupervisorConfig:
    restart_backoff_s: Annotated[float, Range(0.0, 60.0)] = 0.2
    """First restart delay; doubles per consecutive crash."""
    restart_backoff_max_s: Annotated[float, Range(0.0, 600.0)] = 5.0
    stable_after_s: Annotated[float, Range(0.0, 3600.0)] = 10.0
    """A stage running this long resets its backoff."""
    stop_timeout_s: Annotated[float, Range(0.1, 10.0)] = 1.5
    """SIGTERM -> SIGKILL grace for stage processes."""


@dataclass
class PriorityConfig:
    """Scheduling of the 90 Hz chain (tracking, upper body, fusion and publish) beside a
    busy game (see ``virtooair.priority``)."""
    chain: Literal["auto", "realtime", "nice", "off"] = "auto"
    """auto: SCHED_FIFO when permitted, else a negative niceness when permitted, else
    normal (logged once) | realtime | nice | off (normal priority)."""
    realtime_priority: Annotated[int, Range(1, 98)] = 10
    """SCHED_FIFO priority: above normal processes, below the kernel's own threads (50)."""
    chain_nice: Annotated[int, Range(-20, 0)] = -5
    camera_path: Literal["auto", "configured"] = "auto"
    """auto: while the chain runs real-time (it preempts everything else anyway) the camera
    and legs processes run at normal priority instead of camera.nice / legs.nice, so a busy
    game does not starve them; their frame budget (camera_legs.adapt) makes them yield by doing
    less | configured: always camera.nice / legs.nice."""


@dataclass
class HotPathConfig:
    """The 90 Hz path (sample -> published): its process layout and compiled arithmetic."""
    topology: Literal["merged", "split"] = "merged"
    """merged: the fusion stage also runs the learned upper body (one process and one wake-up
    from the tracker sample to the published frame) | split: the upper body in its own
    process, writing the "upper" ring fusion reads (a crash of the IK then leaves fusion
    publishing held frames; kept for A/B benchmarks)."""
    standby: bool = True
    """A second fusion process, loaded and warmed up, waits to take over the moment the
    active one dies (clients see one reconnect instead of a restart with a model load)."""
    compiled: Literal["auto", "on", "off"] = "auto"
    """auto: the C library (``virtooair.native``) when it builds and loads, else the Python
    reference (logged) | on: the C library or a configuration error | off: Python only."""


@dataclass
class OscOutputConfig:
    """What every OSC output has (``outputs.<name>``)."""
    enabled: bool = False
    host: str = "127.0.0.1"
    """The receiver's IP address; one off this machine is allowed (and logged once)."""
    port: Annotated[int, Range(1, 65535)] = 39539
    rate_hz: Annotated[float, Range(1.0, 1000.0)] = 90.0
    """Frames per second sent, at most one per published pose (source.rate_hz)."""
    nice: Annotated[int, Range(0, 19)] = 5
    """Niceness added to the output process: the 90 Hz publisher preempts it."""


@dataclass
class VmcOutputConfig(OscOutputConfig):
    """VMC protocol to a Marionette (VSeeFace, Warudo, VNyan, EVMC4U, VMC4B ...)."""
    port: Annotated[int, Range(1, 65535)] = 39539


@dataclass
class VrchatOscOutputConfig(OscOutputConfig):
    """VRChat's OSC trackers."""
    port: Annotated[int, Range(1, 65535)] = 9000
    joints: list[str] = field(default_factory=lambda: [
        "hip", "chest", "left_foot", "right_foot", "left_knee", "right_knee", "left_elbow", "right_elbow"])
    """Trackers 1..8 in this order: hip, chest, left_foot, right_foot, left_knee, right_knee,
    left_elbow, right_elbow (at most 8, each once)."""
    send_head: bool = True
    """Also send /tracking/trackers/head (VRChat aligns the trackers' space with it)."""
    send_unreliable: bool = False
    """Also send trackers whose joint comes from a fallback stance or a held pose."""


def _offset(*v: float) -> Any:
    return field(default_factory=lambda: list(v))


@dataclass
class VmtOffsetsConfig:
    """Where each tracker sits in the rest frame of the joint it is strapped to (m; SMPL:
    +z forward, +x the body's left, y up): hip and chest on the pelvis and spine3, feet on
    the ankles, knees on the thighs, elbows on the upper arms (outputs.vmt.MOUNT)."""
    hip: list[float] = _offset(0.0, 0.03, -0.13)
    chest: list[float] = _offset(0.0, 0.05, 0.13)
    left_foot: list[float] = _offset(0.0, -0.01, 0.08)
    right_foot: list[float] = _offset(0.0, -0.01, 0.08)
    left_knee: list[float] = _offset(0.036, -0.30, 0.07)
    right_knee: list[float] = _offset(-0.036, -0.30, 0.07)
    left_elbow: list[float] = _offset(0.20, 0.04, -0.02)
    right_elbow: list[float] = _offset(-0.20, 0.04, -0.02)


@dataclass
class VmtOutputConfig(OscOutputConfig):
    """Virtual Motion Tracker (SteamVR trackers over OSC)."""
    port: Annotated[int, Range(1, 65535)] = 39570
    joints: list[str] = field(default_factory=lambda: [
        "hip", "left_foot", "right_foot", "chest", "left_knee", "right_knee", "left_elbow", "right_elbow"])
    """One SteamVR tracker per joint (roles as outputs.vrchat_osc.joints)."""
    indices: list[int] = field(default_factory=list)
    """VMT tracker index (0-57) of each joint, in order; [] = 0, 1, 2, ..."""
    space: Literal["driver", "unity"] = "driver"
    """driver: /VMT/Room/Driver (OpenVR right-handed, our frame as is) | unity: /VMT/Room/Unity."""
    unreliable: Literal["keep", "disable"] = "disable"
    """A tracker whose joint comes from a fallback stance or a held pose: keep sending it, or
    disable it (enable = 0) once that lasted disable_after_ms."""
    disable_after_ms: Annotated[float, Range(0.0, 60000.0)] = 500.0
    vive_compatible: bool = False
    """Register the trackers in VMT's Vive-tracker compatible mode (enable = 7) instead of 1."""
    offsets: VmtOffsetsConfig = field(default_factory=VmtOffsetsConfig)


@dataclass
class OutputsConfig:
    vmc: VmcOutputConfig = field(default_factory=VmcOutputConfig)
    vrchat_osc: VrchatOscOutputConfig = field(default_factory=VrchatOscOutputConfig)
    vmt: VmtOutputConfig = field(default_factory=VmtOutputConfig)


@dataclass
class Config:
    daemon: DaemonConfig = field(default_factory=DaemonConfig)
    source: SourceConfig = field(default_factory=SourceConfig)
    publish: PublishConfig = field(default_factory=PublishConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    rings: RingsConfig = field(default_factory=RingsConfig)
    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig)
    record: RecordConfig = field(default_factory=RecordConfig)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    upper_body: UpperBodyConfig = field(default_factory=UpperBodyConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    legs: LegsConfig = field(default_factory=LegsConfig)
    fusion: FusionConfig = field(default_factory=FusionConfig)
    lower_body: LowerBodyConfig = field(default_factory=LowerBodyConfig)
    priority: PriorityConfig = field(default_factory=PriorityConfig)
    hot_path: HotPathConfig = field(default_factory=HotPathConfig)
    outputs: OutputsConfig = field(default_factory=OutputsConfig)
    view: ViewConfig = field(default_factory=ViewConfig)


# Keys that moved: an old config names its key's new place instead of "unknown key".
_MOVED: dict[str, str] = {
    **{f"camera.{k}": f"legs.{k}" for k in
       ("model_dir", "threads", "background", "startup_background_s", "background_file")},
    "upper_body.hold_decay_s": "fusion.hold_decay_s",
}
_INSTANCE_RE = re.compile(r"^[a-z0-9][a-z0-9-]{0,30}$")


def _build(cls: type, data: dict[str, Any], prefix: str) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix.rstrip('.') or 'config'}: expected a table")
    hints = get_type_hints(cls, include_extras=True)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    for name in unknown:
        if prefix + name in _MOVED:
            raise ConfigError(f"{prefix}{name} moved to {_MOVED[prefix + name]}")
    if unknown:
        raise ConfigError(f"unknown key {prefix}{unknown[0]}")
    kwargs = {}
    for name in names:
        if name not in data:
            continue
        key, typ, val = prefix + name, hints[name], data[name]
        if isinstance(typ, type) and dataclasses.is_dataclass(typ):
            kwargs[name] = _build(typ, val, key + ".")
        else:
            kwargs[name] = _coerce(key, typ, val)
    return cls(**kwargs)


def _coerce(key: str, typ: Any, val: Any) -> Any:
    """``val`` as ``typ`` (the base type only: limits are checked by ``validate``)."""
    if get_origin(typ) is Annotated:
        return _coerce(key, get_args(typ)[0], val)
    if get_origin(typ) is Literal:
        return _coerce(key, type(get_args(typ)[0]), val)
    if typ is bool:
        if not isinstance(val, bool):
            raise ConfigError(f"{key}: expected true/false, got {val!r}")
        return val
    if typ is int:
        if isinstance(val, bool) or not isinstance(val, int):
            raise ConfigError(f"{key}: expected an integer, got {val!r}")
        return val
    if typ is float:
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            raise ConfigError(f"{key}: expected a number, got {val!r}")
        return float(val)
    if typ is str:
        if not isinstance(val, str):
            raise ConfigError(f"{key}: expected a string, got {val!r}")
        return val
    if get_origin(typ) is list:
        (inner,) = get_args(typ)
        if not isinstance(val, list):
            raise ConfigError(f"{key}: expected a list, got {val!r}")
        return [_coerce(f"{key}[{i}]", inner, v) for i, v in enumerate(val)]
    raise ConfigError(f"{key}: unsupported type {typ}")  # pragma: no cover


def _check_declared(obj: Any, prefix: str = "") -> None:
    """Every ``Literal`` choice and ``Range`` bound declared on the fields of ``obj``."""
    hints = get_type_hints(type(obj), include_extras=True)
    for f in dataclasses.fields(obj):
        key, typ, val = prefix + f.name, hints[f.name], getattr(obj, f.name)
        if dataclasses.is_dataclass(typ):
            _check_declared(val, key + ".")
        elif get_origin(typ) is Literal:
            choices = get_args(typ)
            if val not in choices:
                raise ConfigError(f"{key}: {val!r} is not one of {', '.join(map(str, choices))}")
        elif get_origin(typ) is Annotated:
            for r in get_args(typ)[1:]:
                if isinstance(r, Range) and not r.lo <= val <= r.hi:
                    raise ConfigError(f"{key}: {val} is outside {r.lo:g}..{r.hi:g}")
                if isinstance(r, OneOf) and val not in r.choices():
                    raise ConfigError(f"{key}: {val!r} is not one of {', '.join(r.choices())}")


def _is_loopback(key: str, host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        raise ConfigError(f"{key}: {host!r} is not an IP address") from None


def validate(cfg: Config) -> Config:
    _check_declared(cfg)
    if not _INSTANCE_RE.match(cfg.daemon.instance):
        raise ConfigError("daemon.instance: use 1-31 characters of a-z, 0-9 and '-'")
    if not cfg.daemon.user or len(cfg.daemon.user.encode()) > 64:
        raise ConfigError("daemon.user: must be 1-64 bytes")
    if not _is_loopback("publish.host", cfg.publish.host) and not cfg.publish.allow_remote:
        raise ConfigError(f"publish.host: {cfg.publish.host} is not loopback; set publish.allow_remote = true "
                          "to expose the daemon on the network")
    _validate_auth(cfg.publish)
    _validate_metrics(cfg.metrics)
    if cfg.metrics.enabled and cfg.metrics.port == cfg.publish.port and cfg.metrics.host == cfg.publish.host:
        raise ConfigError("metrics.port: same as publish.port")
    if cfg.supervisor.restart_backoff_max_s < cfg.supervisor.restart_backoff_s:
        raise ConfigError("supervisor.restart_backoff_max_s: smaller than restart_backoff_s")
    _validate_session(cfg)
    _validate_camera(cfg.camera)
    _validate_legs(cfg.legs, cfg.camera.enabled)
    _validate_trackers(cfg.source.openvr.trackers)
    _validate_synthetic_trackers(cfg.source.synthetic.trackers)
    _validate_outputs(cfg.outputs)
    _validate_view(cfg.view)
    return cfg


def _validate_outputs(o: OutputsConfig) -> None:
    from .outputs.body import TRACKER_JOINTS
    for f in dataclasses.fields(o):
        sec = getattr(o, f.name)
        _is_loopback(f"outputs.{f.name}.host", sec.host)  # an IP address (any); off-loopback is logged
    joints = o.vrchat_osc.joints
    for i, j in enumerate(joints):
        if j not in TRACKER_JOINTS:
            raise ConfigError(f"outputs.vrchat_osc.joints[{i}]: {j!r} is not one of {', '.join(TRACKER_JOINTS)}")
    if not 1 <= len(joints) <= 8 or len(set(joints)) != len(joints):
        raise ConfigError("outputs.vrchat_osc.joints: 1 to 8 joints, each once (VRChat takes 8 trackers)")
    v = o.vmt
    for i, j in enumerate(v.joints):
        if j not in TRACKER_JOINTS:
            raise ConfigError(f"outputs.vmt.joints[{i}]: {j!r} is not one of {', '.join(TRACKER_JOINTS)}")
    if not v.joints or len(set(v.joints)) != len(v.joints):
        raise ConfigError("outputs.vmt.joints: at least one joint, each once")
    if v.indices and (len(v.indices) != len(v.joints) or len(set(v.indices)) != len(v.indices)
                      or not all(0 <= i <= 57 for i in v.indices)):
        raise ConfigError("outputs.vmt.indices: one distinct index 0..57 per joint (or [] for 0, 1, 2, ...)")
    for f in dataclasses.fields(v.offsets):
        off = getattr(v.offsets, f.name)
        if len(off) != 3 or sum(x * x for x in off) > 0.5 ** 2:
            raise ConfigError(f"outputs.vmt.offsets.{f.name}: [x, y, z] within 0.5 m of the joint, got {off}")


def _validate_view(v: ViewConfig) -> None:
    if not _is_loopback("view.host", v.host) and not v.allow_remote:
        raise ConfigError(f"view.host: {v.host} is not loopback; set view.allow_remote = true to serve the view "
                          "on the network (browsers then need the access token in the URL)")
    if v.token and (len(v.token) < 16 or not v.token.isascii() or not v.token.isprintable() or " " in v.token):
        raise ConfigError("view.token: use at least 16 printable ASCII characters without spaces (or \"\" for a "
                          "random one per start)")


def _validate_metrics(m: MetricsConfig) -> None:
    remote = not _is_loopback("metrics.host", m.host)
    if remote and not m.allow_remote:
        raise ConfigError(f"metrics.host: {m.host} is not loopback; set metrics.allow_remote = true "
                          "(with TLS and client authentication) to serve /metrics on the network")
    if bool(m.tls_cert_file) != bool(m.tls_key_file):
        raise ConfigError("metrics.tls_key_file: metrics.tls_cert_file and metrics.tls_key_file go together")
    for key in ("tls_cert_file", "tls_key_file", "tls_client_ca_file", "basic_auth_file"):
        path = getattr(m, key)
        if path and not Path(path).is_file():
            raise ConfigError(f"metrics.{key}: {path} is not a file")
    if m.tls_client_ca_file and not m.tls_cert_file:
        raise ConfigError("metrics.tls_client_ca_file: client certificates need TLS: "
                          "set metrics.tls_cert_file and metrics.tls_key_file")
    if m.basic_auth_file:
        from .metrics import BasicAuthError, read_basic_auth
        try:
            read_basic_auth(Path(m.basic_auth_file))
        except BasicAuthError as e:
            raise ConfigError(f"metrics.basic_auth_file: {e}") from None
    if remote and m.enabled:
        if not m.tls_cert_file:
            raise ConfigError(f"metrics.tls_cert_file: serving /metrics on {m.host} needs TLS: set "
                              "metrics.tls_cert_file and metrics.tls_key_file")
        if not (m.tls_client_ca_file or m.basic_auth_file):
            raise ConfigError(f"metrics.basic_auth_file: serving /metrics on {m.host} needs client "
                              "authentication: set metrics.basic_auth_file or metrics.tls_client_ca_file")


def _validate_synthetic_trackers(roles: list[str]) -> None:
    from .sources.tracker_sim import check_roles
    try:
        check_roles(roles, "source.synthetic.trackers")
    except ValueError as e:
        raise ConfigError(str(e)) from None


def _validate_trackers(entries: list[str]) -> None:
    from .shm.layouts import MAX_DEVICES, TRACKER_ROLES
    seen: dict[str, str] = {}
    for i, e in enumerate(entries):
        key = f"source.openvr.trackers[{i}]"
        serial, sep, role = (x.strip() for x in e.partition("="))
        if not sep or not serial:
            raise ConfigError(f"{key}: {e!r}: expected \"SERIAL=role\"")
        if role not in TRACKER_ROLES[1:]:
            raise ConfigError(f"{key}: role {role!r} is not one of {', '.join(TRACKER_ROLES[1:])}")
        if serial in seen or role in seen.values():
            raise ConfigError(f"{key}: serial {serial} or role {role} listed twice")
        seen[serial] = role
    if len(entries) > MAX_DEVICES - 3:
        raise ConfigError(f"source.openvr.trackers: at most {MAX_DEVICES - 3} trackers")


def _validate_auth(p: PublishConfig) -> None:
    remote = not _is_loopback("publish.host", p.host)
    if remote and p.auth == "none":
        raise ConfigError(f"publish.auth: binding {p.host} needs authentication: set publish.auth = "
                          "\"curve\" (with curve_secret_key and curve_clients_dir) or \"ip\" (with allow_ips)")
    if p.auth == "curve":
        for key in ("curve_secret_key", "curve_clients_dir"):
            val = getattr(p, key)
            if not val:
                raise ConfigError(f"publish.{key}: required with publish.auth = \"curve\"")
        if not Path(p.curve_secret_key).is_file():
            raise ConfigError(f"publish.curve_secret_key: {p.curve_secret_key} is not a file "
                              "(create one with `virtooair keys`)")
        if not Path(p.curve_clients_dir).is_dir():
            raise ConfigError(f"publish.curve_clients_dir: {p.curve_clients_dir} is not a directory")
    if p.auth == "ip":
        if not p.allow_ips:
            raise ConfigError("publish.allow_ips: list at least one client address with publish.auth = \"ip\"")
        for i, ip in enumerate(p.allow_ips):
            try:
                ipaddress.ip_address(ip)
            except ValueError:
                raise ConfigError(f"publish.allow_ips[{i}]: {ip!r} is not an IP address") from None


MAX_CAMERAS = 4
"""Each camera is two stage processes (capture, legs); the telemetry table has 16 rows."""


def camera_devices(c: CameraConfig) -> list[str]:
    """The configured cameras, in order: ``devices``, or the one ``device`` / ``video_path``."""
    if c.devices:
        return list(c.devices)
    return [c.video_path if c.source == "video" else c.device]


def background_file_for(path: str, camera: int) -> str:
    """Camera ``camera``'s empty-scene file: ``legs.background_file`` for the first,
    ``NAME-1.EXT``, ``NAME-2.EXT``, ... for the others (each camera sees its own room)."""
    if camera == 0 or not path:
        return path
    p = Path(path)
    return str(p.with_name(f"{p.stem}-{camera}{p.suffix}"))


def _validate_camera(c: CameraConfig) -> None:
    if c.fourcc and len(c.fourcc) != 4:
        raise ConfigError(f"camera.fourcc: {c.fourcc!r} must be 4 characters (or \"\" for the driver default)")
    if c.enabled and c.source == "video" and not c.video_path and not c.devices:
        raise ConfigError('camera.video_path: required with camera.source = "video"')
    for key, path in ([("camera.video_path", c.video_path)] if not c.devices else
                      [(f"camera.devices[{i}]", d) for i, d in enumerate(c.devices)]):
        if c.enabled and c.source == "video" and not Path(path).is_file():
            raise ConfigError(f"{key}: {path} is not a file")
    if len(c.devices) > MAX_CAMERAS:
        raise ConfigError(f"camera.devices: at most {MAX_CAMERAS} cameras, got {len(c.devices)}")
    if len(set(c.devices)) != len(c.devices) or any(not d.strip() for d in c.devices):
        raise ConfigError(f"camera.devices: {c.devices}: every camera once, none empty")
    if c.source == "session" and len(c.devices) > 1:
        raise ConfigError('camera.devices: a session file holds one camera\'s frames; '
                          'camera.source = "session" takes no second camera')


def _validate_legs(g: LegsConfig, camera_enabled: bool) -> None:
    if camera_enabled and g.background == "recorded" and not Path(g.background_file).is_file():
        raise ConfigError("legs.background_file: record the empty scene first "
                          "(`virtooair camera background`), or use legs.background = \"adaptive\"")
    if g.model_dir and not Path(g.model_dir).is_dir():
        raise ConfigError(f"legs.model_dir: {g.model_dir} is not a directory")


def _validate_session(cfg: Config) -> None:
    from .sources import registry  # import-light: kind names -> properties
    plays_session = registry.of(cfg).plays_session
    if plays_session and not cfg.source.replay.file:
        raise ConfigError('source.replay.file: required when source.kind = "replay" (a session file or "demo")')
    if plays_session and cfg.source.replay.file != "demo" \
            and not Path(cfg.source.replay.file).expanduser().is_file():
        raise ConfigError(f"source.replay.file: {cfg.source.replay.file} is not a file")
    if cfg.camera.source == "session" and not plays_session:
        raise ConfigError('camera.source: "session" replays the camera frames of source.replay.file; '
                          'it needs source.kind = "replay"')


def from_dict(data: dict[str, Any]) -> Config:
    return validate(_build(Config, data, ""))


def load(path: Path | None, overrides: dict[str, Any] | None = None) -> Config:
    """Read ``path`` (None: defaults only), apply dotted-key overrides, validate."""
    data: dict[str, Any] = {}
    if path is not None:
        try:
            data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ConfigError(f"config file {path} not found") from None
        except PermissionError:
            raise ConfigError(f"config file {path}: permission denied") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise ConfigError(f"config file {path}: not valid TOML: {e}") from None
    for key, val in (overrides or {}).items():
        node = data
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{key}: {p} is not a table")
        node[parts[-1]] = val
    return from_dict(data)


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` from the command line; the value is parsed as a TOML value when it
    can be (numbers, booleans, quoted strings), else taken as a plain string."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected key=value")
    key, raw = text.split("=", 1)
    try:
        val = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        val = raw
    return key.strip(), val


def to_dict(cfg: Config) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


def to_toml(cfg: Config) -> str:
    """Render the config (with every default) as TOML, for --print-config."""
    lines: list[str] = []

    def emit(obj: Any, prefix: str) -> None:
        scalars = [(f.name, getattr(obj, f.name)) for f in dataclasses.fields(obj)
                   if not dataclasses.is_dataclass(getattr(obj, f.name))]
        if prefix:
            lines.append(f"\n[{prefix}]")
        for k, v in scalars:
            lines.append(f"{k} = {_toml_value(v)}")
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if dataclasses.is_dataclass(v):
                emit(v, f"{prefix}.{f.name}" if prefix else f.name)

    emit(cfg, "")
    return "\n".join(lines).lstrip() + "\n"


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)
