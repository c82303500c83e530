using System.Collections.Generic;
using NUnit.Framework;
using Virtooair.Core;

namespace Virtooair.Tests
{
    /// <summary>The C# client against real libzmq (pyzmq PUB publishing proto v1 with the daemon's encoder).</summary>
    [Timeout(60000)]
    public class LibzmqIntegrationTests
    {
        [Test]
        public void ReceivesIncreasingFramesThenReconnectsAfterPublisherRestart()
        {
            string py = PublisherProcess.Python;
            Assert.IsNotNull(py);
            int port = PublisherProcess.FreePort();
            var seqs = new List<ulong>();
            var o = new VirtooairClientOptions
            {
                Transport = new ZmtpSubscriberOptions
                {
                    Endpoint = "tcp://127.0.0.1:" + port, ReconnectMinMs = 20, ReconnectMaxMs = 300,
                    ReceiveTimeoutMs = 2000, HeartbeatIntervalMs = 100,
                },
            };
            using (var client = new VirtooairClient(o))
            {
                client.OnPoseReceived = f => { lock (seqs) seqs.Add(f.Seq); };
                client.Start(); // before the publisher exists: must keep retrying
                using (new PublisherProcess(port, "--rate 250 --seconds 40 --noise"))
                {
                    Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => client.Status.Frames >= 400 && client.Status.StatusFrames >= 1, 20000),
                        "only " + client.Status.Frames + " frames; " + client.Status.LastError);
                }
                ulong[] first;
                lock (seqs) first = seqs.ToArray();
                Assert.GreaterOrEqual(first.Length, 100);
                for (int i = 1; i < first.Length; i++) Assert.Greater(first[i], first[i - 1], "seq must increase");
                ClientStatus s1 = client.Status;
                Assert.Greater(s1.Transport.TopicMismatches, 0, "pose.v10 must reach the client (prefix match) and be dropped");
                Assert.Greater(s1.DecodeErrors, 0, "the bad payloads must be counted");
                Assert.Greater(s1.Transport.PongsReceived, 0, "libzmq answers our PINGs");
                Assert.Greater(s1.StatusFrames, 0, "status.v1 frames");
                Assert.AreEqual(0, s1.Transport.HandlerErrors);
                Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => client.Status.State != ConnectionState.Connected, 5000),
                    "killing the publisher must be noticed");

                int before;
                lock (seqs) before = seqs.Count;
                using (new PublisherProcess(port, "--rate 250 --seconds 40"))
                {
                    Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => { lock (seqs) return seqs.Count >= before + 100; }, 20000),
                        "no frames after the publisher restarted; " + client.Status.LastError);
                }
                ClientStatus s2 = client.Status;
                Assert.GreaterOrEqual(s2.Transport.Connects, 2);
                Assert.GreaterOrEqual(s2.SeqRestarts, 1, "the restarted publisher counts from 0 again");
                ulong[] second;
                lock (seqs) second = seqs.GetRange(before, seqs.Count - before).ToArray();
                for (int i = 1; i < second.Length; i++) Assert.Greater(second[i], second[i - 1]);
                Assert.IsTrue(client.Stop(2000));
            }
        }
    }
}
