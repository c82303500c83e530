using System.Collections.Generic;
using UnityEngine;

namespace Virtooair.Unity
{
    /// <summary>
    /// The rig's T-pose, which SMPL's identity rotations correspond to. Humanoids: the Avatar's configured
    /// pose (HumanDescription.skeleton; use "Enforce T-Pose" in the Avatar configuration); SMPL rigs and
    /// bones missing from it: the bind pose the scene holds when the component is enabled.
    /// </summary>
    public static class RestPose
    {
        public static Dictionary<string, Quaternion> FromHumanDescription(Avatar avatar)
        {
            var d = new Dictionary<string, Quaternion>();
            if (avatar == null) return d;
            SkeletonBone[] sk = avatar.humanDescription.skeleton;
            if (sk == null) return d;
            foreach (SkeletonBone b in sk)
                if (!string.IsNullOrEmpty(b.name) && !d.ContainsKey(b.name)) d[b.name] = b.rotation;
            return d;
        }

        /// <summary>The bone's rest rotation relative to <paramref name="root"/> (product of rest local rotations).</summary>
        public static Quaternion RelativeToRoot(Transform root, Transform bone, Dictionary<string, Quaternion> skeleton)
        {
            Quaternion r = Quaternion.identity;
            for (Transform t = bone; t != null && t != root; t = t.parent)
            {
                Quaternion local;
                if (skeleton == null || !skeleton.TryGetValue(t.name, out local)) local = t.localRotation;
                r = local * r;
            }
            return r;
        }
    }
}
