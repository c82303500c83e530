using System;
using System.Diagnostics;

namespace Virtooair.Core
{
    /// <summary>Local clocks in nanoseconds: monotonic (Stopwatch) and wall (UTC, Unix epoch).</summary>
    public static class MonoClock
    {
        static readonly double NsPerTick = 1e9 / Stopwatch.Frequency;
        static readonly long EpochTicks = new DateTime(1970, 1, 1, 0, 0, 0, DateTimeKind.Utc).Ticks;

        public static long NowNs()
        {
            return (long)(Stopwatch.GetTimestamp() * NsPerTick);
        }

        public static long WallNowNs()
        {
            return (DateTime.UtcNow.Ticks - EpochTicks) * 100;
        }
    }
}
