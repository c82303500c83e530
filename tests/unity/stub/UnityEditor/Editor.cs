// Minimal stand-in for the UnityEditor API the package's Editor assembly uses (NOT shipped).
using System;
using UnityEngine;

namespace UnityEditor
{
    public class Editor : UnityEngine.Object
    {
        public UnityEngine.Object target { get; set; }
        public virtual void OnInspectorGUI() { }
        public virtual bool RequiresConstantRepaint() { return false; }
        public bool DrawDefaultInspector() { return false; }
        public void Repaint() { }
    }

    [AttributeUsage(AttributeTargets.Class)]
    public sealed class CustomEditor : Attribute { public CustomEditor(Type t) { } }

    [AttributeUsage(AttributeTargets.Class)]
    public sealed class InitializeOnLoadAttribute : Attribute { }

    public enum MessageType { None, Info, Warning, Error }

    public class GUIStyle { }

    public static class EditorStyles
    {
        public static GUIStyle boldLabel { get { return new GUIStyle(); } }
    }

    public static class EditorGUILayout
    {
        public static void LabelField(string label) { }
        public static void LabelField(string label, string text) { }
        public static void LabelField(string label, GUIStyle style) { }
        public static void HelpBox(string message, MessageType type) { }
        public static void Space() { }
    }

    public static class AssemblyReloadEvents
    {
        public delegate void AssemblyReloadCallback();
        public static event AssemblyReloadCallback beforeAssemblyReload;
        public static void StubFire() { var e = beforeAssemblyReload; if (e != null) e(); }
    }

    public enum PlayModeStateChange { EnteredEditMode, ExitingEditMode, EnteredPlayMode, ExitingPlayMode }

    public static class EditorApplication
    {
        public static event Action<PlayModeStateChange> playModeStateChanged;
        public static event Action quitting;
        public static void StubFire(PlayModeStateChange s) { var e = playModeStateChanged; if (e != null) e(s); }
        public static void StubQuit() { var q = quitting; if (q != null) q(); }
    }
}
