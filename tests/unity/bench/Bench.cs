// Publish → decoded latency of the C# client: subscribes to a proto v1 publisher, and for each
// PoseFrame takes (local wall clock right after decoding) − t_wall (the publisher's wall clock
// read at t_pub). Same host, so both clocks are the same CLOCK_REALTIME. Also times
// ProtocolV1Decoder.DecodePose alone. Writes one JSON object to --out.
using System;
using System.Collections.Generic;
using System.Diagnostics;
using System.Globalization;
using System.IO;
using System.Linq;
using System.Text;
using System.Threading;
using Virtooair.Core;

static class Bench
{
    static int Main(string[] args)
    {
        string endpoint = null, outPath = null, vector = null;
        int frames = 2000, warmup = 200, timeoutS = 60;
        for (int i = 0; i + 1 < args.Length; i += 2)
        {
            switch (args[i])
            {
                case "--endpoint": endpoint = args[i + 1]; break;
                case "--out": outPath = args[i + 1]; break;
                case "--frames": frames = int.Parse(args[i + 1], CultureInfo.InvariantCulture); break;
                case "--warmup": warmup = int.Parse(args[i + 1], CultureInfo.InvariantCulture); break;
                case "--timeout": timeoutS = int.Parse(args[i + 1], CultureInfo.InvariantCulture); break;
                case "--vector": vector = args[i + 1]; break;
                default: Console.Error.WriteLine("unknown argument " + args[i]); return 2;
            }
        }
        if (endpoint == null || outPath == null || vector == null)
        {
            Console.Error.WriteLine("usage: bench.exe --endpoint tcp://HOST:PORT --out FILE.json --vector pose_basic.msgpack [--frames N] [--warmup N] [--timeout S]");
            return 2;
        }

        double decodeUs = DecodeMicros(File.ReadAllBytes(vector));

        var lat = new List<double>(frames + warmup);
        var local = new List<double>(frames + warmup); // socket read -> decoded: the client's own share
        var done = new ManualResetEvent(false);
        ulong firstSeq = 0, lastSeq = 0;
        int seen = 0;
        var client = new VirtooairClient(new VirtooairClientOptions
        {
            Transport = new ZmtpSubscriberOptions { Endpoint = endpoint, ReconnectMinMs = 20, ReconnectMaxMs = 200 },
        });
        client.OnPoseReceived = f =>
        {
            long now = MonoClock.WallNowNs();
            long mono = MonoClock.NowNs();
            if (seen == 0) firstSeq = f.Seq;
            lastSeq = f.Seq;
            seen++;
            if (seen > warmup && lat.Count < frames)
            {
                lat.Add((now - f.TWall) / 1e6);
                local.Add((mono - client.LastSocketReadNs) / 1e6);
                if (lat.Count == frames) done.Set();
            }
        };
        client.Start();
        bool ok = done.WaitOne(timeoutS * 1000);
        ClientStatus st = client.Status;
        client.Stop(2000);
        if (!ok)
        {
            Console.Error.WriteLine("bench: only " + lat.Count + " of " + frames + " frames in " + timeoutS + " s (" + st.LastError + ")");
            return 1;
        }
        lat.Sort();
        local.Sort();
        long received = seen;
        long expected = (long)(lastSeq - firstSeq + 1);
        var sb = new StringBuilder();
        sb.Append("{");
        sb.Append(Kv("n", lat.Count)).Append(",");
        sb.Append(Kv("p50_ms", Pct(lat, 50))).Append(",");
        sb.Append(Kv("p90_ms", Pct(lat, 90))).Append(",");
        sb.Append(Kv("p99_ms", Pct(lat, 99))).Append(",");
        sb.Append(Kv("max_ms", lat[lat.Count - 1])).Append(",");
        sb.Append(Kv("mean_ms", lat.Average())).Append(",");
        sb.Append(Kv("lost_frames", expected - received)).Append(",");
        sb.Append(Kv("decode_us_median", decodeUs)).Append(",");
        sb.Append(Kv("read_to_decoded_p50_ms", Pct(local, 50))).Append(",");
        sb.Append(Kv("read_to_decoded_p99_ms", Pct(local, 99))).Append(",");
        sb.Append("\"runtime\":\"mono " + Environment.Version + "\"");
        sb.Append("}");
        File.WriteAllText(outPath, sb.ToString() + "\n");
        return 0;
    }

    static double DecodeMicros(byte[] msg)
    {
        var f = new PoseFrame();
        for (int i = 0; i < 2000; i++) ProtocolV1Decoder.DecodePose(msg, 0, msg.Length, f); // JIT warm-up
        var runs = new List<double>();
        var sw = new Stopwatch();
        for (int r = 0; r < 15; r++)
        {
            sw.Restart();
            for (int i = 0; i < 2000; i++) ProtocolV1Decoder.DecodePose(msg, 0, msg.Length, f);
            runs.Add(sw.Elapsed.TotalMilliseconds * 1000 / 2000);
        }
        runs.Sort();
        return runs[runs.Count / 2];
    }

    static double Pct(List<double> sorted, double p)
    {
        int k = (int)Math.Ceiling(p / 100 * sorted.Count) - 1; // nearest rank
        return sorted[Math.Max(0, Math.Min(sorted.Count - 1, k))];
    }

    static string Kv(string k, double v)
    {
        return "\"" + k + "\":" + v.ToString("R", CultureInfo.InvariantCulture);
    }
}
