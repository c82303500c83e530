using UnityEditor;
using Virtooair.Core;

namespace Virtooair.Editor
{
    /// <summary>
    /// Stops every receive thread before a domain reload and when leaving Play Mode, so the editor never
    /// waits on a socket (the known NetMQ hang). The threads are background threads and poll in short slices,
    /// so this returns within milliseconds.
    /// </summary>
    [InitializeOnLoad]
    static class VirtooairEditorLifecycle
    {
        static VirtooairEditorLifecycle()
        {
            AssemblyReloadEvents.beforeAssemblyReload += ZmtpSubscriber.StopAll;
            EditorApplication.playModeStateChanged += s =>
            {
                if (s == PlayModeStateChange.ExitingPlayMode) ZmtpSubscriber.StopAll();
            };
            EditorApplication.quitting += ZmtpSubscriber.StopAll;
        }
    }
}
