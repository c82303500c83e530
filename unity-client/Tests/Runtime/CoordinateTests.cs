using System;
using NUnit.Framework;
using Virtooair.Core;

namespace Virtooair.Tests
{
    public class CoordinateTests
    {
        static Quat RandomQuat(Random r)
        {
            return new Quat(r.NextDouble() * 2 - 1, r.NextDouble() * 2 - 1, r.NextDouble() * 2 - 1, r.NextDouble() * 2 - 1).Normalized;
        }

        static Vec3 RandomVec(Random r)
        {
            return new Vec3(r.NextDouble() * 4 - 2, r.NextDouble() * 4 - 2, r.NextDouble() * 4 - 2);
        }

        static void Near(Vec3 a, Vec3 b, double tol = 1e-9)
        {
            Assert.AreEqual(0, (a - b).Length, tol, a + " vs " + b);
        }

        [Test]
        public void ConversionIsTheDocumentedMirror()
        {
            Near(new Vec3(1, 2, -3), CoordinateConversion.Position(new Vec3(1, 2, 3)));
            var q = CoordinateConversion.Rotation(new Quat(0.1, 0.2, 0.3, 0.9));
            Assert.AreEqual(new[] { -0.1, -0.2, 0.3, 0.9 }, new[] { q.X, q.Y, q.Z, q.W });
        }

        [Test]
        public void RoundTripsAreExact()
        {
            var r = new Random(1);
            for (int i = 0; i < 1000; i++)
            {
                Quat q = RandomQuat(r);
                Vec3 p = RandomVec(r);
                Quat q2 = CoordinateConversion.Rotation(CoordinateConversion.Rotation(q));
                Vec3 p2 = CoordinateConversion.Position(CoordinateConversion.Position(p));
                Assert.AreEqual(new[] { q.X, q.Y, q.Z, q.W }, new[] { q2.X, q2.Y, q2.Z, q2.W });
                Assert.AreEqual(new[] { p.X, p.Y, p.Z }, new[] { p2.X, p2.Y, p2.Z });
            }
        }

        [Test]
        public void MirrorCommutesWithRotationAndComposition()
        {
            // Converting a rotated point equals rotating the converted point by the converted rotation,
            // and converting local rotations then composing equals composing then converting (FK either way).
            var r = new Random(2);
            for (int i = 0; i < 1000; i++)
            {
                Quat a = RandomQuat(r), b = RandomQuat(r);
                Vec3 v = RandomVec(r);
                Near(CoordinateConversion.Position(a.Rotate(v)), CoordinateConversion.Rotation(a).Rotate(CoordinateConversion.Position(v)));
                Quat ab = CoordinateConversion.Rotation(a * b), ab2 = CoordinateConversion.Rotation(a) * CoordinateConversion.Rotation(b);
                Assert.Less(Quat.Angle(ab, ab2), 1e-6);
            }
        }

        [Test]
        public void AxesMapAsDocumented()
        {
            // 90° about universe +y turns +x to −z; in Unity (left-handed) the converted rotation turns +x to +z.
            Quat q = Quat.AxisAngle(new Vec3(0, 1, 0), Math.PI / 2);
            Near(new Vec3(0, 0, -1), q.Rotate(new Vec3(1, 0, 0)), 1e-12);
            Near(new Vec3(0, 0, 1), CoordinateConversion.Rotation(q).Rotate(new Vec3(1, 0, 0)), 1e-12);
            // SteamVR forward (−z) is Unity forward (+z); up stays up.
            Near(new Vec3(0, 0, 1), CoordinateConversion.Position(new Vec3(0, 0, -1)));
            Near(new Vec3(0, 1, 0), CoordinateConversion.Position(new Vec3(0, 1, 0)));
        }

        [Test]
        public void UserFacingSteamVrForwardMakesTheRigFaceUnityForward()
        {
            // README: a user facing −z has a pelvis rotation of 180° about y.
            Quat pelvis = CoordinateConversion.Rotation(Quat.AxisAngle(new Vec3(0, 1, 0), Math.PI));
            Quat rig = pelvis * CoordinateConversion.SmplRestToUnityRig;
            Assert.Less(Quat.Angle(rig, Quat.Identity), 1e-9);
        }

        [Test]
        public void SlerpIsShortestPathAndHitsItsEnds()
        {
            Quat a = Quat.AxisAngle(new Vec3(0, 1, 0), 0.2), b = Quat.AxisAngle(new Vec3(0, 1, 0), 0.6);
            Quat nb = new Quat(-b.X, -b.Y, -b.Z, -b.W);
            Assert.Less(Quat.Angle(Quat.Slerp(a, b, 0.5), Quat.AxisAngle(new Vec3(0, 1, 0), 0.4)), 1e-9);
            Assert.Less(Quat.Angle(Quat.Slerp(a, nb, 0.5), Quat.AxisAngle(new Vec3(0, 1, 0), 0.4)), 1e-9);
            Assert.Less(Quat.Angle(Quat.Slerp(a, b, 0), a), 1e-9);
            Assert.Less(Quat.Angle(Quat.Slerp(a, b, 1), b), 1e-9);
            Assert.AreEqual(1.0, Quat.Slerp(a, b, 0.3).Norm, 1e-12);
            Assert.AreEqual(1.0, new Quat(0, 0, 0, 0).Normalized.W);
        }
    }
}
