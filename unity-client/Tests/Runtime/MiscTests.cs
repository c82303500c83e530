using System;
using System.Linq;
using System.Threading;
using NUnit.Framework;
using Virtooair.Core;

namespace Virtooair.Tests
{
    public class MiscTests
    {
        [Test]
        public void BackoffGrowsIsCappedAndResets()
        {
            var b = new ReconnectBackoff(100, 2000, 1);
            int prev = 0;
            for (int i = 0; i < 5; i++)
            {
                int d = b.NextDelayMs();
                double nominal = Math.Min(2000, 100 * Math.Pow(2, i));
                Assert.That(d, Is.InRange((int)(nominal * 0.8) - 1, (int)(nominal * 1.2) + 1));
                Assert.Greater(d, prev * 0.6);
                prev = d;
            }
            for (int i = 0; i < 50; i++) Assert.LessOrEqual(b.NextDelayMs(), 2000);
            b.Reset();
            Assert.LessOrEqual(b.NextDelayMs(), 120);
        }

        [TestCase("tcp://127.0.0.1:5556", "127.0.0.1", 5556)]
        [TestCase("  tcp://daemon.local:1 ", "daemon.local", 1)]
        [TestCase("tcp://[::1]:65535", "::1", 65535)]
        public void EndpointsParse(string s, string host, int port)
        {
            TcpEndpoint ep;
            string err;
            Assert.IsTrue(TcpEndpoint.TryParse(s, out ep, out err), err);
            Assert.AreEqual(host, ep.Host);
            Assert.AreEqual(port, ep.Port);
        }

        [TestCase("")]
        [TestCase("127.0.0.1:5556")]
        [TestCase("tcp://127.0.0.1")]
        [TestCase("tcp://127.0.0.1:0")]
        [TestCase("tcp://127.0.0.1:70000")]
        [TestCase("tcp://*:5556")]
        [TestCase("tcp://:5556")]
        [TestCase("tcp://host:-1")]
        public void BadEndpointsAreExplained(string s)
        {
            TcpEndpoint ep;
            string err;
            Assert.IsFalse(TcpEndpoint.TryParse(s, out ep, out err));
            Assert.IsNotNull(err);
        }

        [Test]
        public void LatestFrameSlotHandsOverOnlyNewerFrames()
        {
            var slot = new LatestFrameSlot<PoseFrame>();
            long seen = 0;
            PoseFrame f;
            Assert.IsFalse(slot.TryTakeNewer(ref seen, out f));
            slot.Publish(new PoseFrame { Seq = 1 });
            slot.Publish(new PoseFrame { Seq = 2 });
            Assert.IsTrue(slot.TryTakeNewer(ref seen, out f));
            Assert.AreEqual(2ul, f.Seq);
            Assert.IsFalse(slot.TryTakeNewer(ref seen, out f));
        }

        [Test]
        public void LatestFrameSlotUnderConcurrency()
        {
            var slot = new LatestFrameSlot<PoseFrame>();
            const int N = 200000;
            var writer = new Thread(() => { for (int i = 1; i <= N; i++) slot.Publish(new PoseFrame { Seq = (ulong)i }); });
            writer.Start();
            long seen = 0;
            ulong last = 0;
            var deadline = DateTime.UtcNow.AddSeconds(10);
            while (last < N && DateTime.UtcNow < deadline)
            {
                PoseFrame f;
                if (slot.TryTakeNewer(ref seen, out f))
                {
                    Assert.Greater(f.Seq, last, "frames never go backwards");
                    last = f.Seq;
                }
            }
            Assert.IsTrue(writer.Join(5000));
            Assert.AreEqual((ulong)N, last);
        }

        [Test]
        public void GreetingAndFramingFollowZmtp31()
        {
            byte[] g = Zmtp.Greeting();
            Assert.AreEqual(64, g.Length);
            Assert.AreEqual(0xff, g[0]);
            Assert.AreEqual(0x7f, g[9]);
            Assert.AreEqual(3, g[10]);
            Assert.AreEqual(1, g[11]);
            Assert.AreEqual("NULL", System.Text.Encoding.ASCII.GetString(g, 12, 4));
            Assert.AreEqual(1, Zmtp.ParseGreeting(g));
            var bad = (byte[])g.Clone();
            bad[10] = 2;
            Assert.Throws<ZmtpException>(() => Zmtp.ParseGreeting(bad));
            bad = (byte[])g.Clone();
            bad[12] = (byte)'C';
            Assert.Throws<ZmtpException>(() => Zmtp.ParseGreeting(bad));
            byte[] small = Zmtp.Frame(Zmtp.FlagMore, new byte[255]);
            Assert.AreEqual(new byte[] { 0x01, 0xff }, new[] { small[0], small[1] });
            byte[] big = Zmtp.Frame(0, new byte[256]);
            CollectionAssert.AreEqual(new byte[] { 0x02, 0, 0, 0, 0, 0, 0, 1, 0 }, big.Take(9).ToArray());
            byte[] ready = Zmtp.ReadyCommand("SUB");
            int off;
            byte[] body = new byte[ready.Length - 2];
            Array.Copy(ready, 2, body, 0, body.Length);
            Assert.AreEqual("READY", Zmtp.CommandName(body, body.Length, out off));
            Assert.AreEqual("SUB", System.Text.Encoding.ASCII.GetString(Zmtp.ParseMetadata(body, off, body.Length)["socket-type"]));
            Assert.Throws<ZmtpException>(() => Zmtp.ParseMetadata(new byte[] { 5, (byte)'a' }, 0, 2));
            Assert.Throws<ZmtpException>(() => Zmtp.CommandName(new byte[] { 9, (byte)'P' }, 2, out off));
        }
    }
}
