// Test-only msgpack encoder, to build messages the golden vectors do not cover.
using System;
using System.Collections.Generic;
using System.Text;

namespace Virtooair.Tests
{
    public sealed class MsgPackWriter
    {
        readonly List<byte> _b = new List<byte>();

        public byte[] ToArray() { return _b.ToArray(); }

        void Be(ulong v, int n) { for (int i = n - 1; i >= 0; i--) _b.Add((byte)(v >> (8 * i))); }

        public MsgPackWriter Map(int n)
        {
            if (n < 16) _b.Add((byte)(0x80 | n)); else if (n < 65536) { _b.Add(0xde); Be((ulong)n, 2); } else { _b.Add(0xdf); Be((ulong)n, 4); }
            return this;
        }

        public MsgPackWriter Array(int n)
        {
            if (n < 16) _b.Add((byte)(0x90 | n)); else if (n < 65536) { _b.Add(0xdc); Be((ulong)n, 2); } else { _b.Add(0xdd); Be((ulong)n, 4); }
            return this;
        }

        public MsgPackWriter Str(string s) { return StrBytes(Encoding.UTF8.GetBytes(s)); }

        public MsgPackWriter StrBytes(byte[] u)
        {
            if (u.Length < 32) _b.Add((byte)(0xa0 | u.Length));
            else if (u.Length < 256) { _b.Add(0xd9); _b.Add((byte)u.Length); }
            else if (u.Length < 65536) { _b.Add(0xda); Be((ulong)u.Length, 2); }
            else { _b.Add(0xdb); Be((ulong)u.Length, 4); }
            _b.AddRange(u);
            return this;
        }

        public MsgPackWriter Bin(byte[] u)
        {
            if (u.Length < 256) { _b.Add(0xc4); _b.Add((byte)u.Length); }
            else if (u.Length < 65536) { _b.Add(0xc5); Be((ulong)u.Length, 2); }
            else { _b.Add(0xc6); Be((ulong)u.Length, 4); }
            _b.AddRange(u);
            return this;
        }

        public MsgPackWriter UInt(ulong v) { _b.Add(0xcf); Be(v, 8); return this; }
        public MsgPackWriter Int(long v) { _b.Add(0xd3); Be(unchecked((ulong)v), 8); return this; }
        public MsgPackWriter Double(double d) { _b.Add(0xcb); Be(unchecked((ulong)BitConverter.DoubleToInt64Bits(d)), 8); return this; }
        public MsgPackWriter Nil() { _b.Add(0xc0); return this; }
        public MsgPackWriter Bool(bool v) { _b.Add(v ? (byte)0xc3 : (byte)0xc2); return this; }
        public MsgPackWriter Raw(params byte[] bytes) { _b.AddRange(bytes); return this; }
    }

    /// <summary>A valid PoseFrame message with optional replacements, for the tests.</summary>
    public static class PoseMessages
    {
        public static byte[] Quats(float[] q)
        {
            var b = new byte[384];
            for (int i = 0; i < 96; i++)
            {
                uint u = Virtooair.Core.BitsConverter.BitsFromSingle(q[i]);
                b[4 * i] = (byte)u; b[4 * i + 1] = (byte)(u >> 8); b[4 * i + 2] = (byte)(u >> 16); b[4 * i + 3] = (byte)(u >> 24);
            }
            return b;
        }

        public static float[] IdentityQuats()
        {
            var q = new float[96];
            for (int j = 0; j < 24; j++) q[4 * j + 3] = 1;
            return q;
        }

        /// <summary>Encodes a pose; <paramref name="extra"/> writes additional key/value pairs (counted in extraPairs).</summary>
        public static byte[] Pose(ulong seq, long tSample = 1000, string user = "local", float[] quats = null,
            double[] root = null, int extraPairs = 0, Action<MsgPackWriter> extra = null, long tPub = 2000, long tWall = 3000)
        {
            var w = new MsgPackWriter().Map(11 + extraPairs);
            w.Str("v").UInt(1).Str("user").Str(user).Str("seq").UInt(seq).Str("t_sample").Int(tSample)
                .Str("t_pub").Int(tPub).Str("t_wall").Int(tWall);
            root = root ?? new[] { 0.1, 0.956, -0.2 };
            w.Str("root").Array(3).Double(root[0]).Double(root[1]).Double(root[2]);
            w.Str("quats").Bin(Quats(quats ?? IdentityQuats()));
            var src = new byte[24];
            var conf = new byte[24];
            for (int i = 0; i < 24; i++) { src[i] = 2; conf[i] = 255; }
            w.Str("src").Bin(src).Str("conf").Bin(conf).Str("flags").UInt(1);
            if (extra != null) extra(w);
            return w.ToArray();
        }
    }
}
