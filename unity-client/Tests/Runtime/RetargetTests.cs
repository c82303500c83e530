using System;
using NUnit.Framework;
using Virtooair.Core;

namespace Virtooair.Tests
{
    public class RetargetTests
    {
        static Quat[] Rest(Func<int, Quat> f)
        {
            var r = new Quat[24];
            for (int i = 0; i < 24; i++) r[i] = f(i);
            return r;
        }

        static bool[] All(bool v)
        {
            var b = new bool[24];
            for (int i = 0; i < 24; i++) b[i] = v;
            return b;
        }

        static PoseFrame Identity()
        {
            var f = new PoseFrame();
            for (int j = 0; j < 24; j++) f.Quats[4 * j + 3] = 1;
            return f;
        }

        static void SetJoint(PoseFrame f, int j, Quat q)
        {
            f.Quats[4 * j] = (float)q.X; f.Quats[4 * j + 1] = (float)q.Y; f.Quats[4 * j + 2] = (float)q.Z; f.Quats[4 * j + 3] = (float)q.W;
        }

        [Test]
        public void IdentityPoseGivesTheRigsTPoseTurnedToSmplFacing()
        {
            var rng = new Random(4);
            Quat[] rest = Rest(i => new Quat(rng.NextDouble(), rng.NextDouble(), rng.NextDouble(), rng.NextDouble()).Normalized);
            var rt = new SmplRetarget(rest, All(true));
            var o = new Quat[24];
            rt.Solve(Identity(), o);
            for (int i = 0; i < 24; i++)
                Assert.Less(Quat.Angle(o[i], CoordinateConversion.SmplRestToUnityRig * rest[i]), 1e-6, "joint " + i);
        }

        [Test]
        public void UserFacingForwardGivesTheUnrotatedTPose()
        {
            var rest = Rest(i => Quat.AxisAngle(new Vec3(1, 0, 0), i * 0.1));
            var rt = new SmplRetarget(rest, All(true));
            var f = Identity();
            SetJoint(f, 0, Quat.AxisAngle(new Vec3(0, 1, 0), Math.PI)); // facing SteamVR forward
            var o = new Quat[24];
            rt.Solve(f, o);
            for (int i = 0; i < 24; i++) Assert.Less(Quat.Angle(o[i], rest[i]), 1e-6, "joint " + i);
        }

        [Test]
        public void LocalRotationsComposeDownTheChain()
        {
            // Left elbow bent 90° about the universe y axis: the forearm (elbow, wrist, hand) turns, the upper arm does not.
            var f = Identity();
            Quat bend = Quat.AxisAngle(new Vec3(0, 1, 0), Math.PI / 2);
            SetJoint(f, 18, bend);
            var g = new Quat[24];
            SmplRetarget.GlobalRotations(f.Quats, g);
            Quat expected = CoordinateConversion.Rotation(bend);
            foreach (int j in new[] { 18, 20, 22 }) Assert.Less(Quat.Angle(g[j], expected), 1e-6, "joint " + j);
            foreach (int j in new[] { 0, 16, 19, 21 }) Assert.Less(Quat.Angle(g[j], Quat.Identity), 1e-6, "joint " + j);
            // In SMPL's rest the left forearm points along +x; bent 90° about +y it points along −z (universe),
            // which is +z in Unity: check with the converted rotation applied to the converted bone direction.
            Vec3 dir = g[18].Rotate(CoordinateConversion.Position(new Vec3(1, 0, 0)));
            Assert.AreEqual(0, (dir - CoordinateConversion.Position(new Vec3(0, 0, -1))).Length, 1e-6);
        }

        [Test]
        public void NonUnitWireQuaternionsAreNormalised()
        {
            var f = Identity();
            SetJoint(f, 0, new Quat(0, 0, 0, 2));
            SetJoint(f, 3, new Quat(0, 0, 0, 0)); // degenerate: treated as identity
            var g = new Quat[24];
            SmplRetarget.GlobalRotations(f.Quats, g);
            Assert.AreEqual(1.0, g[0].W, 1e-12);
            Assert.AreEqual(1.0, g[9].W, 1e-12);
        }

        [Test]
        public void RootPositionIsConvertedAndHeightScaled()
        {
            var f = Identity();
            f.Root[0] = 0.5; f.Root[1] = 0.956; f.Root[2] = 2;
            Vec3 p = SmplRetarget.RootPosition(f, 0.5);
            Assert.AreEqual(0.5, p.X);
            Assert.AreEqual(0.478, p.Y, 1e-12);
            Assert.AreEqual(-2.0, p.Z);
        }

        [TestCase("m_avg_Pelvis", 0)]
        [TestCase("f_avg_L_Hip", 1)]
        [TestCase("m_avg_R_Hip", 2)]
        [TestCase("m_avg_Spine1", 3)]
        [TestCase("m_avg_Spine3", 9)]
        [TestCase("m_avg_L_Collar", 13)]
        [TestCase("m_avg_Head", 15)]
        [TestCase("m_avg_R_Shoulder", 17)]
        [TestCase("f_avg_L_Wrist", 20)]
        [TestCase("m_avg_R_Hand", 23)]
        [TestCase("left_foot", 10)]
        [TestCase("Right-Ankle", 8)]
        [TestCase("m_avg_root", -1)]
        [TestCase("Armature", -1)]
        [TestCase("", -1)]
        public void SmplBoneNamesAreRecognised(string name, int joint)
        {
            Assert.AreEqual(joint, SmplBoneNames.Match(name));
        }

        [Test]
        public void EveryJointNameMatchesItself()
        {
            for (int i = 0; i < 24; i++) Assert.AreEqual(i, SmplBoneNames.Match(ProtocolV1.JointNames[i]));
        }
    }
}
