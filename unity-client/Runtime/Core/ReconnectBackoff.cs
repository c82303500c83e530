using System;

namespace Virtooair.Core
{
    /// <summary>Exponential reconnect delay, capped, with ±20 % jitter so many clients do not reconnect in step.</summary>
    public sealed class ReconnectBackoff
    {
        readonly int _minMs, _maxMs;
        readonly Random _rng;
        int _attempt;

        public ReconnectBackoff(int minMs, int maxMs, int seed)
        {
            if (minMs < 1) minMs = 1;
            if (maxMs < minMs) maxMs = minMs;
            _minMs = minMs;
            _maxMs = maxMs;
            _rng = new Random(seed);
        }

        public int Attempt { get { return _attempt; } }

        public void Reset()
        {
            _attempt = 0;
        }

        /// <summary>The delay before the next attempt; grows ×2 per failure up to the cap.</summary>
        public int NextDelayMs()
        {
            double d = _minMs * Math.Pow(2, Math.Min(_attempt, 30));
            if (d > _maxMs) d = _maxMs;
            _attempt++;
            double j = d * (0.8 + 0.4 * _rng.NextDouble());
            return (int)Math.Max(1, Math.Min(_maxMs, j));
        }
    }
}
