using System;
using System.Collections.Generic;
using System.IO;
using System.Linq;
using System.Text.RegularExpressions;
using NUnit.Framework;

namespace Virtooair.Tests
{
    /// <summary>The UPM package is installable: manifest, asmdefs, .meta files (git-URL installs are immutable).</summary>
    public class PackageLayoutTests
    {
        static string Pkg
        {
            get
            {
                string proto = ProtoFiles.Require();
                return Path.GetFullPath(Path.Combine(Path.Combine(Path.Combine(proto, ".."), ".."), "unity-client"));
            }
        }

        static IEnumerable<string> Assets(string root)
        {
            foreach (string p in Directory.GetFileSystemEntries(root))
            {
                string n = Path.GetFileName(p);
                if (n.StartsWith(".") || n.EndsWith("~") || n.EndsWith(".meta")) continue;
                yield return p;
                if (Directory.Exists(p)) foreach (string c in Assets(p)) yield return c;
            }
        }

        [Test]
        public void EveryAssetHasAMetaFileWithAUniqueGuid()
        {
            var guids = new Dictionary<string, string>();
            var missing = new List<string>();
            foreach (string a in Assets(Pkg))
            {
                string meta = a + ".meta";
                if (!File.Exists(meta)) { missing.Add(a); continue; }
                Match m = Regex.Match(File.ReadAllText(meta), @"^guid: ([0-9a-f]{32})$", RegexOptions.Multiline);
                Assert.IsTrue(m.Success, meta + " has no guid");
                Assert.IsFalse(guids.ContainsKey(m.Groups[1].Value), "duplicate guid in " + meta + " and " + (guids.ContainsKey(m.Groups[1].Value) ? guids[m.Groups[1].Value] : ""));
                guids[m.Groups[1].Value] = meta;
            }
            Assert.IsEmpty(missing, "run tests/unity/make_meta.py; missing .meta for:\n" + string.Join("\n", missing.ToArray()));
            foreach (string meta in Directory.GetFiles(Pkg, "*.meta", SearchOption.AllDirectories))
                Assert.IsTrue(File.Exists(meta.Substring(0, meta.Length - 5)) || Directory.Exists(meta.Substring(0, meta.Length - 5)), "orphan " + meta);
        }

        [Test]
        public void ManifestIsComplete()
        {
            var m = (Dictionary<string, object>)MiniJson.Parse(File.ReadAllText(Path.Combine(Pkg, "package.json")));
            Assert.AreEqual("com.virtooair.client", m["name"]);
            StringAssert.IsMatch(@"^\d+\.\d+\.\d+$", (string)m["version"]);
            StringAssert.IsMatch(@"^20\d\d\.\d$", (string)m["unity"]);
            Assert.AreEqual("Apache-2.0", m["license"]);
            Assert.IsFalse(m.ContainsKey("dependencies") && ((Dictionary<string, object>)m["dependencies"]).Count > 0, "no dependencies by design");
            foreach (Dictionary<string, object> s in (List<object>)m["samples"])
                Assert.IsTrue(Directory.Exists(Path.Combine(Pkg, (string)s["path"])), "sample " + s["path"]);
            foreach (string f in new[] { "README.md", "CHANGELOG.md", "LICENSE" }) Assert.IsTrue(File.Exists(Path.Combine(Pkg, f)), f);
            StringAssert.Contains("Apache License", File.ReadAllText(Path.Combine(Pkg, "LICENSE")));
            StringAssert.Contains("## [" + m["version"] + "]", File.ReadAllText(Path.Combine(Pkg, "CHANGELOG.md")));
        }

        [Test]
        public void AssemblyDefinitionsReferenceWhatExists()
        {
            var asm = Directory.GetFiles(Pkg, "*.asmdef", SearchOption.AllDirectories)
                .ToDictionary(p => (string)((Dictionary<string, object>)MiniJson.Parse(File.ReadAllText(p)))["name"], p => p);
            CollectionAssert.AreEquivalent(new[] { "Virtooair.Runtime", "Virtooair.Editor", "Virtooair.Tests.Runtime", "Virtooair.Tests.Editor" }, asm.Keys);
            var builtIn = new[] { "UnityEngine.TestRunner", "UnityEditor.TestRunner" };
            foreach (var kv in asm)
            {
                var d = (Dictionary<string, object>)MiniJson.Parse(File.ReadAllText(kv.Value));
                foreach (string r in ((List<object>)d["references"]).Cast<string>())
                    Assert.IsTrue(asm.ContainsKey(r) || builtIn.Contains(r), kv.Key + " references unknown " + r);
                bool editorOnly = ((List<object>)d["includePlatforms"]).Cast<string>().Contains("Editor");
                Assert.AreEqual(kv.Key.Contains("Editor"), editorOnly, kv.Key + " platforms");
                if (kv.Key.Contains("Tests")) CollectionAssert.Contains((List<object>)d["defineConstraints"], "UNITY_INCLUDE_TESTS");
            }
        }

        [Test]
        public void CoreDoesNotTouchUnity()
        {
            foreach (string f in Directory.GetFiles(Path.Combine(Path.Combine(Pkg, "Runtime"), "Core"), "*.cs"))
                Assert.IsFalse(Regex.IsMatch(File.ReadAllText(f), @"using\s+UnityEngine|UnityEngine\.\w"), f); // run.sh also builds Core alone
        }
    }
}
