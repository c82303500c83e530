using System;

namespace Virtooair.Core
{
    /// <summary>Failure classes of proto v1 (the <c>error</c> field of proto/v1/vectors/index.json).</summary>
    public enum ProtocolErrorKind
    {
        /// <summary>Not valid msgpack: truncated, trailing bytes, over a size limit, bad UTF-8, reserved byte.</summary>
        Msgpack,
        /// <summary>Wrong msgpack type for a key, or an integer out of the key's range.</summary>
        Type,
        /// <summary>Schema version other than 1.</summary>
        Version,
        /// <summary>A required key is absent.</summary>
        Missing,
        /// <summary>An array or bin of the wrong length, or too many entries, or an oversized message.</summary>
        Length,
        /// <summary>A well-typed value that is not allowed (non-finite number, empty or long user id).</summary>
        Value,
        /// <summary>Nesting deeper than the protocol allows.</summary>
        Depth,
    }

    /// <summary>A message that does not follow proto v1. The decoder never throws anything else.</summary>
    public sealed class ProtocolException : Exception
    {
        public ProtocolErrorKind Kind { get; }

        public ProtocolException(ProtocolErrorKind kind, string message) : base(message)
        {
            Kind = kind;
        }

        /// <summary>The index.json spelling of <see cref="Kind"/>.</summary>
        public string KindName
        {
            get { return Kind.ToString().ToLowerInvariant(); }
        }
    }
}
