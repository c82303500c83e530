// Tests that drive the Unity layer through stub-only hooks (Animator.StubMapBone, event firing);
// they live here, not in the package, because real Unity builds these objects from assets.
using System;
using System.Reflection;
using System.Runtime.CompilerServices;
using NUnit.Framework;
using UnityEngine;
using Virtooair.Core;
using Virtooair.Unity;

namespace Virtooair.Tests
{
    [Timeout(20000)]
    public class StubOnlyTests
    {
        static Transform Bone(string name, Transform parent, Vector3 local, Quaternion rot)
        {
            var t = new GameObject(name).transform;
            t.SetParent(parent, false);
            t.localPosition = local;
            t.localRotation = rot;
            return t;
        }

        static Quaternion Random(System.Random r)
        {
            var q = new Quat(r.NextDouble() - 0.5, r.NextDouble() - 0.5, r.NextDouble() - 0.5, r.NextDouble() - 0.5).Normalized;
            return new Quaternion((float)q.X, (float)q.Y, (float)q.Z, (float)q.W);
        }

        [Test]
        public void HumanoidUsesTheAvatarsTPoseNotTheCurrentPose()
        {
            // A Mixamo-like rig: every bone has an arbitrary local orientation in its T-pose.
            var rng = new System.Random(5);
            var root = new GameObject("avatar");
            var names = new[] { "Hips", "Spine", "LeftArm", "LeftForeArm", "LeftHand" };
            var bones = new HumanBodyBones[] { HumanBodyBones.Hips, HumanBodyBones.Spine, HumanBodyBones.LeftUpperArm, HumanBodyBones.LeftLowerArm, HumanBodyBones.LeftHand };
            var ts = new Transform[names.Length];
            Transform parent = root.transform;
            for (int i = 0; i < names.Length; i++)
                parent = ts[i] = Bone(names[i], parent, new Vector3(0, i == 0 ? 1f : 0.2f, 0), Random(rng));
            var tpose = new Quaternion[names.Length];
            var skeleton = new SkeletonBone[names.Length];
            for (int i = 0; i < names.Length; i++)
            {
                tpose[i] = ts[i].rotation;
                skeleton[i] = new SkeletonBone { name = names[i], rotation = ts[i].localRotation };
            }
            // The scene holds the rig in some animated pose, not the T-pose.
            foreach (var t in ts) t.localRotation = Random(rng);
            var animator = root.AddComponent<Animator>();
            animator.avatar = new Avatar { isHuman = true, isValid = true, humanDescription = new HumanDescription { skeleton = skeleton } };
            for (int i = 0; i < names.Length; i++) animator.StubMapBone(bones[i], ts[i]);
            var a = root.AddComponent<VirtooairAvatar>();
            Assert.IsTrue(a.BindRig(), a.RigError);
            Assert.AreEqual(RigType.Humanoid, a.BoundRig);
            Assert.AreEqual(5, a.MappedBoneCount);

            var f = new PoseFrame();
            for (int j = 0; j < 24; j++) f.Quats[4 * j + 3] = 1;
            f.Quats[1] = 1; f.Quats[3] = 0; // pelvis 180° about y: facing SteamVR forward
            f.Root[1] = 0.956;
            a.ApplyFrame(f);
            for (int i = 0; i < names.Length; i++)
                Assert.Less(Quaternion.Angle(tpose[i], ts[i].rotation), 0.1f, names[i] + " is not back in its T-pose");
        }

        [Test]
        public void HumanoidRigTypeWithoutHumanAvatarIsAnError()
        {
            var root = new GameObject("x");
            var a = root.AddComponent<VirtooairAvatar>();
            a.rigType = RigType.Humanoid;
            Assert.IsFalse(a.BindRig());
            StringAssert.Contains("humanoid Avatar", a.RigError);
        }

        static VirtooairClient Running()
        {
            var c = new VirtooairClient(new VirtooairClientOptions
            {
                Transport = new ZmtpSubscriberOptions { Endpoint = "tcp://127.0.0.1:" + PublisherProcess.FreePort(), ReconnectMinMs = 10, ReconnectMaxMs = 50 },
            });
            c.Start();
            Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => c.Status.State != ConnectionState.Stopped, 2000));
            return c;
        }

        static void AssertStopped(VirtooairClient c)
        {
            Assert.IsTrue(FakeZmtpPublisher.WaitUntil(() => c.Status.State == ConnectionState.Stopped, 1000), c.Status.State.ToString());
        }

        [Test]
        public void DomainReloadPlayModeExitAndQuitStopEveryThread()
        {
            Type life = Type.GetType("Virtooair.Editor.VirtooairEditorLifecycle, Virtooair.Editor", true);
            RuntimeHelpers.RunClassConstructor(life.TypeHandle); // what [InitializeOnLoad] does
            typeof(VirtooairAvatar).GetMethod("HookQuit", BindingFlags.NonPublic | BindingFlags.Static).Invoke(null, null);

            var c = Running();
            UnityEditor.AssemblyReloadEvents.StubFire();
            AssertStopped(c);

            c = Running();
            UnityEditor.EditorApplication.StubFire(UnityEditor.PlayModeStateChange.ExitingEditMode);
            Assert.AreNotEqual(ConnectionState.Stopped, c.Status.State, "entering play mode must not stop clients");
            UnityEditor.EditorApplication.StubFire(UnityEditor.PlayModeStateChange.ExitingPlayMode);
            AssertStopped(c);

            c = Running();
            Application.StubQuit();
            AssertStopped(c);
        }
    }
}
