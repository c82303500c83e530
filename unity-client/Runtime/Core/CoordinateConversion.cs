namespace Virtooair.Core
{
    /// <summary>
    /// Protocol frame (OpenVR standing universe: right-handed, y up, metres) ↔ Unity (left-handed, y up).
    /// One mirror, of the z axis: p_unity = (x, y, −z), q_unity = (−x, −y, z, w). A mirror is its own inverse,
    /// so the same functions convert back. Mirroring keeps products and rotations consistent:
    /// M(q1·q2) = M(q1)·M(q2) and M(q)·M(v) = M(q·v) (tested in CoordinateTests).
    /// </summary>
    public static class CoordinateConversion
    {
        public static Vec3 Position(Vec3 p)
        {
            return new Vec3(p.X, p.Y, -p.Z);
        }

        public static Quat Rotation(Quat q)
        {
            return new Quat(-q.X, -q.Y, q.Z, q.W);
        }

        /// <summary>
        /// SMPL's rest pose faces +z of the universe, which is −z in Unity; Unity rigs face +z of their root.
        /// A rig posed with identity SMPL rotations must therefore be turned 180° about y.
        /// </summary>
        public static readonly Quat SmplRestToUnityRig = new Quat(0, 1, 0, 0);
    }
}
