// A managed ZeroMQ SUB socket (ZMTP 3.x, NULL mechanism) on one background thread.
// No native code, so it runs under IL2CPP (Android/Quest) and never blocks a Unity
// domain reload: every wait is a short Poll slice that re-checks the stop flag.
using System;
using System.Collections.Generic;
using System.Net;
using System.Net.Sockets;
using System.Text;
using System.Threading;

namespace Virtooair.Core
{
    public enum ConnectionState
    {
        Stopped, Connecting, Handshaking, Connected, WaitingToReconnect,
    }

    public sealed class ZmtpSubscriberOptions
    {
        public string Endpoint = ProtocolV1.DefaultEndpoint;
        /// <summary>Payload frames larger than this are discarded unread (counted as oversized).</summary>
        public int MaxMessageBytes = ProtocolV1.MaxMessageBytes;
        public int MaxTopicBytes = 255;
        public int ConnectTimeoutMs = 2000;
        /// <summary>No byte from the peer for this long: the connection is considered dead and re-made.</summary>
        public int ReceiveTimeoutMs = 3000;
        /// <summary>
        /// Interval of our ZMTP PINGs (the peer's PONGs keep an idle link alive); 0 disables. With a receive
        /// timeout the effective interval is at most a third of it (<see cref="ZmtpSubscriber.EffectiveHeartbeatMs"/>),
        /// so a link that only carries 1 Hz status messages is not declared dead by a short timeout.
        /// </summary>
        public int HeartbeatIntervalMs = 1000;
        /// <summary>First reconnect delay after a lost link (then doubling up to <see cref="ReconnectMaxMs"/>):
        /// short, because a daemon's publisher that dies is replaced by its warm standby within milliseconds.</summary>
        public int ReconnectMinMs = 10;
        public int ReconnectMaxMs = 5000;
        /// <summary>Poll slice; bounds how long Stop() waits for the thread.</summary>
        public int PollSliceMs = 20;
    }

    /// <summary>Transport counters (read with <see cref="ZmtpSubscriber.Stats"/>).</summary>
    public struct ZmtpStats
    {
        public long Connects, Disconnects, Messages, BytesReceived, TopicMismatches, Oversized, Malformed,
            PingsAnswered, PongsReceived, HandlerErrors;
    }

    /// <summary>Called on the receive thread with a buffer that is reused after the call returns.</summary>
    public delegate void ZmtpMessageHandler(int topicIndex, byte[] payload, int length);

    public sealed class ZmtpSubscriber : IDisposable
    {
        static readonly List<ZmtpSubscriber> Active = new List<ZmtpSubscriber>();
        const long HardFrameLimit = 1L << 30; // a declared frame this large is a broken peer, not a message

        readonly ZmtpSubscriberOptions _o;
        readonly byte[][] _topics;
        readonly ZmtpMessageHandler _handler;
        readonly ManualResetEvent _wake = new ManualResetEvent(false);
        readonly object _lock = new object();
        readonly byte[] _rx = new byte[65536];
        readonly byte[] _payload;
        readonly byte[] _topic;
        readonly byte[] _cmd = new byte[Zmtp.MaxCommandBytes];
        Thread _thread;
        volatile bool _stopping;
        volatile ConnectionState _state = ConnectionState.Stopped;
        string _lastError, _lastDisconnect;
        ZmtpStats _stats;
        int _rpos, _rlen;
        long _lastRxNs, _lastPingNs;
        Socket _sock;
        byte[] _ping; // made once: heartbeats allocate nothing

        /// <summary>The PING interval used: the configured one, at most a third of the receive timeout (ms; 0 = none).</summary>
        public static int EffectiveHeartbeatMs(ZmtpSubscriberOptions o)
        {
            if (o.HeartbeatIntervalMs <= 0) return 0;
            if (o.ReceiveTimeoutMs <= 0) return o.HeartbeatIntervalMs;
            return Math.Max(1, Math.Min(o.HeartbeatIntervalMs, o.ReceiveTimeoutMs / 3));
        }

        public ZmtpSubscriber(ZmtpSubscriberOptions options, string[] topics, ZmtpMessageHandler handler)
        {
            if (options == null) throw new ArgumentNullException(nameof(options));
            if (topics == null || topics.Length == 0) throw new ArgumentException("at least one topic", nameof(topics));
            if (handler == null) throw new ArgumentNullException(nameof(handler));
            _o = options;
            _topics = new byte[topics.Length][];
            for (int i = 0; i < topics.Length; i++) _topics[i] = Encoding.UTF8.GetBytes(topics[i]);
            _handler = handler;
            _payload = new byte[Math.Max(1, options.MaxMessageBytes)];
            _topic = new byte[Math.Max(1, options.MaxTopicBytes)];
        }

        public ConnectionState State { get { return _state; } }

        /// <summary>Local monotonic time (ns) of the last socket read; read it on the receive thread (in the handler).</summary>
        public long LastReadNs { get { return Interlocked.Read(ref _lastRxNs); } }
        public bool IsRunning { get { var t = _thread; return t != null && t.IsAlive; } }

        public string LastError
        {
            get { lock (_lock) return _lastError; }
        }

        /// <summary>Why the last connection attempt or connection ended (kept after a reconnect).</summary>
        public string LastDisconnectReason
        {
            get { lock (_lock) return _lastDisconnect; }
        }

        public ZmtpStats Stats
        {
            get { lock (_lock) return _stats; }
        }

        public void Start()
        {
            lock (_lock)
            {
                if (_thread != null && _thread.IsAlive) return;
                _stopping = false;
                _wake.Reset();
                _thread = new Thread(Run) { IsBackground = true, Name = "virtooair-zmtp-sub" };
                _thread.Start();
            }
            lock (Active) if (!Active.Contains(this)) Active.Add(this);
        }

        /// <summary>Stops the thread; returns false when it did not end within the timeout (it is a background thread).</summary>
        public bool Stop(int joinTimeoutMs = 2000)
        {
            _stopping = true;
            _wake.Set();
            Thread t;
            lock (_lock) t = _thread;
            lock (Active) Active.Remove(this);
            if (t == null || t == Thread.CurrentThread) return true;
            bool ended = t.Join(joinTimeoutMs);
            if (!ended)
            {
                // Last resort: closing the socket makes any pending call return at once.
                Socket s = _sock;
                try { if (s != null) s.Close(); } catch (Exception) { }
                ended = t.Join(500);
            }
            return ended;
        }

        /// <summary>Stops every running subscriber (used before a Unity domain reload and on quit).</summary>
        public static void StopAll()
        {
            ZmtpSubscriber[] all;
            lock (Active) all = Active.ToArray();
            foreach (var s in all) s.Stop(1000);
        }

        public void Dispose()
        {
            Stop();
        }

        void SetError(string e)
        {
            lock (_lock) _lastError = _lastDisconnect = e;
        }

        void Count(ref long field)
        {
            lock (_lock) field++;
        }

        sealed class StopRequested : Exception { }

        void Run()
        {
            var backoff = new ReconnectBackoff(_o.ReconnectMinMs, _o.ReconnectMaxMs, Environment.TickCount);
            while (!_stopping)
            {
                try
                {
                    _state = ConnectionState.Connecting;
                    _sock = Connect();
                    _state = ConnectionState.Handshaking;
                    Handshake();
                    _state = ConnectionState.Connected;
                    lock (_lock) { _stats.Connects++; _lastError = null; }
                    backoff.Reset();
                    ReadMessages();
                }
                catch (StopRequested) { }
                catch (Exception e)
                {
                    // The loop must survive anything a peer or the network does.
                    if (!_stopping) SetError(Describe(e));
                }
                finally
                {
                    if (_state == ConnectionState.Connected) Count(ref _stats.Disconnects);
                    CloseSocket();
                }
                if (_stopping) break;
                _state = ConnectionState.WaitingToReconnect;
                _wake.WaitOne(backoff.NextDelayMs());
            }
            _state = ConnectionState.Stopped;
        }

        static string Describe(Exception e)
        {
            var se = e as SocketException;
            if (se != null)
            {
                if (se.SocketErrorCode == SocketError.ConnectionRefused)
                    return "connection refused: is the daemon running, and is the address/port right?";
                return "socket error " + se.SocketErrorCode + ": " + se.Message;
            }
            return e.Message;
        }

        void CloseSocket()
        {
            Socket s = _sock;
            _sock = null;
            if (s == null) return;
            try { s.Close(); } catch (Exception) { }
        }

        Socket Connect()
        {
            TcpEndpoint ep;
            string err;
            if (!TcpEndpoint.TryParse(_o.Endpoint, out ep, out err)) throw new ZmtpException(err);
            IPAddress addr;
            if (!IPAddress.TryParse(ep.Host, out addr))
            {
                IPAddress[] all = Dns.GetHostAddresses(ep.Host);
                if (all.Length == 0) throw new ZmtpException("cannot resolve host '" + ep.Host + "'");
                addr = all[0];
                foreach (var a in all) if (a.AddressFamily == AddressFamily.InterNetwork) { addr = a; break; }
            }
            var s = new Socket(addr.AddressFamily, SocketType.Stream, ProtocolType.Tcp);
            try
            {
                s.NoDelay = true;
                s.SendTimeout = 1000;
                IAsyncResult ar = s.BeginConnect(new IPEndPoint(addr, ep.Port), null, null);
                int waited = 0;
                while (!ar.AsyncWaitHandle.WaitOne(_o.PollSliceMs))
                {
                    waited += _o.PollSliceMs;
                    if (_stopping) throw new StopRequested();
                    if (waited >= _o.ConnectTimeoutMs) throw new TimeoutException("connect to " + ep + " timed out (firewall, or wrong address?)");
                }
                s.EndConnect(ar);
            }
            catch
            {
                try { s.Close(); } catch (Exception) { }
                throw;
            }
            _rpos = _rlen = 0;
            _lastRxNs = _lastPingNs = MonoClock.NowNs();
            return s;
        }

        void Send(byte[] b)
        {
            _sock.Send(b, 0, b.Length, SocketFlags.None);
        }

        void Handshake()
        {
            Send(Zmtp.Greeting());
            var g = new byte[Zmtp.GreetingSize];
            ReadExact(g, 0, g.Length);
            int minor = Zmtp.ParseGreeting(g);
            Send(Zmtp.ReadyCommand("SUB"));
            byte flags;
            long size;
            ReadFrameHeader(out flags, out size);
            if ((flags & Zmtp.FlagCommand) == 0 || size > Zmtp.MaxCommandBytes) throw new ZmtpException("peer did not send READY");
            ReadExact(_cmd, 0, (int)size);
            int data;
            string name = Zmtp.CommandName(_cmd, (int)size, out data);
            if (name == "ERROR")
                throw new ZmtpException("peer refused the handshake: " + ErrorReason(_cmd, (int)size, data));
            if (name != "READY") throw new ZmtpException("expected READY, got " + name);
            var meta = Zmtp.ParseMetadata(_cmd, data, (int)size);
            byte[] st;
            string type = meta.TryGetValue("Socket-Type", out st) ? Encoding.ASCII.GetString(st) : "";
            if (!Zmtp.IsValidPublisherType(type))
                throw new ZmtpException("peer socket type is '" + type + "', expected PUB (wrong port?)");
            foreach (var t in _topics) Send(Zmtp.Subscription(t, minor));
        }

        static string ErrorReason(byte[] b, int len, int off)
        {
            if (off >= len) return "(no reason)";
            int n = Math.Min(b[off], len - off - 1);
            return Encoding.ASCII.GetString(b, off + 1, n);
        }

        void ReadMessages()
        {
            int frameIndex = 0, topicIndex = -1, payloadLen = -1;
            bool oversized = false;
            while (true)
            {
                byte flags;
                long size;
                ReadFrameHeader(out flags, out size);
                if ((flags & Zmtp.FlagCommand) != 0)
                {
                    if ((flags & Zmtp.FlagMore) != 0) throw new ZmtpException("command frame with MORE set");
                    if (size > Zmtp.MaxCommandBytes) throw new ZmtpException("command of " + size + " bytes");
                    ReadExact(_cmd, 0, (int)size);
                    HandleCommand((int)size);
                    continue;
                }
                if (frameIndex == 0)
                {
                    topicIndex = -1;
                    if (size <= _topic.Length)
                    {
                        ReadExact(_topic, 0, (int)size);
                        topicIndex = MatchTopic((int)size);
                    }
                    else Discard(size);
                }
                else if (frameIndex == 1 && topicIndex >= 0 && size <= _payload.Length)
                {
                    ReadExact(_payload, 0, (int)size);
                    payloadLen = (int)size;
                }
                else
                {
                    if (frameIndex == 1 && topicIndex >= 0) oversized = true;
                    Discard(size);
                }
                frameIndex++;
                if ((flags & Zmtp.FlagMore) != 0) continue;

                // End of one message.
                if (topicIndex < 0) Count(ref _stats.TopicMismatches);
                else if (oversized) Count(ref _stats.Oversized);
                else if (frameIndex != 2 || payloadLen < 0) Count(ref _stats.Malformed);
                else
                {
                    Count(ref _stats.Messages);
                    try { _handler(topicIndex, _payload, payloadLen); }
                    catch (Exception e)
                    {
                        lock (_lock) { _stats.HandlerErrors++; _lastError = "message handler: " + e.Message; }
                    }
                }
                frameIndex = 0;
                topicIndex = -1;
                payloadLen = -1;
                oversized = false;
            }
        }

        // Exact topic match: ZeroMQ filters by prefix, so "pose.v10" arrives when subscribed to "pose.v1".
        int MatchTopic(int len)
        {
            for (int i = 0; i < _topics.Length; i++)
            {
                byte[] t = _topics[i];
                if (t.Length != len) continue;
                int j = 0;
                while (j < len && _topic[j] == t[j]) j++;
                if (j == len) return i;
            }
            return -1;
        }

        void HandleCommand(int len)
        {
            int data;
            string name = Zmtp.CommandName(_cmd, len, out data);
            switch (name)
            {
                case "PING":
                    Send(Zmtp.PongFor(_cmd, len, data));
                    Count(ref _stats.PingsAnswered);
                    break;
                case "PONG":
                    Count(ref _stats.PongsReceived);
                    break;
                case "ERROR":
                    throw new ZmtpException("peer sent ERROR: " + ErrorReason(_cmd, len, data));
                case "READY":
                    throw new ZmtpException("second READY from peer");
                default:
                    break; // unknown commands are ignored, as the spec allows
            }
        }

        void ReadFrameHeader(out byte flags, out long size)
        {
            flags = ReadByte();
            if ((flags & 0xf8) != 0) throw new ZmtpException("frame with reserved flag bits set (not ZMTP 3?)");
            if ((flags & Zmtp.FlagLong) != 0)
            {
                long v = 0;
                for (int i = 0; i < 8; i++) v = (v << 8) | ReadByte();
                size = v;
                if (size < 0 || size > HardFrameLimit) throw new ZmtpException("frame of " + (ulong)v + " bytes");
            }
            else size = ReadByte();
        }

        byte ReadByte()
        {
            if (_rpos == _rlen) Fill();
            return _rx[_rpos++];
        }

        void ReadExact(byte[] dst, int off, int n)
        {
            while (n > 0)
            {
                if (_rpos == _rlen) Fill();
                int k = Math.Min(n, _rlen - _rpos);
                Buffer.BlockCopy(_rx, _rpos, dst, off, k);
                _rpos += k;
                off += k;
                n -= k;
            }
        }

        void Discard(long n)
        {
            while (n > 0)
            {
                if (_rpos == _rlen) Fill();
                int k = (int)Math.Min(n, _rlen - _rpos);
                _rpos += k;
                n -= k;
            }
        }

        // Waits for bytes in short slices: checks stop, sends heartbeats, enforces the receive timeout.
        void Fill()
        {
            int sliceUs = Math.Max(1, _o.PollSliceMs) * 1000;
            while (true)
            {
                if (_stopping) throw new StopRequested();
                long now = MonoClock.NowNs();
                if (_o.ReceiveTimeoutMs > 0 && now - _lastRxNs > _o.ReceiveTimeoutMs * 1000000L)
                    throw new TimeoutException("nothing received for " + _o.ReceiveTimeoutMs + " ms");
                int beat = EffectiveHeartbeatMs(_o);
                if (_state == ConnectionState.Connected && beat > 0 && now - _lastPingNs > beat * 1000000L)
                {
                    _lastPingNs = now;
                    if (_ping == null)
                    {
                        int ttl = Math.Min(65535, Math.Max(1, _o.ReceiveTimeoutMs / 100 * 2));
                        _ping = Zmtp.Ping((ushort)ttl, new byte[0]);
                    }
                    Send(_ping);
                }
                Socket s = _sock;
                if (s == null) throw new StopRequested();
                if (!s.Poll(sliceUs, SelectMode.SelectRead)) continue;
                int k = s.Receive(_rx, 0, _rx.Length, SocketFlags.None);
                if (k <= 0) throw new ZmtpException("peer closed the connection");
                _rpos = 0;
                _rlen = k;
                _lastRxNs = MonoClock.NowNs();
                lock (_lock) _stats.BytesReceived += k;
                return;
            }
        }
    }
}
