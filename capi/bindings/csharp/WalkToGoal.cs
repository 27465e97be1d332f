// The C# binding's test program (run by tests/csharp.rs):
//
//   mono WalkToGoal.exe GOAL_BUNDLE [SECONDS]
//
// Loads the bundle, creates a character of it, sends it to a goal 5 m away and steps it at
// 60 Hz for up to SECONDS (default 20), reading its pose every step; then walks seven error
// paths and calls the rest of the API once. Prints one JSON line and exits 0 only if the
// goal was reached, every pose read was finite with unit quaternions, every error path threw
// an MmrlException with the library's message, and the rest behaved.

using System;
using System.Globalization;
using System.Runtime.InteropServices;
using System.Text;
using Mmrl;

static class WalkToGoal
{
    static string Json(string s)
    {
        if (s == null) return "null";
        var b = new StringBuilder("\"");
        foreach (char c in s)
        {
            if (c == '"' || c == '\\') b.Append('\\').Append(c);
            else if (c < ' ') b.AppendFormat("\\u{0:x4}", (int)c);
            else b.Append(c);
        }
        return b.Append('"').ToString();
    }

    static string Num(double v) { return v.ToString("R", CultureInfo.InvariantCulture); }

    static bool Finite(float v) { return !float.IsNaN(v) && !float.IsInfinity(v); }

    static bool Unit(float[] q, int at)
    {
        double n = Math.Sqrt(q[at] * q[at] + q[at + 1] * q[at + 1] + q[at + 2] * q[at + 2] + q[at + 3] * q[at + 3]);
        return Math.Abs(n - 1.0) < 1e-4;
    }

    /// The message of the MmrlException <paramref name="call"/> throws; null if it throws none.
    static string Refused(Action call)
    {
        try { call(); }
        catch (MmrlException e) { return e.Code == Native.MMRL_ERROR ? e.Message : null; }
        return null;
    }

    static int Main(string[] args)
    {
        if (args.Length < 1)
        {
            Console.Error.WriteLine("usage: WalkToGoal.exe GOAL_BUNDLE [SECONDS]");
            return 2;
        }
        double seconds = args.Length > 1 ? double.Parse(args[1], CultureInfo.InvariantCulture) : 20.0;
        const float goalX = 3f, goalZ = 4f, dt = 1f / 60f;

        Character c;
        using (Bundle bundle = Bundle.Load(args[0]))
            c = bundle.CreateCharacter(); // the bundle may go before its characters
        using (c)
        {
            Pose pose = c.NewPose();
            bool finite = true, unit = true;
            int reads = 0;
            double worstRootApart = 0;
            c.SetGoal(goalX, goalZ);
            MmrlState s = c.State;
            for (int i = 0; i < seconds / dt && s.HasGoal == 1; i++)
            {
                c.Step(dt);
                s = c.State;
                // The pose shown: its root is the state's; then the smooth one, as a game draws it.
                c.GetPose(pose);
                worstRootApart = Math.Max(worstRootApart,
                    Math.Max(Math.Abs(pose.RootPosition[0] - s.RootX), Math.Abs(pose.RootPosition[2] - s.RootZ)));
                c.GetInterpolatedPose(pose);
                reads += 2;
                foreach (float v in pose.RootPosition) finite &= Finite(v);
                foreach (float v in pose.LocalTranslations) finite &= Finite(v);
                foreach (float v in pose.LocalRotations) finite &= Finite(v);
                unit &= Unit(pose.RootRotation, 0);
                for (int j = 0; j < pose.JointCount; j++) unit &= Unit(pose.LocalRotations, 4 * j);
            }
            bool reached = s.HasGoal == 0 && s.GoalsReached == 1;
            double distance = Math.Sqrt((s.RootX - goalX) * (s.RootX - goalX) + (s.RootZ - goalZ) * (s.RootZ - goalZ));
            bool skeleton = c.JointCount > 0 && c.JointParent(0) == -1 && !string.IsNullOrEmpty(c.JointName(0));

            // Error paths: each throws the library's own reason, and the character goes on.
            string badBundle = Refused(() => Bundle.Load(args[0] + "/no-such-bundle"));
            string badCreate = Refused(() => Character.Load(args[0] + "/no-such-bundle"));
            string nanGoal = Refused(() => c.SetGoal(float.NaN, 1f));
            string negativeDt = Refused(() => c.Step(-0.1f));
            string wrongPose = Refused(() => c.GetPose(new Pose(pose.JointCount + 1)));
            string boxes = Refused(() => c.SetBoxes(new MmrlBox[] { new MmrlBox { HalfLength = 1f, HalfWidth = 1f } }));
            string level = Refused(() => c.SetStaticBoxes(new MmrlBox[] { new MmrlBox { HalfLength = 1f, HalfWidth = 1f } }));
            string path = Refused(() => c.SetPath(new float[] { 0f, 1f, 2f, 3f }, 1.3f));
            bool goesOn = Refused(() => c.Step(dt)) == null;
            bool errors = !string.IsNullOrEmpty(badBundle) && badBundle == badCreate && !string.IsNullOrEmpty(nanGoal)
                && negativeDt != null && negativeDt.Contains("dt")
                && wrongPose != null && wrongPose.Contains("joints")
                && boxes != null && boxes.Contains("no obstacles")
                && level != null && level.Contains("no obstacles")
                && path != null && path.Contains("follows no path") && goesOn;

            // The rest of the API: the structs' sizes as in C, an engine's own policy loop
            // (observe, then a zero action), a reset and a cleared goal.
            bool layout = Marshal.SizeOf(typeof(MmrlBox)) == 28 && Marshal.SizeOf(typeof(MmrlState)) == 56;
            c.Reset(1f, 2f, 0.5f, -1);
            float[] observation = new float[c.ObservationSize];
            c.Observe(observation);
            c.StepWithAction(new float[c.ActionSize]);
            c.SetGoal(1f, 6f);
            c.ClearGoal();
            MmrlState after = c.State;
            bool rest = observation.Length > 0 && Array.TrueForAll(observation, Finite)
                && Math.Abs(after.TimeS - 0.2) < 1e-6 && after.HasGoal == 0;

            bool ok = reached && finite && unit && skeleton && worstRootApart < 1e-4 && errors && layout && rest;
            Console.WriteLine("{" + string.Join(",", new[] {
                "\"version\":" + Json(Character.Version),
                "\"joints\":" + c.JointCount,
                "\"top_joint\":" + Json(c.JointName(0)),
                "\"pose_reads\":" + reads,
                "\"joints_finite\":" + (finite ? "true" : "false"),
                "\"quaternions_unit\":" + (unit ? "true" : "false"),
                "\"pose_root_from_state_m\":" + Num(worstRootApart),
                "\"goal\":[" + Num(goalX) + "," + Num(goalZ) + "]",
                "\"root\":[" + Num(s.RootX) + "," + Num(s.RootZ) + "]",
                "\"distance_m\":" + Num(distance),
                "\"time_s\":" + Num(s.TimeS),
                "\"reached\":" + (reached ? "true" : "false"),
                "\"error_bad_bundle\":" + Json(badBundle),
                "\"error_nan_goal\":" + Json(nanGoal),
                "\"error_negative_dt\":" + Json(negativeDt),
                "\"error_wrong_pose\":" + Json(wrongPose),
                "\"error_boxes\":" + Json(boxes),
                "\"error_path\":" + Json(path),
                "\"errors_ok\":" + (errors ? "true" : "false"),
                "\"struct_layout_ok\":" + (layout ? "true" : "false"),
                "\"observation_size\":" + observation.Length,
                "\"rest_of_api_ok\":" + (rest ? "true" : "false"),
                "\"ok\":" + (ok ? "true" : "false"),
            }) + "}");
            return ok ? 0 : 1;
        }
    }
}
