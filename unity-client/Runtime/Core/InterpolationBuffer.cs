// Renders the pose at a fixed delay behind the newest sample, interpolating between the
// two frames around that instant by their t_sample. The daemon's monotonic clock is
// mapped to ours by the smallest (local receive − t_sample) seen recently, which follows
// the fastest delivery and so ignores network and scheduling jitter.
using System;

namespace Virtooair.Core
{
    public sealed class InterpolationBuffer
    {
        struct Item
        {
            public PoseFrame Frame;
            public long Offset; // local receive time − t_sample (ns)
        }

        readonly object _lock = new object();
        readonly Item[] _ring;
        int _start, _count;

        public InterpolationBuffer(int capacity = 64)
        {
            if (capacity < 2) capacity = 2;
            _ring = new Item[capacity];
        }

        public int Count { get { lock (_lock) return _count; } }

        public void Clear()
        {
            lock (_lock) { _start = 0; _count = 0; }
        }

        /// <summary>Adds a frame received at local monotonic <paramref name="localRecvNs"/> (the frame must not change afterwards).</summary>
        public void Add(PoseFrame f, long localRecvNs)
        {
            lock (_lock)
            {
                if (_count > 0)
                {
                    PoseFrame last = _ring[(_start + _count - 1) % _ring.Length].Frame;
                    if (f.TSample == last.TSample) return; // duplicate sample
                    if (f.TSample < last.TSample) { _start = 0; _count = 0; } // daemon restarted: new clock
                }
                var it = new Item { Frame = f, Offset = localRecvNs - f.TSample };
                if (_count == _ring.Length)
                {
                    _start = (_start + 1) % _ring.Length;
                    _count--;
                }
                _ring[(_start + _count) % _ring.Length] = it;
                _count++;
            }
        }

        /// <summary>
        /// Writes into <paramref name="output"/> the pose at local time <paramref name="localNowNs"/> minus
        /// <paramref name="delayNs"/>. Before the oldest frame the oldest is used; after the newest the newest is
        /// held (no extrapolation). Returns false when the buffer is empty.
        /// </summary>
        public bool Sample(long localNowNs, long delayNs, PoseFrame output)
        {
            PoseFrame a, b;
            double t;
            lock (_lock)
            {
                if (_count == 0) return false;
                long offset = long.MaxValue;
                for (int i = 0; i < _count; i++) offset = Math.Min(offset, _ring[(_start + i) % _ring.Length].Offset);
                long target = localNowNs - offset - delayNs;
                a = _ring[_start].Frame;
                b = a;
                t = 0;
                if (target >= _ring[(_start + _count - 1) % _ring.Length].Frame.TSample)
                {
                    a = b = _ring[(_start + _count - 1) % _ring.Length].Frame;
                }
                else if (target > a.TSample)
                {
                    for (int i = 1; i < _count; i++)
                    {
                        PoseFrame n = _ring[(_start + i) % _ring.Length].Frame;
                        if (n.TSample >= target)
                        {
                            b = n;
                            t = (double)(target - a.TSample) / (n.TSample - a.TSample);
                            break;
                        }
                        a = n;
                    }
                }
            }
            Interpolate(a, b, t, output);
            return true;
        }

        /// <summary>Root lerp, per-joint slerp; discrete fields come from the nearer frame.</summary>
        public static void Interpolate(PoseFrame a, PoseFrame b, double t, PoseFrame o)
        {
            PoseFrame near = t < 0.5 ? a : b;
            near.CopyTo(o);
            if (ReferenceEquals(a, b) || t <= 0 || t >= 1) return;
            o.TSample = a.TSample + (long)((b.TSample - a.TSample) * t);
            for (int k = 0; k < 3; k++) o.Root[k] = a.Root[k] + (b.Root[k] - a.Root[k]) * t;
            for (int j = 0; j < ProtocolV1.NumJoints; j++)
            {
                Quat q = Quat.Slerp(a.JointRotation(j), b.JointRotation(j), t);
                int i = 4 * j;
                o.Quats[i] = (float)q.X; o.Quats[i + 1] = (float)q.Y; o.Quats[i + 2] = (float)q.Z; o.Quats[i + 3] = (float)q.W;
            }
        }
    }
}
