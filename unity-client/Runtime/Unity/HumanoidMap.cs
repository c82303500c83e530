using UnityEngine;

namespace Virtooair.Unity
{
    /// <summary>SMPL joint → Mecanim humanoid bone (LastBone where Mecanim has no counterpart).</summary>
    public static class HumanoidMap
    {
        public static readonly HumanBodyBones[] Bones =
        {
            HumanBodyBones.Hips,          // pelvis
            HumanBodyBones.LeftUpperLeg,  // left_hip
            HumanBodyBones.RightUpperLeg, // right_hip
            HumanBodyBones.Spine,         // spine1
            HumanBodyBones.LeftLowerLeg,  // left_knee
            HumanBodyBones.RightLowerLeg, // right_knee
            HumanBodyBones.Chest,         // spine2
            HumanBodyBones.LeftFoot,      // left_ankle
            HumanBodyBones.RightFoot,     // right_ankle
            HumanBodyBones.UpperChest,    // spine3 (optional in Mecanim)
            HumanBodyBones.LeftToes,      // left_foot
            HumanBodyBones.RightToes,     // right_foot
            HumanBodyBones.Neck,          // neck
            HumanBodyBones.LeftShoulder,  // left_collar
            HumanBodyBones.RightShoulder, // right_collar
            HumanBodyBones.Head,          // head
            HumanBodyBones.LeftUpperArm,  // left_shoulder
            HumanBodyBones.RightUpperArm, // right_shoulder
            HumanBodyBones.LeftLowerArm,  // left_elbow
            HumanBodyBones.RightLowerArm, // right_elbow
            HumanBodyBones.LeftHand,      // left_wrist
            HumanBodyBones.RightHand,     // right_wrist
            HumanBodyBones.LastBone,      // left_hand (SMPL's knuckle joint: no single Mecanim bone)
            HumanBodyBones.LastBone,      // right_hand
        };
    }
}
