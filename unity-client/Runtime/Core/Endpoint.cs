using System;

namespace Virtooair.Core
{
    /// <summary>A ZeroMQ TCP endpoint, <c>tcp://host:port</c> (IPv6 as <c>tcp://[::1]:5556</c>).</summary>
    public struct TcpEndpoint
    {
        public string Host;
        public int Port;

        public static bool TryParse(string s, out TcpEndpoint ep, out string error)
        {
            ep = default(TcpEndpoint);
            error = null;
            if (string.IsNullOrEmpty(s)) { error = "address is empty"; return false; }
            s = s.Trim();
            if (!s.StartsWith("tcp://", StringComparison.OrdinalIgnoreCase))
            {
                error = "address must look like tcp://HOST:PORT (got '" + s + "')";
                return false;
            }
            string rest = s.Substring(6);
            int colon = rest.LastIndexOf(':');
            if (colon <= 0 || colon == rest.Length - 1) { error = "address has no port: '" + s + "'"; return false; }
            string host = rest.Substring(0, colon);
            if (host.StartsWith("[") && host.EndsWith("]")) host = host.Substring(1, host.Length - 2);
            int port;
            if (!int.TryParse(rest.Substring(colon + 1), System.Globalization.NumberStyles.None,
                    System.Globalization.CultureInfo.InvariantCulture, out port) || port < 1 || port > 65535)
            {
                error = "port must be 1..65535 in '" + s + "'";
                return false;
            }
            if (host.Length == 0 || host == "*") { error = "a client needs a host, not '" + host + "'"; return false; }
            ep.Host = host;
            ep.Port = port;
            return true;
        }

        public override string ToString()
        {
            return "tcp://" + (Host.IndexOf(':') >= 0 ? "[" + Host + "]" : Host) + ":" + Port;
        }
    }
}
