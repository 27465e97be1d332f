// mmrl for C# (.NET, Mono, Unity): P/Invoke declarations of every function of
// capi/include/mmrl.h, and a small wrapper (Bundle, Character, Pose) that turns every
// error code into an MmrlException carrying the library's own message.
//
// The native library is libmmrl_runtime.so (Linux), libmmrl_runtime.dylib (macOS) or
// mmrl_runtime.dll (Windows), from `cargo build --profile dist -p mmrl-runtime`; the
// runtime finds it by the name "mmrl_runtime" (beside the executable, on LD_LIBRARY_PATH,
// or in a Unity project's Assets/Plugins).
//
// Axes: mmrl is right-handed, Y up, in metres; the character faces +Z at heading 0,
// headings are radians about +Y, quaternions are (x, y, z, w). Into Unity (left-handed,
// Y up, m), the maps of docs/engine.md, exact (checked on random rotations as M R Mᵀ):
//   position from mmrl's (x, y, z):           (x, y, -z)
//   quaternion from mmrl's (x, y, z, w):      (-x, -y, z, w)
//   what you hand in (goals, path points, box centres and velocities), to mmrl: (x, y, -z)
// Apply them to the root and to every joint's local translation and rotation alike. A
// heading you pass in is atan2(x, z) of the direction, once that direction is in mmrl's
// frame.
//
// Handles are independent; use each from one thread at a time. A Bundle is immutable:
// characters created from it may each run on a thread of their own.

using System;
using System.Runtime.InteropServices;
using System.Text;

namespace Mmrl
{
    /// <summary>An obstacle: an oriented box on the ground moving at constant velocity (m, m/s, rad).</summary>
    [StructLayout(LayoutKind.Sequential)]
    public struct MmrlBox
    {
        public float CenterX, CenterZ;
        /// <summary>Half its length, along <see cref="Heading"/>.</summary>
        public float HalfLength;
        public float HalfWidth;
        /// <summary>The direction of its length, radians about +Y; 0: along +Z.</summary>
        public float Heading;
        public float VelocityX, VelocityZ;
    }

    /// <summary>The clock, the root, the goal and the counters (mmrl_get_state).</summary>
    [StructLayout(LayoutKind.Sequential)]
    public struct MmrlState
    {
        /// <summary>Seconds played since the last reset.</summary>
        public double TimeS;
        /// <summary>The root on the ground.</summary>
        public float RootX, RootZ;
        /// <summary>Radians about +Y, 0 facing +Z.</summary>
        public float Heading;
        /// <summary>1 while walking to a goal; a goal reached is cleared.</summary>
        public int HasGoal;
        public float GoalX, GoalZ;
        public ulong GoalsReached;
        /// <summary>Contacts with a box; the character carries on.</summary>
        public ulong Collisions;
        /// <summary>The motion database frame shown.</summary>
        public long DatabaseFrame;
    }

    /// <summary>The raw C API, one declaration per function of mmrl.h. Strings go in as
    /// NUL-terminated UTF-8 bytes (<see cref="Native.Utf8"/>); strings come out as pointers
    /// owned by the library (<see cref="Native.Text"/>).</summary>
    public static class Native
    {
        public const string Library = "mmrl_runtime";
        public const int MMRL_OK = 0;
        public const int MMRL_ERROR = -1;
        public const int MMRL_NULL_HANDLE = -2;

        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern IntPtr mmrl_version();

        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern CharacterHandle mmrl_create(byte[] bundleDir, byte[] error, UIntPtr errorLen);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern void mmrl_destroy(IntPtr character);

        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern BundleHandle mmrl_load_bundle(byte[] bundleDir, byte[] error, UIntPtr errorLen);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern CharacterHandle mmrl_create_from_bundle(BundleHandle bundle, byte[] error, UIntPtr errorLen);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern void mmrl_free_bundle(IntPtr bundle);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern IntPtr mmrl_last_error(CharacterHandle character);

        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern int mmrl_reset(CharacterHandle character, float x, float z, float heading, long frame);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern int mmrl_set_goal(CharacterHandle character, float x, float z);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern int mmrl_clear_goal(CharacterHandle character);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern int mmrl_set_path(CharacterHandle character, float[] points, UIntPtr count, float speed);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern int mmrl_set_boxes(CharacterHandle character, MmrlBox[] boxes, UIntPtr count);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern int mmrl_set_static_boxes(CharacterHandle character, MmrlBox[] boxes, UIntPtr count);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern int mmrl_step(CharacterHandle character, float dt);

        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern UIntPtr mmrl_observation_size(CharacterHandle character);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern UIntPtr mmrl_action_size(CharacterHandle character);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern int mmrl_observe(CharacterHandle character, [Out] float[] output, UIntPtr len);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern int mmrl_step_with_action(CharacterHandle character, float[] action, UIntPtr len);

        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern UIntPtr mmrl_joint_count(CharacterHandle character);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern IntPtr mmrl_joint_name(CharacterHandle character, UIntPtr joint);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern int mmrl_joint_parent(CharacterHandle character, UIntPtr joint);

        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern int mmrl_get_pose(CharacterHandle character, [Out] float[] rootPosition,
            [Out] float[] rootRotation, [Out] float[] localRotations, [Out] float[] localTranslations,
            UIntPtr joints);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern int mmrl_get_interpolated_pose(CharacterHandle character, [Out] float[] rootPosition,
            [Out] float[] rootRotation, [Out] float[] localRotations, [Out] float[] localTranslations,
            UIntPtr joints);
        [DllImport(Library, CallingConvention = CallingConvention.Cdecl)]
        public static extern int mmrl_get_state(CharacterHandle character, out MmrlState state);

        /// <summary>A NUL-terminated UTF-8 copy of <paramref name="text"/> (null stays null).</summary>
        public static byte[] Utf8(string text)
        {
            if (text == null) return null;
            byte[] bytes = Encoding.UTF8.GetBytes(text);
            byte[] terminated = new byte[bytes.Length + 1];
            Array.Copy(bytes, terminated, bytes.Length);
            return terminated;
        }

        /// <summary>The NUL-terminated UTF-8 text at <paramref name="text"/> (null for NULL).</summary>
        public static string Text(IntPtr text)
        {
            if (text == IntPtr.Zero) return null;
            int n = 0;
            while (Marshal.ReadByte(text, n) != 0) n++;
            byte[] bytes = new byte[n];
            Marshal.Copy(text, bytes, 0, n);
            return Encoding.UTF8.GetString(bytes);
        }

        /// <summary>The text the library wrote into an error buffer, up to its NUL.</summary>
        public static string Text(byte[] buffer)
        {
            int n = Array.IndexOf(buffer, (byte)0);
            return Encoding.UTF8.GetString(buffer, 0, n < 0 ? buffer.Length : n);
        }
    }

    /// <summary>An MmrlBundle*: freed with mmrl_free_bundle.</summary>
    public sealed class BundleHandle : SafeHandle
    {
        public BundleHandle() : base(IntPtr.Zero, true) { }
        public override bool IsInvalid { get { return handle == IntPtr.Zero; } }
        protected override bool ReleaseHandle()
        {
            Native.mmrl_free_bundle(handle);
            return true;
        }
    }

    /// <summary>An MmrlCharacter*: freed with mmrl_destroy.</summary>
    public sealed class CharacterHandle : SafeHandle
    {
        public CharacterHandle() : base(IntPtr.Zero, true) { }
        public override bool IsInvalid { get { return handle == IntPtr.Zero; } }
        protected override bool ReleaseHandle()
        {
            Native.mmrl_destroy(handle);
            return true;
        }
    }

    /// <summary>A call the library refused: <see cref="Exception.Message"/> is the library's own
    /// reason (mmrl_last_error, or the error buffer of a load), <see cref="Code"/> its code
    /// (MMRL_ERROR, MMRL_NULL_HANDLE). The handle goes on: nothing is fatal.</summary>
    public class MmrlException : Exception
    {
        public int Code { get; private set; }
        public MmrlException(int code, string message) : base(message) { Code = code; }
    }

    /// <summary>A pose in caller-owned arrays, filled by <see cref="Character.GetPose"/> (no
    /// allocation per frame). The top joint's local transform is relative to the root; every
    /// other joint's to its parent.</summary>
    public sealed class Pose
    {
        /// <summary>The root's position (x, y, z).</summary>
        public readonly float[] RootPosition = new float[3];
        /// <summary>The root's rotation (x, y, z, w).</summary>
        public readonly float[] RootRotation = new float[4];
        /// <summary>Each joint's local rotation, 4 numbers (x, y, z, w) per joint.</summary>
        public readonly float[] LocalRotations;
        /// <summary>Each joint's local translation, 3 numbers per joint.</summary>
        public readonly float[] LocalTranslations;
        public int JointCount { get { return LocalRotations.Length / 4; } }

        public Pose(int joints)
        {
            LocalRotations = new float[4 * joints];
            LocalTranslations = new float[3 * joints];
        }
    }

    /// <summary>A bundle (the folder `mmrl export` writes) loaded once, for many characters:
    /// each <see cref="CreateCharacter"/> takes a couple of ms and a few hundred kB, where
    /// <see cref="Character.Load"/> loads the whole bundle again. Immutable; it may be
    /// disposed before its characters.</summary>
    public sealed class Bundle : IDisposable
    {
        const int ErrorLength = 1024;
        internal readonly BundleHandle Handle;

        Bundle(BundleHandle handle) { Handle = handle; }

        /// <summary>Loads and checks the bundle in <paramref name="directory"/>.</summary>
        /// <exception cref="MmrlException">The folder is no bundle, or a file is damaged.</exception>
        public static Bundle Load(string directory)
        {
            byte[] error = new byte[ErrorLength];
            BundleHandle h = Native.mmrl_load_bundle(Native.Utf8(directory), error, (UIntPtr)error.Length);
            if (h.IsInvalid) throw new MmrlException(Native.MMRL_ERROR, Native.Text(error));
            return new Bundle(h);
        }

        /// <summary>A character of this bundle, at the origin facing +Z, standing.</summary>
        public Character CreateCharacter()
        {
            byte[] error = new byte[ErrorLength];
            CharacterHandle h = Native.mmrl_create_from_bundle(Handle, error, (UIntPtr)error.Length);
            if (h.IsInvalid) throw new MmrlException(Native.MMRL_ERROR, Native.Text(error));
            return new Character(h);
        }

        public void Dispose() { Handle.Dispose(); }
    }

    /// <summary>A character steered by the bundle's policy through motion matching. Give it goals,
    /// a path or boxes, <see cref="Step"/> it by the game's frame time, read its pose.</summary>
    public sealed class Character : IDisposable
    {
        const int ErrorLength = 1024;
        /// <summary>The raw handle, for calls of <see cref="Native"/>.</summary>
        public readonly CharacterHandle Handle;
        readonly string[] names;
        readonly int[] parents;

        internal Character(CharacterHandle handle)
        {
            Handle = handle;
            int n = (int)Native.mmrl_joint_count(handle);
            names = new string[n];
            parents = new int[n];
            for (int j = 0; j < n; j++)
            {
                names[j] = Native.Text(Native.mmrl_joint_name(handle, (UIntPtr)j));
                parents[j] = Native.mmrl_joint_parent(handle, (UIntPtr)j);
            }
        }

        /// <summary>Loads the bundle in <paramref name="directory"/> for this one character
        /// (mmrl_create); for many, see <see cref="Bundle"/>.</summary>
        /// <exception cref="MmrlException">The folder is no bundle, or a file is damaged.</exception>
        public static Character Load(string directory)
        {
            byte[] error = new byte[ErrorLength];
            CharacterHandle h = Native.mmrl_create(Native.Utf8(directory), error, (UIntPtr)error.Length);
            if (h.IsInvalid) throw new MmrlException(Native.MMRL_ERROR, Native.Text(error));
            return new Character(h);
        }

        /// <summary>The library's version, e.g. "0.1.0".</summary>
        public static string Version { get { return Native.Text(Native.mmrl_version()); } }

        void Check(int code)
        {
            if (code == Native.MMRL_OK) return;
            throw new MmrlException(code, Native.Text(Native.mmrl_last_error(Handle)));
        }

        /// <summary>Joints of the skeleton.</summary>
        public int JointCount { get { return names.Length; } }
        /// <summary>Joint <paramref name="joint"/>'s name.</summary>
        public string JointName(int joint) { return names[joint]; }
        /// <summary>Joint <paramref name="joint"/>'s parent; -1 for the top joint, whose parent is the root.</summary>
        public int JointParent(int joint) { return parents[joint]; }

        /// <summary>Places the character at (x, z) facing <paramref name="heading"/> in database
        /// frame <paramref name="frame"/> (negative: the calmest), with no goal and no boxes.</summary>
        public void Reset(float x, float z, float heading = 0f, long frame = -1)
        {
            Check(Native.mmrl_reset(Handle, x, z, heading, frame));
        }

        /// <summary>Walks to ground (x, z): a straight path at the last path's speed (1.3 m/s before any).</summary>
        public void SetGoal(float x, float z) { Check(Native.mmrl_set_goal(Handle, x, z)); }

        /// <summary>Stops walking: the character stands where it is.</summary>
        public void ClearGoal() { Check(Native.mmrl_clear_goal(Handle)); }

        /// <summary>Path task: follows the path through the points (x0, z0, x1, z1, ...; at most
        /// 10,000) at <paramref name="speed"/> m/s (0 to 10); its end counts as a goal reached.</summary>
        public void SetPath(float[] points, float speed)
        {
            if (points != null && points.Length % 2 != 0)
                throw new ArgumentException("points: x and z of each point, an even count", "points");
            int count = points == null ? 0 : points.Length / 2;
            Check(Native.mmrl_set_path(Handle, points, (UIntPtr)count, speed));
        }

        /// <summary>Obstacle task: replaces the boxes; they move on at their velocities until the next call.</summary>
        public void SetBoxes(MmrlBox[] boxes)
        {
            int count = boxes == null ? 0 : boxes.Length;
            Check(Native.mmrl_set_boxes(Handle, boxes, (UIntPtr)count));
        }

        /// <summary>Obstacle task: the level's still boxes (velocity 0), handed over once and kept
        /// across resets; the character sees those near it beside the moving ones of SetBoxes.</summary>
        public void SetStaticBoxes(MmrlBox[] boxes)
        {
            int count = boxes == null ? 0 : boxes.Length;
            Check(Native.mmrl_set_static_boxes(Handle, boxes, (UIntPtr)count));
        }

        /// <summary>Advances the clock by <paramref name="dt"/> seconds (0 to 1). The policy is
        /// queried every control step (0.2 s); the pose shown changes at 30 fps.</summary>
        public void Step(float dt) { Check(Native.mmrl_step(Handle, dt)); }

        /// <summary>Numbers in the policy's input, for engines that run policy.onnx themselves.</summary>
        public int ObservationSize { get { return (int)Native.mmrl_observation_size(Handle); } }
        /// <summary>Numbers in the policy's action.</summary>
        public int ActionSize { get { return (int)Native.mmrl_action_size(Handle); } }

        /// <summary>Writes the policy's input now into <paramref name="observation"/> (of <see cref="ObservationSize"/>).</summary>
        public void Observe(float[] observation)
        {
            int len = observation == null ? 0 : observation.Length;
            Check(Native.mmrl_observe(Handle, observation, (UIntPtr)len));
        }

        /// <summary>Plays one whole control step (0.2 s) with the action your run of policy.onnx gave.</summary>
        public void StepWithAction(float[] action)
        {
            int len = action == null ? 0 : action.Length;
            Check(Native.mmrl_step_with_action(Handle, action, (UIntPtr)len));
        }

        /// <summary>A pose of this skeleton's size, to fill each frame.</summary>
        public Pose NewPose() { return new Pose(JointCount); }

        /// <summary>The pose shown now (it changes at the motion's 30 fps) into <paramref name="pose"/>.</summary>
        public void GetPose(Pose pose)
        {
            Check(Native.mmrl_get_pose(Handle, pose.RootPosition, pose.RootRotation, pose.LocalRotations,
                pose.LocalTranslations, (UIntPtr)pose.JointCount));
        }

        /// <summary>The pose blended between the last two frames shown, 1/30 s behind: smooth at
        /// any render rate. Draw this one when rendering faster than 30 Hz.</summary>
        public void GetInterpolatedPose(Pose pose)
        {
            Check(Native.mmrl_get_interpolated_pose(Handle, pose.RootPosition, pose.RootRotation,
                pose.LocalRotations, pose.LocalTranslations, (UIntPtr)pose.JointCount));
        }

        /// <summary>The clock, the root, the goal and the counters.</summary>
        public MmrlState State
        {
            get
            {
                MmrlState s;
                Check(Native.mmrl_get_state(Handle, out s));
                return s;
            }
        }

        public void Dispose() { Handle.Dispose(); }
    }
}
