// Drives an SMPL rig (bones found by name) or any Mecanim Humanoid (through HumanBodyBones)
// from the daemon's pose.v1 stream. Networking and decoding run on a background thread
// (Virtooair.Core); the pose is applied in LateUpdate, after the Animator.
using System;
using UnityEngine;
using Virtooair.Core;

namespace Virtooair.Unity
{
    public enum RigType { Auto, Smpl, Humanoid }

    public enum RootMotion
    {
        /// <summary>Only rotations; the pelvis keeps its rest position under the avatar's root.</summary>
        Off,
        /// <summary>The pelvis goes where the daemon says, in the tracking space; the avatar root follows on the floor.</summary>
        Full,
    }

    [DisallowMultipleComponent]
    [AddComponentMenu("Virtooair/Virtooair Avatar")]
    public sealed class VirtooairAvatar : MonoBehaviour
    {
        [Header("Connection")]
        [Tooltip("Daemon's ZeroMQ PUB endpoint, tcp://HOST:PORT (default tcp://127.0.0.1:5556).")]
        public string address = ProtocolV1.DefaultEndpoint;
        [Tooltip("Only use frames of this user id; empty accepts any.")]
        public string user = "";
        [Tooltip("No data (not even heartbeats) for this long: reconnect.")]
        public int receiveTimeoutMs = 3000;
        [Tooltip("Upper bound of the reconnect back-off.")]
        public int maxReconnectDelayMs = 5000;

        [Header("Rig")]
        public RigType rigType = RigType.Auto;
        [Tooltip("Humanoid rigs: the Animator whose Avatar maps the bones (found on this object if empty).")]
        public Animator animator;
        [Tooltip("The transform standing for SteamVR's play area (floor, centre). Empty: this object's parent, or the world.")]
        public Transform trackingSpace;

        [Header("Motion")]
        public RootMotion rootMotion = RootMotion.Full;
        [Tooltip("Scale the tracked pelvis height by this rig's pelvis height / the daemon skeleton's 0.956 m.")]
        public bool scalePelvisHeight = true;
        [Tooltip("Render slightly in the past and interpolate between frames by sample time (smooth at any frame rate).")]
        public bool interpolate = true;
        [Range(0f, 100f)]
        [Tooltip("How far behind the newest sample to render when interpolating (ms); about 1.5 frame intervals.")]
        public float interpolationDelayMs = 16f;

        VirtooairClient _client;
        string _clientKey; // the settings the running client was made with
        readonly Transform[] _bones = new Transform[ProtocolV1.NumJoints];
        readonly Quat[] _solved = new Quat[ProtocolV1.NumJoints];
        readonly PoseFrame _sampled = new PoseFrame();
        SmplRetarget _retarget;
        RigType _boundRig = RigType.Auto;
        Vector3 _hipsRestLocal;
        double _heightScale = 1;
        long _seen;
        PoseFrame _last;
        string _rigError;

        public bool IsRunning { get { return _client != null; } }
        public ClientStatus Status { get { return _client != null ? _client.Status : default(ClientStatus); } }
        public StatusFrame DaemonStatus { get { return _client != null ? _client.LatestStatus.Peek() : null; } }
        /// <summary>The frame applied last (interpolated when <see cref="interpolate"/> is on).</summary>
        public PoseFrame LastAppliedFrame { get { return _last; } }
        public RigType BoundRig { get { return _boundRig; } }
        public string RigError { get { return _rigError; } }

        public int MappedBoneCount
        {
            get
            {
                int n = 0;
                foreach (var b in _bones) if (b != null) n++;
                return n;
            }
        }

        public Transform BoneFor(int joint) { return _bones[joint]; }

        void OnEnable()
        {
            if (_retarget == null && !BindRig()) return;
            StartClient();
        }

        void OnDisable() { StopClient(); }

        // Editing connection fields in the inspector during Play Mode reconnects with the new values.
        void OnValidate()
        {
            if (_client != null && _clientKey != ClientKey()) Restart();
        }

        string ClientKey()
        {
            return address + "|" + user + "|" + receiveTimeoutMs + "|" + maxReconnectDelayMs + "|" + interpolate;
        }
        void OnDestroy() { StopClient(); }
        void OnApplicationQuit() { StopClient(); }

        /// <summary>Reconnects with the current field values (e.g. after changing <see cref="address"/>).</summary>
        public void Restart()
        {
            StopClient();
            if (isActiveAndEnabled) StartClient();
        }

        void StartClient()
        {
            StopClient();
            var o = new VirtooairClientOptions
            {
                User = string.IsNullOrEmpty(user) ? null : user,
                Interpolation = interpolate,
                Transport = new ZmtpSubscriberOptions
                {
                    Endpoint = address, ReceiveTimeoutMs = Math.Max(200, receiveTimeoutMs),
                    ReconnectMaxMs = Math.Max(100, maxReconnectDelayMs),
                },
            };
            _client = new VirtooairClient(o);
            _clientKey = ClientKey();
            _seen = 0;
            _client.Start();
        }

        void StopClient()
        {
            var c = _client;
            _client = null;
            if (c != null) c.Stop(1000);
        }

        /// <summary>Finds the bones and captures their T-pose; false (with <see cref="RigError"/>) when nothing fits.</summary>
        public bool BindRig()
        {
            Array.Clear(_bones, 0, _bones.Length);
            _rigError = null;
            if (animator == null) animator = GetComponent<Animator>();
            bool human = animator != null && animator.avatar != null && animator.avatar.isHuman;
            RigType t = rigType == RigType.Auto ? (human ? RigType.Humanoid : RigType.Smpl) : rigType;
            if (t == RigType.Humanoid)
            {
                if (!human) return Fail("rig type Humanoid needs an Animator with a humanoid Avatar");
                for (int i = 0; i < _bones.Length; i++)
                    if (HumanoidMap.Bones[i] != HumanBodyBones.LastBone) _bones[i] = animator.GetBoneTransform(HumanoidMap.Bones[i]);
            }
            else
            {
                foreach (Transform tr in GetComponentsInChildren<Transform>(true))
                {
                    int j = SmplBoneNames.Match(tr.name);
                    if (j >= 0 && _bones[j] == null) _bones[j] = tr; // the first (highest) match wins
                }
            }
            if (_bones[0] == null)
                return Fail(t == RigType.Smpl
                    ? "no SMPL pelvis bone found (names like 'Pelvis', 'm_avg_Pelvis', 'L_Hip', 'left_hip'); for other rigs use a humanoid Avatar"
                    : "the humanoid Avatar has no Hips bone");
            _boundRig = t;
            var rest = new Quat[ProtocolV1.NumJoints];
            var has = new bool[ProtocolV1.NumJoints];
            var skeleton = t == RigType.Humanoid ? RestPose.FromHumanDescription(animator.avatar) : null;
            for (int i = 0; i < _bones.Length; i++)
            {
                if (_bones[i] == null) continue;
                has[i] = true;
                rest[i] = UnityConvert.ToCore(RestPose.RelativeToRoot(transform, _bones[i], skeleton));
            }
            _retarget = new SmplRetarget(rest, has);
            _hipsRestLocal = _bones[0].localPosition;
            float hipsHeight = transform.InverseTransformPoint(_bones[0].position).y;
            _heightScale = scalePelvisHeight && hipsHeight > 0.05f ? hipsHeight / ProtocolV1.RestPelvisHeight : 1;
            return true;
        }

        bool Fail(string why)
        {
            _rigError = why;
            _retarget = null;
            Debug.LogWarning("VirtooairAvatar on '" + name + "': " + why, this);
            return false;
        }

        void LateUpdate()
        {
            if (_client == null || _retarget == null) return;
            PoseFrame f;
            InterpolationBuffer buf = _client.Interpolation;
            if (buf != null)
            {
                if (!buf.Sample(MonoClock.NowNs(), (long)(interpolationDelayMs * 1e6), _sampled)) return;
                f = _sampled;
            }
            else if (!_client.LatestPose.TryTakeNewer(ref _seen, out f))
            {
                f = _last; // re-apply: an Animator may have overwritten the bones this frame
                if (f == null) return;
            }
            ApplyFrame(f);
        }

        /// <summary>Poses the rig from one frame (public for tests and for custom frame sources).</summary>
        public void ApplyFrame(PoseFrame f)
        {
            if (_retarget == null) return;
            _last = f;
            _retarget.Solve(f, _solved);
            Transform space = trackingSpace != null ? trackingSpace : transform.parent;
            Quaternion spaceRot = space != null ? space.rotation : Quaternion.identity;
            Transform hips = _bones[0];
            if (rootMotion == RootMotion.Full)
            {
                Vector3 p = UnityConvert.ToUnity(SmplRetarget.RootPosition(f, _heightScale));
                Vector3 world = space != null ? space.TransformPoint(p) : p;
                if (space != transform)
                {
                    Vector3 floor = space != null ? space.TransformPoint(new Vector3(p.x, 0, p.z)) : new Vector3(p.x, 0, p.z);
                    transform.position = floor;
                }
                for (int i = 0; i < _bones.Length; i++)
                    if (_bones[i] != null) _bones[i].rotation = spaceRot * UnityConvert.ToUnity(_solved[i]);
                hips.position = world;
            }
            else
            {
                hips.localPosition = _hipsRestLocal;
                for (int i = 0; i < _bones.Length; i++)
                    if (_bones[i] != null) _bones[i].rotation = spaceRot * UnityConvert.ToUnity(_solved[i]);
            }
        }

        [RuntimeInitializeOnLoadMethod(RuntimeInitializeLoadType.SubsystemRegistration)]
        static void HookQuit()
        {
            // Players and Enter-Play-Mode-without-domain-reload: no receive thread survives quitting.
            Application.quitting -= ZmtpSubscriber.StopAll;
            Application.quitting += ZmtpSubscriber.StopAll;
        }
    }
}
