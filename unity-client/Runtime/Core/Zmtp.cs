// ZMTP 3.x wire pieces (rfc.zeromq.org/spec/23, NULL mechanism): greeting, frame headers,
// commands and metadata. Pure functions over byte arrays so they can be tested alone.
using System;
using System.Collections.Generic;
using System.Text;

namespace Virtooair.Core
{
    public sealed class ZmtpException : Exception
    {
        public ZmtpException(string message) : base(message) { }
    }

    public static class Zmtp
    {
        public const int GreetingSize = 64;
        public const byte FlagMore = 0x01;
        public const byte FlagLong = 0x02;
        public const byte FlagCommand = 0x04;
        /// <summary>Largest command body we accept (READY metadata, PING, ERROR are far smaller).</summary>
        public const int MaxCommandBytes = 4096;

        /// <summary>Our greeting: signature, version 3.1, mechanism NULL, as-server 0, filler.</summary>
        public static byte[] Greeting()
        {
            var g = new byte[GreetingSize];
            g[0] = 0xff;
            g[9] = 0x7f;
            g[10] = 3;
            g[11] = 1;
            byte[] mech = Encoding.ASCII.GetBytes("NULL");
            Buffer.BlockCopy(mech, 0, g, 12, mech.Length);
            return g;
        }

        /// <summary>Checks the peer's greeting; returns its minor version (0 for ZMTP 3.0).</summary>
        public static int ParseGreeting(byte[] g)
        {
            if (g[0] != 0xff || (g[9] & 0x01) != 0x01) throw new ZmtpException("peer is not a ZMTP endpoint (bad signature)");
            if (g[10] < 3) throw new ZmtpException("peer speaks ZMTP " + g[10] + ".x; version 3 or later is required");
            if (g[12] != (byte)'N' || g[13] != (byte)'U' || g[14] != (byte)'L' || g[15] != (byte)'L' || g[16] != 0)
                throw new ZmtpException("peer requires a security mechanism other than NULL (CURVE/PLAIN are not supported)");
            return g[10] > 3 ? 255 : g[11];
        }

        /// <summary>Writes a frame header into <paramref name="dst"/>; returns its length (2 or 9).</summary>
        public static int WriteFrameHeader(byte[] dst, int off, byte flags, long size)
        {
            if (size > 255)
            {
                dst[off] = (byte)(flags | FlagLong);
                for (int i = 0; i < 8; i++) dst[off + 1 + i] = (byte)(size >> (56 - 8 * i));
                return 9;
            }
            dst[off] = flags;
            dst[off + 1] = (byte)size;
            return 2;
        }

        public static byte[] Frame(byte flags, byte[] body)
        {
            var hdr = new byte[9];
            int h = WriteFrameHeader(hdr, 0, flags, body.Length);
            var f = new byte[h + body.Length];
            Buffer.BlockCopy(hdr, 0, f, 0, h);
            Buffer.BlockCopy(body, 0, f, h, body.Length);
            return f;
        }

        /// <summary>Command body: name-size, name, data.</summary>
        public static byte[] CommandBody(string name, byte[] data)
        {
            byte[] n = Encoding.ASCII.GetBytes(name);
            var b = new byte[1 + n.Length + data.Length];
            b[0] = (byte)n.Length;
            Buffer.BlockCopy(n, 0, b, 1, n.Length);
            Buffer.BlockCopy(data, 0, b, 1 + n.Length, data.Length);
            return b;
        }

        public static byte[] ReadyCommand(string socketType)
        {
            return Frame(FlagCommand, CommandBody("READY", Metadata(new KeyValuePair<string, byte[]>(
                "Socket-Type", Encoding.ASCII.GetBytes(socketType)))));
        }

        public static byte[] Metadata(params KeyValuePair<string, byte[]>[] props)
        {
            var o = new List<byte>();
            foreach (var p in props)
            {
                byte[] n = Encoding.ASCII.GetBytes(p.Key);
                o.Add((byte)n.Length);
                o.AddRange(n);
                int len = p.Value.Length;
                o.Add((byte)(len >> 24)); o.Add((byte)(len >> 16)); o.Add((byte)(len >> 8)); o.Add((byte)len);
                o.AddRange(p.Value);
            }
            return o.ToArray();
        }

        /// <summary>Splits a command body into name and data offset; throws on a malformed one.</summary>
        public static string CommandName(byte[] body, int len, out int dataOff)
        {
            if (len < 1 || body[0] == 0 || 1 + body[0] > len) throw new ZmtpException("malformed command");
            for (int i = 1; i <= body[0]; i++)
                if (body[i] < 0x20 || body[i] > 0x7e) throw new ZmtpException("malformed command name");
            dataOff = 1 + body[0];
            return Encoding.ASCII.GetString(body, 1, body[0]);
        }

        /// <summary>Parses READY metadata (property names are case-insensitive).</summary>
        public static Dictionary<string, byte[]> ParseMetadata(byte[] b, int off, int end)
        {
            var d = new Dictionary<string, byte[]>(StringComparer.OrdinalIgnoreCase);
            while (off < end)
            {
                int nlen = b[off];
                if (nlen == 0 || off + 1 + nlen + 4 > end) throw new ZmtpException("malformed READY metadata");
                string name = Encoding.ASCII.GetString(b, off + 1, nlen);
                off += 1 + nlen;
                long vlen = ((long)b[off] << 24) | ((long)b[off + 1] << 16) | ((long)b[off + 2] << 8) | b[off + 3];
                off += 4;
                if (vlen > end - off) throw new ZmtpException("malformed READY metadata value");
                var v = new byte[vlen];
                Buffer.BlockCopy(b, off, v, 0, (int)vlen);
                d[name] = v;
                off += (int)vlen;
            }
            return d;
        }

        /// <summary>A SUB may talk to PUB or XPUB only (spec 23, socket compatibility).</summary>
        public static bool IsValidPublisherType(string t)
        {
            return t == "PUB" || t == "XPUB";
        }

        /// <summary>Subscription for a 3.1 peer (SUBSCRIBE command) or a 3.0 one (message 0x01 + topic).</summary>
        public static byte[] Subscription(byte[] topic, int peerMinor)
        {
            if (peerMinor >= 1) return Frame(FlagCommand, CommandBody("SUBSCRIBE", topic));
            var body = new byte[topic.Length + 1];
            body[0] = 1;
            Buffer.BlockCopy(topic, 0, body, 1, topic.Length);
            return Frame(0, body);
        }

        /// <summary>PING with TTL (deciseconds) and an optional context of at most 16 bytes.</summary>
        public static byte[] Ping(ushort ttlDeciseconds, byte[] context)
        {
            var data = new byte[2 + context.Length];
            data[0] = (byte)(ttlDeciseconds >> 8);
            data[1] = (byte)ttlDeciseconds;
            Buffer.BlockCopy(context, 0, data, 2, context.Length);
            return Frame(FlagCommand, CommandBody("PING", data));
        }

        /// <summary>The PONG that answers a PING body: the same context bytes.</summary>
        public static byte[] PongFor(byte[] pingBody, int len, int dataOff)
        {
            int ctx = len - dataOff - 2;
            if (ctx < 0 || ctx > 16) throw new ZmtpException("malformed PING");
            var c = new byte[ctx];
            Buffer.BlockCopy(pingBody, dataOff + 2, c, 0, ctx);
            return Frame(FlagCommand, CommandBody("PONG", c));
        }
    }
}
