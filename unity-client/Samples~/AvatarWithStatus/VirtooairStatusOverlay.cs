using UnityEngine;
using Virtooair.Core;
using Virtooair.Unity;

namespace Virtooair.Samples
{
    /// <summary>Shows a VirtooairAvatar's connection on screen (also in a player build, where there is no inspector).</summary>
    [AddComponentMenu("Virtooair/Samples/Status Overlay")]
    public sealed class VirtooairStatusOverlay : MonoBehaviour
    {
        [Tooltip("The avatar to report on (found on this object if empty).")]
        public VirtooairAvatar avatar;

        void OnGUI()
        {
            if (avatar == null) avatar = GetComponent<VirtooairAvatar>();
            if (avatar == null) return;
            ClientStatus s = avatar.Status;
            string text = avatar.RigError ?? string.Format(System.Globalization.CultureInfo.InvariantCulture,
                "{0} {1}\n{2:0.0} frames/s, latency {3:0.00} ms, seq gaps {4}, bad frames {5}\n{6}",
                avatar.address, s.State, s.FramesPerSecond, s.TransportLatencyMs, s.SeqGaps, s.DecodeErrors,
                s.State == ConnectionState.Connected ? "" : s.LastError);
            GUI.Label(new Rect(10, 10, 600, 80), text);
        }
    }
}
