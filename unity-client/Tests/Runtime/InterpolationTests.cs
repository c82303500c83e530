using System;
using NUnit.Framework;
using Virtooair.Core;

namespace Virtooair.Tests
{
    public class InterpolationTests
    {
        const long Ms = 1000000;

        static PoseFrame Frame(ulong seq, long tSample, double x, double yawRad)
        {
            var f = new PoseFrame { Seq = seq, TSample = tSample };
            f.Root[0] = x;
            for (int j = 0; j < 24; j++) f.Quats[4 * j + 3] = 1;
            Quat q = Quat.AxisAngle(new Vec3(0, 1, 0), yawRad);
            f.Quats[0] = (float)q.X; f.Quats[1] = (float)q.Y; f.Quats[2] = (float)q.Z; f.Quats[3] = (float)q.W;
            return f;
        }

        [Test]
        public void InterpolatesBetweenTheFramesAroundTheTarget()
        {
            var b = new InterpolationBuffer();
            // daemon clock starts at 5 s; frames arrive 2 ms after their sample time, 10 ms apart
            long local0 = 100 * 1000 * Ms, d0 = 5000 * Ms;
            for (int i = 0; i < 5; i++) b.Add(Frame((ulong)i, d0 + i * 10 * Ms, i, i * 0.1), local0 + i * 10 * Ms + 2 * Ms);
            var o = new PoseFrame();
            // now = receipt of frame 4; delay 15 ms → sample time of frame 2.5
            Assert.IsTrue(b.Sample(local0 + 40 * Ms + 2 * Ms, 15 * Ms, o));
            Assert.AreEqual(2.5, o.Root[0], 1e-9);
            Assert.Less(Quat.Angle(o.JointRotation(0), Quat.AxisAngle(new Vec3(0, 1, 0), 0.25)), 1e-6);
            Assert.AreEqual(d0 + 25 * Ms, o.TSample);
        }

        [Test]
        public void HoldsTheNewestAndClampsToTheOldest()
        {
            var b = new InterpolationBuffer();
            b.Add(Frame(1, 10 * Ms, 1, 0), 1000 * Ms);
            b.Add(Frame(2, 20 * Ms, 2, 0), 1010 * Ms);
            var o = new PoseFrame();
            Assert.IsTrue(b.Sample(5000 * Ms, 0, o));
            Assert.AreEqual(2.0, o.Root[0]);
            Assert.AreEqual(2ul, o.Seq);
            Assert.IsTrue(b.Sample(0, 0, o));
            Assert.AreEqual(1.0, o.Root[0]);
            Assert.IsFalse(new InterpolationBuffer().Sample(0, 0, o));
        }

        [Test]
        public void ClockOffsetFollowsTheFastestDeliveryDespiteJitter()
        {
            var b = new InterpolationBuffer();
            var rng = new Random(3);
            for (int i = 0; i < 50; i++)
                b.Add(Frame((ulong)i, i * 10 * Ms, i, 0), 7777 * Ms + i * 10 * Ms + (i == 20 ? 1 : 1 + rng.Next(8)) * Ms);
            var o = new PoseFrame();
            // the minimum delivery delay is 1 ms: local 7777 + 1 + 305 ms ↔ sample 305 ms
            Assert.IsTrue(b.Sample(7777 * Ms + 1 * Ms + 305 * Ms, 0, o));
            Assert.AreEqual(30.5, o.Root[0], 1e-6);
        }

        [Test]
        public void DaemonRestartClearsAndDuplicatesAreIgnored()
        {
            var b = new InterpolationBuffer();
            b.Add(Frame(1, 900 * Ms, 1, 0), 1000 * Ms);
            b.Add(Frame(2, 900 * Ms, 2, 0), 1001 * Ms);
            Assert.AreEqual(1, b.Count);
            b.Add(Frame(0, 5 * Ms, 3, 0), 1010 * Ms);
            Assert.AreEqual(1, b.Count);
            var o = new PoseFrame();
            Assert.IsTrue(b.Sample(1010 * Ms, 0, o));
            Assert.AreEqual(3.0, o.Root[0]);
        }

        [Test]
        public void CapacityIsBounded()
        {
            var b = new InterpolationBuffer(8);
            for (int i = 0; i < 100; i++) b.Add(Frame((ulong)i, i * Ms, i, 0), i * Ms);
            Assert.AreEqual(8, b.Count);
        }
    }
}
