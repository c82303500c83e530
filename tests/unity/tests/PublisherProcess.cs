using System;
using System.Diagnostics;
using System.IO;
using System.Net;
using System.Net.Sockets;
using System.Threading;
using NUnit.Framework;

namespace Virtooair.Tests
{
    /// <summary>Runs tests/unity/publisher.py (pyzmq, i.e. real libzmq) in a child process; always killed on Dispose.</summary>
    public sealed class PublisherProcess : IDisposable
    {
        readonly Process _p;
        public readonly string Endpoint;

        public static string Python
        {
            get
            {
                string py = Environment.GetEnvironmentVariable("VIRTOOAIR_PYTHON");
                if (string.IsNullOrEmpty(py)) Assert.Ignore("VIRTOOAIR_PYTHON not set (tests/unity/run.sh sets it)");
                if (!File.Exists(py)) Assert.Fail("VIRTOOAIR_PYTHON=" + py + " does not exist (run `make` to create the venv)");
                return py;
            }
        }

        public static int FreePort()
        {
            var l = new TcpListener(IPAddress.Loopback, 0);
            l.Start();
            int port = ((IPEndPoint)l.LocalEndpoint).Port;
            l.Stop();
            return port;
        }

        public PublisherProcess(int port, string extraArgs, int readyTimeoutMs = 15000)
        {
            string script = Environment.GetEnvironmentVariable("VIRTOOAIR_PUBLISHER");
            Assert.IsTrue(script != null && File.Exists(script), "VIRTOOAIR_PUBLISHER not set or missing");
            Endpoint = "tcp://127.0.0.1:" + port;
            string ready = Path.Combine(Path.GetTempPath(), "virtooair-pub-" + port + "-" + Guid.NewGuid().ToString("N") + ".ready");
            var psi = new ProcessStartInfo(Python, "\"" + script + "\" --endpoint " + Endpoint + " --ready-file \"" + ready + "\" " + extraArgs)
            {
                UseShellExecute = false, RedirectStandardError = false, RedirectStandardOutput = false, CreateNoWindow = true,
            };
            _p = Process.Start(psi);
            var sw = Stopwatch.StartNew();
            while (!File.Exists(ready))
            {
                if (_p.HasExited) Assert.Fail("publisher exited with " + _p.ExitCode + " before binding " + Endpoint);
                if (sw.ElapsedMilliseconds > readyTimeoutMs) { Dispose(); Assert.Fail("publisher did not bind within " + readyTimeoutMs + " ms"); }
                Thread.Sleep(10);
            }
            try { File.Delete(ready); } catch (IOException) { }
        }

        public void Dispose()
        {
            try
            {
                if (!_p.HasExited)
                {
                    _p.Kill();
                    _p.WaitForExit(5000);
                }
            }
            catch (InvalidOperationException) { }
            _p.Dispose();
        }
    }
}
