using System;
using System.Text;
using NUnit.Framework;
using Virtooair.Core;

namespace Virtooair.Tests
{
    /// <summary>Decoder rules beyond the golden vectors (same accept/reject as the Python codec).</summary>
    public class MsgPackTests
    {
        static ProtocolErrorKind Reject(byte[] m)
        {
            return Assert.Throws<ProtocolException>(() => ProtocolV1Decoder.DecodePose(m)).Kind;
        }

        [Test]
        public void BuiltPoseRoundTrips()
        {
            var q = PoseMessages.IdentityQuats();
            q[5] = 0.5f;
            var f = ProtocolV1Decoder.DecodePose(PoseMessages.Pose(7, tSample: -5, user: "alice", quats: q, root: new[] { 1.5, 2, -3 }));
            Assert.AreEqual(7ul, f.Seq);
            Assert.AreEqual(-5L, f.TSample);
            Assert.AreEqual("alice", f.User);
            Assert.AreEqual(0.5f, f.Quats[5]);
            Assert.AreEqual(-3.0, f.Root[2]);
            Assert.AreEqual(JointSource.LearnedIk, ProtocolV1.ToJointSource(f.Src[0]));
            Assert.AreEqual(JointSource.Unknown, ProtocolV1.ToJointSource(200));
            Assert.AreEqual(1f, f.Confidence(3));
            Assert.IsTrue(f.Has(PoseFlags.HmdTracked));
        }

        [Test]
        public void DuplicateKeysLastOneWins()
        {
            var m = PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Str("seq").UInt(99));
            Assert.AreEqual(99ul, ProtocolV1Decoder.DecodePose(m).Seq);
            var bad = PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Str("seq").Str("x"));
            Assert.AreEqual(ProtocolErrorKind.Type, Reject(bad));
        }

        [Test]
        public void DepthLimitCountsLikePython()
        {
            // Top-level map = depth 1; a scalar inside n nested arrays below it has depth n + 2.
            Func<int, byte[]> nested = n => PoseMessages.Pose(1, extraPairs: 1, extra: w =>
            {
                w.Str("future");
                for (int i = 0; i < n; i++) w.Array(1);
                w.UInt(1);
            });
            Assert.DoesNotThrow(() => ProtocolV1Decoder.DecodePose(nested(6)));
            Assert.AreEqual(ProtocolErrorKind.Depth, Reject(nested(7)));
            Assert.AreEqual(ProtocolErrorKind.Depth, Reject(nested(900)));
            Assert.AreEqual(ProtocolErrorKind.Msgpack, Reject(nested(2000))); // beyond any parser's stack
        }

        [Test]
        public void StringsMustBeStrictUtf8()
        {
            var overlong = PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Str("x").StrBytes(new byte[] { 0xc0, 0xaf }));
            Assert.AreEqual(ProtocolErrorKind.Msgpack, Reject(overlong));
            var surrogate = PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Str("x").StrBytes(new byte[] { 0xed, 0xa0, 0x80 }));
            Assert.AreEqual(ProtocolErrorKind.Msgpack, Reject(surrogate));
            var cut = PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Str("x").StrBytes(new byte[] { 0xe2, 0x82 }));
            Assert.AreEqual(ProtocolErrorKind.Msgpack, Reject(cut));
            var ok = PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Str("x").Str("€ 😀"));
            Assert.DoesNotThrow(() => ProtocolV1Decoder.DecodePose(ok));
            byte[] u = Encoding.UTF8.GetBytes("Ünïcödé-😀");
            Assert.IsTrue(Utf8Validator.IsValid(u, 0, u.Length));
            Assert.IsFalse(Utf8Validator.IsValid(u, 0, u.Length - 1));
        }

        [Test]
        public void MapKeysMustBeStringsOrBin()
        {
            var intKey = PoseMessages.Pose(1, extraPairs: 1, extra: w => w.UInt(5).Nil());
            Assert.AreEqual(ProtocolErrorKind.Msgpack, Reject(intKey));
            var binKey = PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Bin(new byte[] { 1 }).Nil());
            Assert.DoesNotThrow(() => ProtocolV1Decoder.DecodePose(binKey));
        }

        [Test]
        public void ExtValuesAndReservedBytesAreRefused()
        {
            var ext = PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Str("x").Raw(0xd4, 0x01, 0x00));
            Assert.AreEqual(ProtocolErrorKind.Msgpack, Reject(ext));
            var reserved = PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Str("x").Raw(0xc1));
            Assert.AreEqual(ProtocolErrorKind.Msgpack, Reject(reserved));
        }

        [Test]
        public void OversizedMessageIsRejectedBeforeParsing()
        {
            var big = new byte[ProtocolV1.MaxMessageBytes + 1];
            Assert.AreEqual(ProtocolErrorKind.Length, Reject(big));
        }

        [Test]
        public void ContainerHeadersLargerThanTheDataAreRefused()
        {
            Assert.AreEqual(ProtocolErrorKind.Msgpack, Reject(new byte[] { 0xdf, 0, 0, 0, 200 }));   // map32 of 200, no data
            Assert.AreEqual(ProtocolErrorKind.Msgpack, Reject(new byte[] { 0xde, 0xff, 0xff }));       // over the entry limit
            Assert.AreEqual(ProtocolErrorKind.Msgpack, Reject(new byte[] { 0xdb, 0xff, 0xff, 0xff, 0xff })); // str32 of 4 GiB
        }

        [Test]
        public void NumericRulesMatchThePythonCodec()
        {
            // root accepts ints and floats, not bools; seq rejects floats; t_* reject uint64 > int64.
            Assert.DoesNotThrow(() => ProtocolV1Decoder.DecodePose(PoseMessages.Pose(1, extraPairs: 1,
                extra: w => w.Str("root").Array(3).Raw(0x01).Raw(0xff).Raw(0xca, 0x3e, 0x80, 0, 0))));
            Assert.AreEqual(-1.0, ProtocolV1Decoder.DecodePose(PoseMessages.Pose(1, extraPairs: 1,
                extra: w => w.Str("root").Array(3).Raw(0x01).Raw(0xff).Raw(0xca, 0x3e, 0x80, 0, 0))).Root[1]);
            Assert.AreEqual(ProtocolErrorKind.Type, Reject(PoseMessages.Pose(1, extraPairs: 1,
                extra: w => w.Str("root").Array(3).Bool(true).Raw(0).Raw(0))));
            Assert.AreEqual(ProtocolErrorKind.Type, Reject(PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Str("seq").Double(1))));
            Assert.AreEqual(ProtocolErrorKind.Type, Reject(PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Str("t_pub").UInt(1ul << 63))));
            Assert.AreEqual(ProtocolErrorKind.Type, Reject(PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Str("v").Bool(true))));
            Assert.AreEqual(ProtocolErrorKind.Version, Reject(PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Str("v").Int(-1))));
        }

        [Test]
        public void TrackersAreValidated()
        {
            Action<MsgPackWriter, int> trackers = (w, n) =>
            {
                w.Str("trk").Map(n);
                for (int i = 0; i < n; i++)
                {
                    w.Str("t" + i).Array(7);
                    for (int k = 0; k < 7; k++) w.Double(k);
                }
            };
            var f = ProtocolV1Decoder.DecodePose(PoseMessages.Pose(1, extraPairs: 1, extra: w => trackers(w, 16)));
            Assert.AreEqual(16, f.Trackers.Count);
            Assert.AreEqual(6.0, f.Trackers["t15"][6]);
            Assert.AreEqual(ProtocolErrorKind.Length, Reject(PoseMessages.Pose(1, extraPairs: 1, extra: w => trackers(w, 17))));
            Assert.AreEqual(ProtocolErrorKind.Type, Reject(PoseMessages.Pose(1, extraPairs: 1, extra: w => w.Str("trk").Nil())));
            Assert.AreEqual(ProtocolErrorKind.Value, Reject(PoseMessages.Pose(1, extraPairs: 1, extra: w =>
            {
                w.Str("trk").Map(1).Str("").Array(7);
                for (int k = 0; k < 7; k++) w.Double(0);
            })));
            Assert.AreEqual(ProtocolErrorKind.Value, Reject(PoseMessages.Pose(1, extraPairs: 1, extra: w =>
            {
                w.Str("trk").Map(1).Str("hip").Array(7);
                for (int k = 0; k < 7; k++) w.Double(k == 3 ? double.PositiveInfinity : 0);
            })));
        }

        [Test]
        public void StatusFramesAreValidated()
        {
            Func<Action<MsgPackWriter>, byte[]> status = stages =>
            {
                var w = new MsgPackWriter().Map(6).Str("v").UInt(1).Str("user").Str("local").Str("seq").UInt(3)
                    .Str("t_pub").Int(1).Str("t_wall").Int(2).Str("stages");
                stages(w);
                return w.ToArray();
            };
            var s = ProtocolV1Decoder.DecodeStatus(status(w => w.Map(1).Str("ik").Map(3).Str("state").Str("running")
                .Str("restarts").UInt(2).Str("pid").UInt(77)));
            Assert.AreEqual("running", s.Stages["ik"].State);
            Assert.AreEqual(77u, s.Stages["ik"].Pid);
            Assert.Throws<ProtocolException>(() => ProtocolV1Decoder.DecodeStatus(status(w => w.Map(1).Str("ik").Map(1).Str("state").UInt(1))));
            Assert.Throws<ProtocolException>(() => ProtocolV1Decoder.DecodeStatus(status(w => w.Map(1).Str("ik").Map(2).Str("state").Str("x").Str("pid").UInt(1))));
            Assert.Throws<ProtocolException>(() => ProtocolV1Decoder.DecodeStatus(status(w => w.Nil())));
            Assert.Throws<ProtocolException>(() => ProtocolV1Decoder.DecodeStatus(status(w =>
            {
                w.Map(33);
                for (int i = 0; i < 33; i++) w.Str("s" + i).Map(3).Str("state").Str("running").Str("restarts").UInt(0).Str("pid").UInt(0);
            })));
        }
    }
}
