// Constants of wire protocol v1 (proto/v1/schema.json is the source of truth;
// Tests/Runtime/SchemaTests reads that file and compares it with these values).
using System;

namespace Virtooair.Core
{
    /// <summary>Where a joint's rotation came from (one byte per joint in <c>src</c>).</summary>
    public enum JointSource : byte
    {
        Unknown = 0,
        GroundTruth = 1,
        LearnedIk = 2,
        Ccd = 3,
        Camera = 4,
        Fallback = 5,
        Tracker = 6,
        Held = 7,
        Headset = 8,
        Controller = 9,
    }

    /// <summary>Tracking-state bits of <c>flags</c>; unknown bits are kept but ignored.</summary>
    [Flags]
    public enum PoseFlags : uint
    {
        None = 0,
        HmdTracked = 1u << 0,
        LeftControllerTracked = 1u << 1,
        RightControllerTracked = 1u << 2,
        CameraOk = 1u << 3,
        PersonVisible = 1u << 4,
        Calibrated = 1u << 5,
        Replay = 1u << 6,
        Synthetic = 1u << 7,
        Degraded = 1u << 8,
        StaleInput = 1u << 9,
        LegsFallback = 1u << 10,
        LeftOutOfReach = 1u << 11,
        RightOutOfReach = 1u << 12,
        GroundTruth = 1u << 13,
        FeetGrounded = 1u << 14,
    }

    public static class ProtocolV1
    {
        public const int SchemaVersion = 1;
        public const string PoseTopic = "pose.v1";
        public const string StatusTopic = "status.v1";
        public const string DefaultEndpoint = "tcp://127.0.0.1:5556";
        public const int NumJoints = 24;
        public const int MaxMessageBytes = 65536;
        public const int MaxUserBytes = 64;
        public const int MaxTrackers = 16;
        public const int MaxStages = 32;
        public const int MaxDepth = 8;
        /// <summary>Pelvis height of the daemon's default adult skeleton in the rest pose (m).</summary>
        public const double RestPelvisHeight = 0.956;

        /// <summary>SMPL joint names in wire order.</summary>
        public static readonly string[] JointNames =
        {
            "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
            "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
            "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
            "left_wrist", "right_wrist", "left_hand", "right_hand",
        };

        /// <summary>Parent of each joint (-1 for the pelvis); always smaller than the child's index.</summary>
        public static readonly int[] Parents =
        {
            -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21,
        };

        /// <summary>Wire names of the joint sources, indexed by value (as in schema.json).</summary>
        public static readonly string[] JointSourceNames =
        {
            "UNKNOWN", "GROUND_TRUTH", "LEARNED_IK", "CCD", "CAMERA", "FALLBACK", "TRACKER", "HELD",
            "HEADSET", "CONTROLLER",
        };

        /// <summary>Wire names of the flag bits, indexed by bit number (as in schema.json).</summary>
        public static readonly string[] FlagNames =
        {
            "HMD_TRACKED", "LEFT_CONTROLLER_TRACKED", "RIGHT_CONTROLLER_TRACKED", "CAMERA_OK",
            "PERSON_VISIBLE", "CALIBRATED", "REPLAY", "SYNTHETIC", "DEGRADED", "STALE_INPUT",
            "LEGS_FALLBACK", "LEFT_OUT_OF_REACH", "RIGHT_OUT_OF_REACH", "GROUND_TRUTH", "FEET_GROUNDED",
        };

        /// <summary>Required keys of a PoseFrame, in the order the Python decoder checks them.</summary>
        public static readonly string[] PoseRequiredKeys =
        {
            "v", "user", "seq", "t_sample", "t_pub", "t_wall", "root", "quats", "src", "conf", "flags",
        };

        /// <summary>Source values this decoder does not know read as Unknown (the raw byte stays in the frame).</summary>
        public static JointSource ToJointSource(byte raw)
        {
            return raw < JointSourceNames.Length ? (JointSource)raw : JointSource.Unknown;
        }
    }
}
