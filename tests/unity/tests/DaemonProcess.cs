using System;
using System.Diagnostics;
using System.IO;
using NUnit.Framework;

namespace Virtooair.Tests
{
    /// <summary>`virtooair run` on the synthetic source in a child process; stopped with SIGTERM (then SIGKILL).</summary>
    public sealed class DaemonProcess : IDisposable
    {
        readonly Process _p;

        public static string Executable
        {
            get
            {
                string py = PublisherProcess.Python;
                string exe = Path.Combine(Path.GetDirectoryName(py), "virtooair");
                if (!File.Exists(exe)) Assert.Fail(exe + " missing (the daemon package is not installed in the venv)");
                return exe;
            }
        }

        public DaemonProcess(int zmqPort, int metricsPort, string instance)
        {
            var psi = new ProcessStartInfo(Executable, "run --zmq-port " + zmqPort + " --metrics-port " + metricsPort + " --instance " + instance)
            {
                UseShellExecute = false, RedirectStandardOutput = true, RedirectStandardError = true, CreateNoWindow = true,
            };
            _p = Process.Start(psi);
            _p.OutputDataReceived += (s, e) => { };
            _p.ErrorDataReceived += (s, e) => { if (e.Data != null) lock (Log) Log.Add(e.Data); };
            _p.BeginOutputReadLine();
            _p.BeginErrorReadLine();
        }

        public readonly System.Collections.Generic.List<string> Log = new System.Collections.Generic.List<string>();

        public string Tail
        {
            get { lock (Log) return string.Join("\n", Log.GetRange(Math.Max(0, Log.Count - 8), Math.Min(8, Log.Count)).ToArray()); }
        }

        public bool HasExited { get { return _p.HasExited; } }

        public void Dispose()
        {
            try
            {
                if (!_p.HasExited)
                {
                    using (var k = Process.Start(new ProcessStartInfo("kill", "-TERM " + _p.Id) { UseShellExecute = false }))
                        k.WaitForExit(2000);
                    if (!_p.WaitForExit(10000))
                    {
                        _p.Kill();
                        _p.WaitForExit(5000);
                    }
                }
            }
            catch (InvalidOperationException) { }
            _p.Dispose();
        }
    }
}
