using System.Collections.Generic;
using System.IO;
using System.Linq;
using NUnit.Framework;
using Virtooair.Core;

namespace Virtooair.Tests
{
    public class GoldenVectorTests
    {
        static List<object> _index;

        static List<object> Index
        {
            get
            {
                if (_index != null) return _index;
                string dir = ProtoFiles.Dir;
                if (dir == null) return _index = new List<object>();
                var root = (Dictionary<string, object>)MiniJson.Parse(File.ReadAllText(Path.Combine(Path.Combine(dir, "vectors"), "index.json")));
                return _index = (List<object>)root["vectors"];
            }
        }

        static Dictionary<string, object> Vector(string name)
        {
            return Index.Cast<Dictionary<string, object>>().First(v => (string)v["name"] == name);
        }

        public static IEnumerable<string> ValidNames()
        {
            var n = Index.Cast<Dictionary<string, object>>().Where(v => (bool)v["valid"]).Select(v => (string)v["name"]).ToList();
            return n.Count > 0 ? n : new List<string> { "(proto/v1 not found)" };
        }

        public static IEnumerable<string> InvalidNames()
        {
            var n = Index.Cast<Dictionary<string, object>>().Where(v => !(bool)v["valid"]).Select(v => (string)v["name"]).ToList();
            return n.Count > 0 ? n : new List<string> { "(proto/v1 not found)" };
        }

        [Test]
        public void IndexListsEveryFileAndBothKinds()
        {
            string dir = Path.Combine(ProtoFiles.Require(), "vectors");
            var files = Directory.GetFiles(dir, "*.msgpack").Select(Path.GetFileNameWithoutExtension).OrderBy(x => x).ToList();
            var listed = Index.Cast<Dictionary<string, object>>().Select(v => (string)v["name"]).OrderBy(x => x).ToList();
            CollectionAssert.AreEqual(files, listed);
            Assert.That(ValidNames().Count(), Is.GreaterThanOrEqualTo(7));
            Assert.That(InvalidNames().Count(), Is.GreaterThanOrEqualTo(15));
        }

        [TestCaseSource("ValidNames")]
        public void ValidVectorDecodesToExpected(string name)
        {
            byte[] data = File.ReadAllBytes(ProtoFiles.Vector(name));
            var v = Vector(name);
            var exp = (Dictionary<string, object>)v["expected"];
            if ((string)v["topic"] == ProtocolV1.PoseTopic)
            {
                PoseFrame f = ProtocolV1Decoder.DecodePose(data);
                Assert.AreEqual(((JsonNumber)exp["v"]).AsLong, f.Version);
                Assert.AreEqual((string)exp["user"], f.User);
                Assert.AreEqual(((JsonNumber)exp["seq"]).AsULong, f.Seq);
                Assert.AreEqual(((JsonNumber)exp["t_sample"]).AsLong, f.TSample);
                Assert.AreEqual(((JsonNumber)exp["t_pub"]).AsLong, f.TPub);
                Assert.AreEqual(((JsonNumber)exp["t_wall"]).AsLong, f.TWall);
                Assert.AreEqual(((JsonNumber)exp["flags"]).AsULong, (ulong)f.Flags);
                var root = (List<object>)exp["root"];
                for (int i = 0; i < 3; i++) Assert.AreEqual(((JsonNumber)root[i]).AsDouble, f.Root[i], 0.0, "root[" + i + "]");
                var quats = (List<object>)exp["quats"];
                Assert.AreEqual(24, quats.Count);
                for (int j = 0; j < 24; j++)
                {
                    var row = (List<object>)quats[j];
                    for (int k = 0; k < 4; k++)
                        Assert.AreEqual(((JsonNumber)row[k]).AsDouble, (double)f.Quats[4 * j + k], 0.0, "quat " + j + "." + k);
                }
                var src = ((List<object>)exp["src"]).Select(x => (byte)((JsonNumber)x).AsLong).ToArray();
                var conf = ((List<object>)exp["conf"]).Select(x => (byte)((JsonNumber)x).AsLong).ToArray();
                CollectionAssert.AreEqual(src, f.Src);
                CollectionAssert.AreEqual(conf, f.Conf);
                var trk = (Dictionary<string, object>)exp["trk"];
                CollectionAssert.AreEquivalent(trk.Keys, f.Trackers.Keys);
                foreach (var kv in trk)
                {
                    var vals = (List<object>)kv.Value;
                    for (int k = 0; k < 7; k++) Assert.AreEqual(((JsonNumber)vals[k]).AsDouble, f.Trackers[kv.Key][k], 0.0);
                }
            }
            else
            {
                StatusFrame s = ProtocolV1Decoder.DecodeStatus(data);
                Assert.AreEqual((string)exp["user"], s.User);
                Assert.AreEqual(((JsonNumber)exp["seq"]).AsULong, s.Seq);
                Assert.AreEqual(((JsonNumber)exp["t_pub"]).AsLong, s.TPub);
                Assert.AreEqual(((JsonNumber)exp["t_wall"]).AsLong, s.TWall);
                var stages = (Dictionary<string, object>)exp["stages"];
                CollectionAssert.AreEquivalent(stages.Keys, s.Stages.Keys);
                foreach (var kv in stages)
                {
                    var d = (Dictionary<string, object>)kv.Value;
                    Assert.AreEqual((string)d["state"], s.Stages[kv.Key].State);
                    Assert.AreEqual(((JsonNumber)d["restarts"]).AsLong, s.Stages[kv.Key].Restarts);
                    Assert.AreEqual(((JsonNumber)d["pid"]).AsLong, s.Stages[kv.Key].Pid);
                }
            }
        }

        [TestCaseSource("InvalidNames")]
        public void InvalidVectorIsRejectedWithItsErrorClass(string name)
        {
            byte[] data = File.ReadAllBytes(ProtoFiles.Vector(name));
            var v = Vector(name);
            ProtocolException e = (string)v["topic"] == ProtocolV1.PoseTopic
                ? Assert.Throws<ProtocolException>(() => ProtocolV1Decoder.DecodePose(data))
                : Assert.Throws<ProtocolException>(() => ProtocolV1Decoder.DecodeStatus(data));
            Assert.AreEqual((string)v["error"], e.KindName, e.Message);
        }

        [Test]
        public void InvalidVectorsDoNotStopTheReceiveLoop()
        {
            // Every invalid vector, then a good frame, through a real socket: all counted, the good one arrives.
            ProtoFiles.Require();
            using (var pub = new FakeZmtpPublisher())
            using (var client = new VirtooairClient(new VirtooairClientOptions { Transport = TransportTests.FastOptions(pub.Endpoint) }))
            {
                client.Start();
                Assert.IsTrue(pub.Accept(), "client did not connect");
                var bad = InvalidNames().ToList();
                foreach (string n in bad) pub.Send(ProtocolV1.PoseTopic, File.ReadAllBytes(ProtoFiles.Vector(n)));
                pub.Send(ProtocolV1.PoseTopic, File.ReadAllBytes(ProtoFiles.Vector("pose_basic")));
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => client.Status.Frames == 1, 5000), "good frame not received");
                var st = client.Status;
                Assert.AreEqual(bad.Count, st.DecodeErrors);
                Assert.AreEqual(ConnectionState.Connected, st.State);
                Assert.AreEqual(1, st.Transport.Connects);
                Assert.AreEqual(42ul, client.LatestPose.Peek().Seq);
            }
        }
    }
}
