using System;
using System.Collections.Generic;
using System.IO;
using System.Linq;
using NUnit.Framework;
using Virtooair.Core;

namespace Virtooair.Tests
{
    /// <summary>The C# decoder against the Python codec on a corpus of mutated golden vectors (tests/unity/make_corpus.py).</summary>
    public class DifferentialTests
    {
        static byte[] Hex(string h)
        {
            var b = new byte[h.Length / 2];
            for (int i = 0; i < b.Length; i++) b[i] = Convert.ToByte(h.Substring(2 * i, 2), 16);
            return b;
        }

        [Test]
        public void SameVerdictsAndValuesAsThePythonCodec()
        {
            string path = Environment.GetEnvironmentVariable("VIRTOOAIR_CORPUS");
            if (string.IsNullOrEmpty(path)) Assert.Ignore("VIRTOOAIR_CORPUS not set (tests/unity/run.sh generates it)");
            Assert.IsTrue(File.Exists(path), path + " missing");
            var disagreements = new List<string>();
            int n = 0, valid = 0;
            foreach (string line in File.ReadLines(path))
            {
                n++;
                var rec = (Dictionary<string, object>)MiniJson.Parse(line);
                byte[] m = Hex((string)rec["hex"]);
                bool pyValid = (bool)rec["valid"];
                PoseFrame f = null;
                string csError = null;
                try { f = ProtocolV1Decoder.DecodePose(m); }
                catch (ProtocolException e) { csError = e.KindName + ": " + e.Message; }
                if (pyValid != (f != null))
                {
                    disagreements.Add((pyValid ? "python accepts, C# rejects (" + csError + ")" : "python rejects (" + rec["error"] + "), C# accepts") + ": " + rec["hex"]);
                    continue;
                }
                if (f == null) continue;
                valid++;
                var e2 = (Dictionary<string, object>)rec["frame"];
                string diff = Compare(e2, f);
                if (diff != null) disagreements.Add("values differ (" + diff + "): " + rec["hex"]);
            }
            Assert.Greater(n, 1000);
            Assert.Greater(valid, 50, "the corpus should hold accepted mutants too");
            Assert.IsEmpty(disagreements, disagreements.Count + " of " + n + " disagree, first:\n" + string.Join("\n", disagreements.Take(5).ToArray()));
        }

        static string Compare(Dictionary<string, object> e, PoseFrame f)
        {
            if ((string)e["user"] != f.User) return "user";
            if (((JsonNumber)e["seq"]).AsULong != f.Seq) return "seq";
            if (((JsonNumber)e["t_sample"]).AsLong != f.TSample) return "t_sample";
            if (((JsonNumber)e["t_pub"]).AsLong != f.TPub) return "t_pub";
            if (((JsonNumber)e["t_wall"]).AsLong != f.TWall) return "t_wall";
            if (((JsonNumber)e["flags"]).AsULong != f.Flags) return "flags";
            var root = (List<object>)e["root"];
            for (int i = 0; i < 3; i++) if ((string)root[i] != Bits(f.Root[i])) return "root";
            var q = (List<object>)e["quats"];
            for (int i = 0; i < 96; i++) if ((string)q[i] != Bits(f.Quats[i])) return "quats[" + i + "]";
            var src = (List<object>)e["src"];
            var conf = (List<object>)e["conf"];
            for (int i = 0; i < 24; i++)
                if (((JsonNumber)src[i]).AsLong != f.Src[i] || ((JsonNumber)conf[i]).AsLong != f.Conf[i]) return "src/conf";
            var trk = (Dictionary<string, object>)e["trk"];
            if (trk.Count != f.Trackers.Count) return "trk count";
            foreach (var kv in trk)
            {
                double[] v;
                if (!f.Trackers.TryGetValue(kv.Key, out v)) return "trk key " + kv.Key;
                var ev = (List<object>)kv.Value;
                for (int k = 0; k < 7; k++) if ((string)ev[k] != Bits(v[k])) return "trk " + kv.Key;
            }
            return null;
        }

        static string Bits(double d)
        {
            return ((ulong)BitConverter.DoubleToInt64Bits(d)).ToString("x16");
        }

        static string Bits(float f)
        {
            return BitsConverter.BitsFromSingle(f).ToString("x8");
        }
    }
}
