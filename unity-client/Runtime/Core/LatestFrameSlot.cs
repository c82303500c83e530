using System.Threading;

namespace Virtooair.Core
{
    /// <summary>
    /// Lock-free single-value handoff from the receive thread to the main thread. The writer publishes
    /// a new object per frame and never touches it again, so the reader may keep what it took.
    /// </summary>
    public sealed class LatestFrameSlot<T> where T : class
    {
        sealed class Box
        {
            public T Value;
            public long Version;
        }

        Box _box;
        long _version;

        public void Publish(T value)
        {
            var b = new Box { Value = value, Version = Interlocked.Increment(ref _version) };
            Volatile.Write(ref _box, b);
        }

        /// <summary>The newest value if it is newer than <paramref name="lastSeen"/> (updated); else false.</summary>
        public bool TryTakeNewer(ref long lastSeen, out T value)
        {
            Box b = Volatile.Read(ref _box);
            if (b == null || b.Version == lastSeen)
            {
                value = null;
                return false;
            }
            lastSeen = b.Version;
            value = b.Value;
            return true;
        }

        public T Peek()
        {
            Box b = Volatile.Read(ref _box);
            return b == null ? null : b.Value;
        }

        public void Clear()
        {
            Volatile.Write(ref _box, null);
        }
    }
}
