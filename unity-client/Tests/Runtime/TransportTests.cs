using System;
using System.Diagnostics;
using System.Net;
using System.Net.Sockets;
using System.Text;
using System.Threading;
using NUnit.Framework;
using Virtooair.Core;

namespace Virtooair.Tests
{
    /// <summary>The ZMTP client against a scripted peer; every wait is bounded.</summary>
    [Timeout(30000)]
    public class TransportTests
    {
        public static ZmtpSubscriberOptions FastOptions(string endpoint)
        {
            return new ZmtpSubscriberOptions
            {
                Endpoint = endpoint, ReconnectMinMs = 20, ReconnectMaxMs = 200, ConnectTimeoutMs = 1000,
                ReceiveTimeoutMs = 3000, HeartbeatIntervalMs = 0,
            };
        }

        static VirtooairClient Client(FakeZmtpPublisher pub, Action<ZmtpSubscriberOptions> tweak = null)
        {
            var o = FastOptions(pub.Endpoint);
            if (tweak != null) tweak(o);
            var c = new VirtooairClient(new VirtooairClientOptions { Transport = o });
            c.Start();
            return c;
        }

        [Test]
        public void SubscribesWithCommandsOnZmtp31AndMessagesOnZmtp30()
        {
            foreach (byte minor in new byte[] { 1, 0 })
                using (var pub = new FakeZmtpPublisher { Minor = minor })
                using (var c = Client(pub))
                {
                    Assert.IsTrue(pub.Accept(), "handshake with a ZMTP 3." + minor + " peer");
                    CollectionAssert.AreEquivalent(new[] { "pose.v1", "status.v1" }, pub.Subscriptions);
                    pub.Send("pose.v1", PoseMessages.Pose(5));
                    Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => c.Status.Frames == 1, 5000));
                    Assert.AreEqual(ConnectionState.Connected, c.Status.State);
                }
        }

        [Test]
        public void TopicsMatchExactlyNotByPrefix()
        {
            using (var pub = new FakeZmtpPublisher())
            using (var c = Client(pub))
            {
                Assert.IsTrue(pub.Accept());
                pub.Send("pose.v10", PoseMessages.Pose(1));
                pub.Send("pose.v1x", PoseMessages.Pose(2));
                pub.Send("pose.v", PoseMessages.Pose(3));
                pub.Send("pose.v1", PoseMessages.Pose(4));
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => c.Status.Frames == 1, 5000));
                Assert.AreEqual(4ul, c.LatestPose.Peek().Seq);
                Assert.AreEqual(3, c.Status.Transport.TopicMismatches);
            }
        }

        [Test]
        public void PingIsAnsweredWithPongCarryingTheContext()
        {
            using (var pub = new FakeZmtpPublisher())
            using (var c = Client(pub))
            {
                Assert.IsTrue(pub.Accept());
                pub.SendPing(new byte[] { 0xab, 0xcd });
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => pub.Commands.Length > 0, 5000), "no PONG");
                Assert.AreEqual("PONG:AB-CD", pub.Commands[0]);
                Assert.AreEqual(1, c.Status.Transport.PingsAnswered);
            }
        }

        [Test]
        public void ClientSendsHeartbeatPings()
        {
            using (var pub = new FakeZmtpPublisher())
            using (var c = Client(pub, o => o.HeartbeatIntervalMs = 50))
            {
                Assert.IsTrue(pub.Accept());
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => Array.Exists(pub.Commands, x => x.StartsWith("PING:")), 5000));
            }
        }

        [Test]
        public void OversizedAndMalformedMessagesAreDroppedAndTheConnectionKept()
        {
            using (var pub = new FakeZmtpPublisher())
            using (var c = Client(pub))
            {
                Assert.IsTrue(pub.Accept());
                pub.Send("pose.v1", new byte[ProtocolV1.MaxMessageBytes + 1000]);      // over the frame limit
                pub.SendRaw(Zmtp.Frame(0, Encoding.ASCII.GetBytes("pose.v1")));           // topic without payload
                pub.SendRaw(Zmtp.Frame(Zmtp.FlagMore, Encoding.ASCII.GetBytes("pose.v1"))); // three frames
                pub.SendRaw(Zmtp.Frame(Zmtp.FlagMore, PoseMessages.Pose(1)));
                pub.SendRaw(Zmtp.Frame(0, new byte[] { 1 }));
                pub.Send("status.v1", new byte[] { 0x81 });                                // truncated payload
                pub.Send("pose.v1", PoseMessages.Pose(9));
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => c.Status.Frames == 1, 5000));
                var st = c.Status;
                Assert.AreEqual(9ul, c.LatestPose.Peek().Seq);
                Assert.AreEqual(1, st.Transport.Oversized);
                Assert.AreEqual(2, st.Transport.Malformed);
                Assert.AreEqual(1, st.DecodeErrors);
                Assert.AreEqual(1, st.Transport.Connects);
            }
        }

        [Test]
        public void ProtocolViolationsReconnect()
        {
            using (var pub = new FakeZmtpPublisher())
            using (var c = Client(pub))
            {
                Assert.IsTrue(pub.Accept());
                pub.SendRaw(new byte[] { 0xf0, 0x01, 0x00 }); // reserved flag bits
                Assert.IsTrue(pub.Accept(), "client did not reconnect after a bad frame");
                StringAssert.Contains("reserved", c.Status.LastDisconnectReason ?? "");
                pub.SendRaw(new byte[] { 0x02, 0x7f, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff }); // 2^63-byte frame
                Assert.IsTrue(pub.Accept(), "client did not reconnect after an absurd frame size");
                pub.Send("pose.v1", PoseMessages.Pose(3));
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => c.Status.Frames == 1, 5000));
                Assert.AreEqual(3, c.Status.Transport.Connects);
            }
        }

        [Test]
        public void WrongPeerSocketTypeIsRefused()
        {
            using (var pub = new FakeZmtpPublisher { SocketType = "REP" })
            using (var c = Client(pub))
            {
                Assert.IsTrue(pub.Accept(waitForSubscriptions: false));
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => (c.Status.LastError ?? "").Contains("REP"), 5000), c.Status.LastError);
                Assert.AreEqual(0, c.Status.Transport.Connects);
            }
        }

        [Test]
        public void SilentPeerTriggersReceiveTimeoutAndReconnect()
        {
            var sw = Stopwatch.StartNew();      // before the first connection: the timeout runs after it
            using (var pub = new FakeZmtpPublisher())
            using (var c = Client(pub, o => o.ReceiveTimeoutMs = 300))
            {
                Assert.IsTrue(pub.Accept());
                Assert.IsTrue(pub.Accept(5000), "no reconnect after the receive timeout");
                Assert.That(sw.ElapsedMilliseconds, Is.GreaterThanOrEqualTo(290));
                Assert.That(c.Status.Transport.Disconnects, Is.GreaterThanOrEqualTo(1));
            }
        }

        [Test]
        public void ReconnectsAfterThePublisherRestarts()
        {
            int port;
            using (var pub = new FakeZmtpPublisher())
            {
                port = pub.Port;
                using (var c = new VirtooairClient(new VirtooairClientOptions { Transport = FastOptions(pub.Endpoint) }))
                {
                    c.Start();
                    Assert.IsTrue(pub.Accept());
                    pub.Send("pose.v1", PoseMessages.Pose(100));
                    Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => c.Status.Frames == 1, 5000));
                    pub.Dispose();
                    Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => c.Status.State != ConnectionState.Connected, 5000));
                    Thread.Sleep(300); // a few refused attempts with backoff
                    using (var pub2 = new FakeZmtpPublisher(port))
                    {
                        Assert.IsTrue(pub2.Accept(5000), "client did not come back");
                        pub2.Send("pose.v1", PoseMessages.Pose(0)); // a restarted daemon counts from 0
                        Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => c.Status.Frames == 2, 5000));
                        Assert.AreEqual(1, c.Status.SeqRestarts);
                        Assert.AreEqual(2, c.Status.Transport.Connects);
                    }
                }
            }
        }

        [Test]
        public void SeqGapsAreCounted()
        {
            using (var pub = new FakeZmtpPublisher())
            using (var c = Client(pub))
            {
                Assert.IsTrue(pub.Accept());
                foreach (ulong s in new ulong[] { 10, 11, 14, 15, 20 }) pub.Send("pose.v1", PoseMessages.Pose(s));
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => c.Status.Frames == 5, 5000));
                Assert.AreEqual(2, c.Status.SeqGaps);
                Assert.AreEqual(6, c.Status.DroppedFrames);
            }
        }

        [Test]
        public void UserFilterDropsOtherUsers()
        {
            using (var pub = new FakeZmtpPublisher())
            {
                var o = new VirtooairClientOptions { Transport = FastOptions(pub.Endpoint), User = "bob" };
                using (var c = new VirtooairClient(o))
                {
                    c.Start();
                    Assert.IsTrue(pub.Accept());
                    pub.Send("pose.v1", PoseMessages.Pose(1, user: "alice"));
                    pub.Send("pose.v1", PoseMessages.Pose(2, user: "bob"));
                    Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => c.Status.Frames == 1, 5000));
                    Assert.AreEqual("bob", c.LatestPose.Peek().User);
                    Assert.AreEqual(1, c.Status.OtherUsers);
                }
            }
        }

        [Test]
        public void OneConnectionServesSeveralUsers()
        {
            using (var pub = new FakeZmtpPublisher())
            using (var c = Client(pub))
            {
                PoseStream alice = c.AddStream("alice", true), bob = c.AddStream("bob", false);
                Assert.IsTrue(pub.Accept());
                for (ulong i = 1; i <= 6; i++)
                    pub.Send("pose.v1", PoseMessages.Pose(i, tSample: 1000 * (long)i, user: i % 2 == 0 ? "bob" : "alice", root: new[] { (double)i, 0.9, 0 }));
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => alice.Frames == 3 && bob.Frames == 3, 5000));
                PoseFrame f;
                long seen = 0;
                Assert.IsTrue(bob.Latest.TryTakeNewer(ref seen, out f));
                Assert.AreEqual("bob", f.User);
                Assert.AreEqual(6.0, f.Root[0]);
                Assert.AreEqual(3, alice.Interpolation.Count);
                Assert.AreEqual(6, c.Status.Frames, "the client's own stream takes every user");
                c.RemoveStream(alice);
                pub.Send("pose.v1", PoseMessages.Pose(7, tSample: 7000, user: "alice"));
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => c.Status.Frames == 7, 5000));
                Assert.AreEqual(3, alice.Frames, "a removed stream gets nothing");
                Assert.IsFalse(pub.Accept(200, false), "no second connection");
            }
        }

        [Test]
        public void HeartbeatsKeepAShortTimeoutLinkAliveWithoutData()
        {
            // The daemon's status.v1 comes once a second; with a 600 ms receive timeout, PINGs once a second
            // would let the link time out between them.
            using (var pub = new FakeZmtpPublisher { AnswerPings = true })
            using (var c = Client(pub, o => { o.ReceiveTimeoutMs = 600; o.HeartbeatIntervalMs = 1000; }))
            {
                Assert.IsTrue(pub.Accept());
                Thread.Sleep(1500);
                Assert.AreEqual(ConnectionState.Connected, c.Status.State, c.Status.LastError);
                Assert.AreEqual(0, c.Status.Transport.Disconnects, c.Status.LastDisconnectReason);
                Assert.GreaterOrEqual(c.Status.Transport.PongsReceived, 3);
            }
            Assert.AreEqual(200, ZmtpSubscriber.EffectiveHeartbeatMs(new ZmtpSubscriberOptions { ReceiveTimeoutMs = 600, HeartbeatIntervalMs = 1000 }));
            Assert.AreEqual(1000, ZmtpSubscriber.EffectiveHeartbeatMs(new ZmtpSubscriberOptions { ReceiveTimeoutMs = 0, HeartbeatIntervalMs = 1000 }));
            Assert.AreEqual(0, ZmtpSubscriber.EffectiveHeartbeatMs(new ZmtpSubscriberOptions { ReceiveTimeoutMs = 600, HeartbeatIntervalMs = 0 }));
        }

        // "Prompt" without a stopwatch threshold that a loaded machine could break: every wait
        // the worker could be in (receive, connect, reconnect backoff) is set to 60 s, and Stop must
        // end the worker well inside that (its 30 s join, before the socket-close fallback fires).
        const int LongWaitMs = 60000, StopJoinMs = 30000;

        static void AssertStopsWithoutWaitingOut(VirtooairClient c)
        {
            var sw = Stopwatch.StartNew();
            Assert.IsTrue(c.Stop(StopJoinMs));
            Assert.Less(sw.ElapsedMilliseconds, StopJoinMs, "Stop waited out a timeout instead of waking the worker");
            Assert.AreEqual(ConnectionState.Stopped, c.Status.State);
        }

        [Test]
        public void StopIsPromptWhileConnectedConnectingAndBackingOff()
        {
            using (var pub = new FakeZmtpPublisher())
            {
                var c = Client(pub, o => o.ReceiveTimeoutMs = LongWaitMs);
                Assert.IsTrue(pub.Accept());
                AssertStopsWithoutWaitingOut(c);
            }
            // A listener that never accepts: the connect is pending in the kernel backlog / handshake.
            var l = new TcpListener(IPAddress.Loopback, 0);
            l.Start(0);
            try
            {
                var o = FastOptions("tcp://127.0.0.1:" + ((IPEndPoint)l.LocalEndpoint).Port);
                o.ReceiveTimeoutMs = LongWaitMs;
                o.ConnectTimeoutMs = LongWaitMs;
                var c = new VirtooairClient(new VirtooairClientOptions { Transport = o });
                c.Start();
                Thread.Sleep(100);
                AssertStopsWithoutWaitingOut(c);
            }
            finally { l.Stop(); }
            // Nothing listening: refused connects with backoff.
            var free = new TcpListener(IPAddress.Loopback, 0);
            free.Start();
            int port = ((IPEndPoint)free.LocalEndpoint).Port;
            free.Stop();
            var o3 = FastOptions("tcp://127.0.0.1:" + port);
            o3.ReconnectMinMs = LongWaitMs;
            o3.ReconnectMaxMs = LongWaitMs;
            var c3 = new VirtooairClient(new VirtooairClientOptions { Transport = o3 });
            c3.Start();
            Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => (c3.Status.LastError ?? "").Contains("refused"), 5000), c3.Status.LastError);
            AssertStopsWithoutWaitingOut(c3);
        }

        [Test]
        public void StopAllStopsEveryClient()
        {
            using (var pub = new FakeZmtpPublisher())
            {
                var a = Client(pub);
                var b = Client(pub);
                ZmtpSubscriber.StopAll();
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => a.Status.State == ConnectionState.Stopped && b.Status.State == ConnectionState.Stopped, 3000));
            }
        }

        [Test]
        public void BadAddressesAreReportedNotThrown()
        {
            var o = FastOptions("udp://127.0.0.1:5556");
            using (var c = new VirtooairClient(new VirtooairClientOptions { Transport = o }))
            {
                c.Start();
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => (c.Status.LastError ?? "").Contains("tcp://"), 3000), c.Status.LastError);
            }
        }
    }
}
