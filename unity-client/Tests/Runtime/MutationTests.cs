using System;
using System.Collections.Generic;
using System.IO;
using System.Linq;
using NUnit.Framework;
using Virtooair.Core;

namespace Virtooair.Tests
{
    /// <summary>
    /// Deterministic fuzzing: mutants of the valid golden vectors (bit flips, byte writes, cuts, insertions,
    /// splices) must decode or throw ProtocolException — nothing else — and an accepted mutant must satisfy
    /// the protocol's invariants.
    /// </summary>
    public class MutationTests
    {
        public const int Seed = 20260701;
        public const int MutantsPerVector = 1500;

        public static List<byte[]> Mutants(int seed, int perVector)
        {
            string dir = Path.Combine(ProtoFiles.Require(), "vectors");
            var seeds = Directory.GetFiles(dir, "pose_*.msgpack").OrderBy(x => x).Select(File.ReadAllBytes).ToList();
            var rng = new Random(seed);
            var all = new List<byte[]>();
            foreach (byte[] s in seeds)
                for (int i = 0; i < perVector; i++) all.Add(Mutate(s, rng));
            return all;
        }

        static byte[] Mutate(byte[] s, Random rng)
        {
            var b = new List<byte>(s);
            int ops = 1 + rng.Next(3);
            for (int o = 0; o < ops && b.Count > 0; o++)
            {
                int at = rng.Next(b.Count);
                switch (rng.Next(6))
                {
                    case 0: b[at] ^= (byte)(1 << rng.Next(8)); break;
                    case 1: b[at] = (byte)rng.Next(256); break;
                    case 2: b[at] = new byte[] { 0x00, 0x7f, 0x80, 0xc0, 0xc1, 0xcb, 0xcf, 0xd3, 0xdc, 0xdd, 0xde, 0xdf, 0xff }[rng.Next(13)]; break;
                    case 3: b.RemoveRange(at, b.Count - at); break;
                    case 4: b.InsertRange(at, Enumerable.Range(0, 1 + rng.Next(8)).Select(_ => (byte)rng.Next(256))); break;
                    default:
                        int len = Math.Min(b.Count - at, 1 + rng.Next(32));
                        b.InsertRange(rng.Next(b.Count), b.GetRange(at, len));
                        break;
                }
            }
            return b.ToArray();
        }

        [Test]
        public void MutantsDecodeOrFailCleanly()
        {
            int accepted = 0, rejected = 0;
            foreach (byte[] m in Mutants(Seed, MutantsPerVector))
            {
                PoseFrame f;
                try { f = ProtocolV1Decoder.DecodePose(m); }
                catch (ProtocolException) { rejected++; continue; }
                catch (Exception e) { Assert.Fail("mutant escaped with " + e.GetType().Name + ": " + e.Message + " bytes=" + BitConverter.ToString(m)); return; }
                accepted++;
                Assert.IsFalse(string.IsNullOrEmpty(f.User));
                Assert.LessOrEqual(System.Text.Encoding.UTF8.GetByteCount(f.User), ProtocolV1.MaxUserBytes);
                foreach (float q in f.Quats) Assert.IsFalse(float.IsNaN(q) || float.IsInfinity(q));
                foreach (double r in f.Root) Assert.IsFalse(double.IsNaN(r) || double.IsInfinity(r));
                Assert.LessOrEqual(f.Trackers.Count, ProtocolV1.MaxTrackers);
            }
            Assert.Greater(rejected, 0);
            Assert.Greater(accepted, 0, "some mutants (e.g. changed values) must still be valid");
        }

        [Test]
        public void MutantsThroughTheSocketKeepTheClientAlive()
        {
            var mutants = Mutants(Seed + 1, 60);
            using (var pub = new FakeZmtpPublisher())
            using (var client = new VirtooairClient(new VirtooairClientOptions { Transport = TransportTests.FastOptions(pub.Endpoint) }))
            {
                client.Start();
                Assert.IsTrue(pub.Accept(), "client did not connect");
                foreach (byte[] m in mutants) pub.Send(ProtocolV1.PoseTopic, m);
                pub.Send(ProtocolV1.PoseTopic, PoseMessages.Pose(123456));
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => client.LatestPose.Peek() != null && client.LatestPose.Peek().Seq == 123456, 5000));
                var st = client.Status;
                Assert.AreEqual(mutants.Count + 1, st.Frames + st.DecodeErrors);
                Assert.AreEqual(1, st.Transport.Connects, "a bad payload must not cost the connection");
                Assert.AreEqual(0, st.Transport.HandlerErrors);
            }
        }
    }
}
