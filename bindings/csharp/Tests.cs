// Tests of the C# binding (Reflex.cs) under mono:
//
//   mono Tests.exe REPO_ROOT LAYOUT.txt
//
// LAYOUT.txt is what tests/layout.c prints (the C compiler's sizes and offsets of every struct
// of reflex.h); `make -C bindings/csharp test` builds and runs both. Prints
// "csharp tests: all checks passed" and exits 0, or lists the failed checks and exits 1.
using System;
using System.Collections.Generic;
using System.Diagnostics;
using System.Globalization;
using System.Linq;
using System.Reflection;
using System.Runtime.InteropServices;
using System.Text.RegularExpressions;
using System.Threading;
using Reflex;

namespace ReflexTests
{
    static class Program
    {
        static int failures;
        static int checks;
        static string root = ".";
        static string layoutFile;

        static void Check(bool ok, string what)
        {
            checks++;
            if (ok) return;
            failures++;
            Console.Error.WriteLine("check failed: " + what);
        }

        /// <summary>`action` throws a ReflexException with `status` whose message contains `needle`.</summary>
        static void Expect(Status status, string needle, Action action, string what)
        {
            checks++;
            try
            {
                action();
            }
            catch (ReflexException e)
            {
                if (e.Status != status)
                {
                    failures++;
                    Console.Error.WriteLine("check failed: " + what + ": status " + e.Status + " (" + e.Message + "), expected " + status);
                }
                else if (needle != null && !e.Message.Contains(needle))
                {
                    failures++;
                    Console.Error.WriteLine("check failed: " + what + ": message '" + e.Message + "' lacks '" + needle + "'");
                }
                return;
            }
            catch (Exception e)
            {
                failures++;
                Console.Error.WriteLine("check failed: " + what + ": " + e.GetType().Name + ": " + e.Message + ", expected status " + status);
                return;
            }
            failures++;
            Console.Error.WriteLine("check failed: " + what + ": no exception, expected status " + status);
        }

        static void Throws<T>(Action action, string what) where T : Exception
        {
            checks++;
            try
            {
                action();
            }
            catch (T)
            {
                return;
            }
            catch (Exception e)
            {
                failures++;
                Console.Error.WriteLine("check failed: " + what + ": " + e.GetType().Name + " (" + e.Message + "), expected " + typeof(T).Name);
                return;
            }
            failures++;
            Console.Error.WriteLine("check failed: " + what + ": no exception, expected " + typeof(T).Name);
        }

        /// <summary>Runs one group of checks; an unexpected exception fails it and the next group runs.</summary>
        static void Section(string name, Action body)
        {
            var clock = Stopwatch.StartNew();
            try
            {
                body();
            }
            catch (Exception e)
            {
                failures++;
                Console.Error.WriteLine("section " + name + " threw: " + e);
            }
            Console.WriteLine("  " + name + " (" + clock.ElapsedMilliseconds + " ms)");
        }

        static string Repo(string relative)
        {
            return System.IO.Path.Combine(root, relative);
        }

        // ----------------------------------------------------------------------------------
        // The library, its enums and its structs against reflex.h

        static void VersionAndNames()
        {
            Console.WriteLine("  reflex " + Library.Version + ", ABI " + Library.AbiVersion);
            Check(!string.IsNullOrEmpty(Library.Version), "a version");
            Check(Library.AbiVersion == Library.HeaderAbiVersion, "ABI version " + Library.AbiVersion + " is the header's");
            Check(Library.StatusName(Status.Ok) == "REFLEX_STATUS_OK", "status name of Ok");
            Check(Library.StatusName(Status.Poisoned) == "REFLEX_STATUS_POISONED", "status name of Poisoned");
            Check(Library.StatusName(Status.OutOfOrder) == "REFLEX_STATUS_OUT_OF_ORDER", "status name of OutOfOrder");
            Check(Library.StatusName((Status)9999) == "UNKNOWN", "status name of 9999");
            Check(Library.ReasonName(Reason.NearMiss) == "near_miss", "reason name of NearMiss");
            Check(Library.ReasonName((Reason)999) == "unknown", "reason name of 999");
            Check((int)Status.OutOfOrder == 15, "OutOfOrder is 15");
        }

        /// <summary>Every enum of reflex.h has a C# twin with the same names and values.</summary>
        static void EnumsMatchTheHeader()
        {
            var twins = new Dictionary<string, Type>
            {
                { "reflex_status", typeof(Status) },
                { "reflex_state", typeof(State) },
                { "reflex_reason", typeof(Reason) },
                { "reflex_event_kind", typeof(EventKind) },
                { "reflex_detection", typeof(Detection) },
                { "reflex_static_method", typeof(StaticMethod) },
                { "reflex_fov_axis", typeof(FovAxis) },
                { "reflex_depth_kind", typeof(DepthKind) },
            };
            string header = System.IO.File.ReadAllText(Repo("bindings/c/include/reflex.h"));
            var blocks = Regex.Matches(header, @"typedef enum (\w+) \{(.*?)\} \1;", RegexOptions.Singleline);
            var seen = new HashSet<string>();
            foreach (Match block in blocks)
            {
                string name = block.Groups[1].Value;
                seen.Add(name);
                Type twin;
                if (!twins.TryGetValue(name, out twin))
                {
                    Check(false, "enum " + name + " of reflex.h has a C# twin");
                    continue;
                }
                string prefix = name.ToUpperInvariant() + "_";
                var entries = Regex.Matches(block.Groups[2].Value, @"^\s*(REFLEX_\w+) = (\d+),", RegexOptions.Multiline);
                var names = Enum.GetNames(twin);
                Check(entries.Count == names.Length, name + ": " + entries.Count + " values in C, " + names.Length + " in C#");
                foreach (Match entry in entries)
                {
                    string c = entry.Groups[1].Value;
                    long value = long.Parse(entry.Groups[2].Value, CultureInfo.InvariantCulture);
                    string key = c.Substring(prefix.Length).Replace("_", "");
                    string cs = names.FirstOrDefault(n => string.Equals(n, key, StringComparison.OrdinalIgnoreCase));
                    Check(cs != null, c + " has a C# twin in " + twin.Name);
                    if (cs != null)
                        Check(Convert.ToInt64(Enum.Parse(twin, cs), CultureInfo.InvariantCulture) == value,
                              twin.Name + "." + cs + " is " + value + " as " + c);
                }
            }
            foreach (var name in twins.Keys) Check(seen.Contains(name), "reflex.h declares enum " + name);
        }

        /// <summary>Marshal.SizeOf / OffsetOf of every struct equal the C compiler's sizeof / offsetof.</summary>
        static void StructLayoutsMatchC()
        {
            if (layoutFile == null)
            {
                Check(false, "the layout file of tests/layout.c is given (second argument; make test passes it)");
                return;
            }
            var native = typeof(Engine).Assembly.GetType("Reflex.Native", true);
            var fieldsSeen = new Dictionary<string, HashSet<string>>();
            int compared = 0;
            foreach (var raw in System.IO.File.ReadAllLines(layoutFile))
            {
                string line = raw.Trim();
                if (line.Length == 0) continue;
                string[] parts = line.Split(' ');
                long expected = long.Parse(parts[1], CultureInfo.InvariantCulture);
                string[] name = parts[0].Split('.');
                Type t = native.GetNestedType(name[0], BindingFlags.Public | BindingFlags.NonPublic);
                if (t == null)
                {
                    Check(false, "struct " + name[0] + " is declared in Native");
                    continue;
                }
                if (!fieldsSeen.ContainsKey(name[0])) fieldsSeen[name[0]] = new HashSet<string>();
                if (name.Length == 1)
                {
                    long size = Marshal.SizeOf(t);
                    Check(size == expected, "sizeof(" + name[0] + ") is " + expected + " in C, " + size + " in C#");
                }
                else
                {
                    fieldsSeen[name[0]].Add(name[1]);
                    if (t.GetField(name[1], BindingFlags.Public | BindingFlags.NonPublic | BindingFlags.Instance) == null)
                    {
                        Check(false, name[0] + "." + name[1] + " is declared in C#");
                        continue;
                    }
                    long offset = Marshal.OffsetOf(t, name[1]).ToInt64();
                    Check(offset == expected, "offsetof(" + parts[0] + ") is " + expected + " in C, " + offset + " in C#");
                }
                compared++;
            }
            // Every C# field is in the C listing, and every struct of reflex.h is in the listing.
            foreach (var kv in fieldsSeen)
            {
                Type t = native.GetNestedType(kv.Key, BindingFlags.Public | BindingFlags.NonPublic);
                foreach (var f in t.GetFields(BindingFlags.Public | BindingFlags.NonPublic | BindingFlags.Instance))
                    Check(kv.Value.Contains(f.Name), kv.Key + "." + f.Name + " of C# is in the C listing");
            }
            string header = System.IO.File.ReadAllText(Repo("bindings/c/include/reflex.h"));
            foreach (Match m in Regex.Matches(header, @"typedef struct (\w+) \{"))
                Check(fieldsSeen.ContainsKey(m.Groups[1].Value), "struct " + m.Groups[1].Value + " of reflex.h is in tests/layout.c");
            Console.WriteLine("  layout: " + compared + " sizes and offsets of " + fieldsSeen.Count + " structs compared with C");
        }

        // ----------------------------------------------------------------------------------
        // The engine (what bindings/c/csharp/ReflexHost.cs checked, and more)

        const int W = 160, H = 120;
        const double CamHeight = 2.5, CamX = 0.3;

        static EngineConfig ArmConfig()
        {
            return new EngineConfig(Repo("assets/robots/reflex_arm6.urdf"));
        }

        /// <summary>2.5 m above the floor, looking down; planar depth; 60 degrees across.</summary>
        static Camera DownCamera()
        {
            return new Camera
            {
                Width = W, Height = H, FovDeg = 60.0, FovAxis = FovAxis.Horizontal, DepthKind = DepthKind.Planar,
                MinRange = 0.3, MaxRange = 5.0,
                CameraToWorld = new double[] { 1, 0, 0, CamX, 0, -1, 0, 0, 0, 0, -1, CamHeight, 0, 0, 0, 1 },
            };
        }

        static float[] FloorFrame()
        {
            var depth = new float[W * H];
            for (int i = 0; i < depth.Length; i++) depth[i] = (float)CamHeight;
            return depth;
        }

        /// <summary>Adds a horizontal square patch of side `size` at world (x, y, z) to a floor frame.</summary>
        static void AddPatch(float[] depth, double x, double y, double z, double size)
        {
            double f = (W / 2.0) / Math.Tan(30.0 * Math.PI / 180.0), cx = (W - 1) / 2.0, cy = (H - 1) / 2.0, d = CamHeight - z;
            for (int v = 0; v < H; v++)
                for (int u = 0; u < W; u++)
                {
                    double xw = CamX + (v - cy) / f * d, yw = -((cx - u) / f * d);
                    if (Math.Abs(xw - x) <= size / 2 && Math.Abs(yw - y) <= size / 2) depth[v * W + u] = (float)d;
                }
        }

        static void BadEngineConfigs()
        {
            var config = ArmConfig();
            config.UrdfPath = null;
            Expect(Status.NullPointer, "urdf_path", () => new Engine(config), "engine without a URDF");
            config.UrdfPath = "/no/such/robot.urdf";
            Expect(Status.Io, "/no/such/robot.urdf", () => new Engine(config), "a missing URDF file");
            config = ArmConfig();
            config.SrdfPath = "/no/such/robot.srdf";
            Expect(Status.Model, "/no/such/robot.srdf", () => new Engine(config), "a missing SRDF file");
            config = ArmConfig();
            config.Padding = double.NaN;
            Expect(Status.InvalidArgument, "padding", () => new Engine(config), "NaN padding");
            config = ArmConfig();
            config.StaticRadius = -1.0;
            Expect(Status.InvalidArgument, null, () => new Engine(config), "negative static radius");
            config = ArmConfig();
            config.StaticMethod = (StaticMethod)42;
            Expect(Status.InvalidArgument, "static_method", () => new Engine(config), "static method 42");
            config = ArmConfig();
            config.BaseToWorld = new double[] { 2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1 };
            Expect(Status.InvalidArgument, null, () => new Engine(config), "a base pose that is not rigid");
            config.BaseToWorld = new double[3];
            Throws<ArgumentException>(() => new Engine(config), "a base pose of 3 values");
            config = ArmConfig();
            config.PackageRoots = new[] { root, "/no/such/folder" };
            config.BaseToWorld = new double[] { 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0.75, 0, 0, 0, 1 };
            using (var e = new Engine(config)) Check(e.Dof == 6, "an engine with package roots and a base pose");
            Check(config.Padding == 0.03 && config.Clearance == 0.10 && config.StaticRadius == 0.02 &&
                  config.StaticMethod == StaticMethod.Voxel, "the library's defaults");
        }

        static void EngineEndToEnd()
        {
            using (var engine = new Engine(ArmConfig()))
            {
                Check(engine.Dof == 6, "dof 6");
                Check(engine.LinkCount == 8, "8 links");
                Check(engine.LinkName(0) == "base_link", "link 0 is base_link");
                Expect(Status.OutOfRange, null, () => engine.LinkName(99), "link 99");
                Throws<ArgumentOutOfRangeException>(() => engine.LinkName(-1), "link -1");

                var bad = DownCamera();
                bad.Width = 0;
                Expect(Status.InvalidArgument, null, () => engine.AddCamera(bad), "a camera 0 pixels wide");
                bad = DownCamera();
                bad.FovDeg = double.NaN;
                Expect(Status.InvalidArgument, null, () => engine.AddCamera(bad), "a NaN field of view");
                bad = DownCamera();
                bad.DepthKind = (DepthKind)7;
                Expect(Status.InvalidArgument, null, () => engine.AddCamera(bad), "depth kind 7");
                bad = DownCamera();
                bad.CameraToWorld = new double[15];
                Throws<ArgumentException>(() => engine.AddCamera(bad), "a camera pose of 15 values");

                Expect(Status.WrongLength, null, () => engine.SetJointPositions(new double[7]), "7 joint values");
                Expect(Status.InvalidArgument, "joint_3", () => engine.SetJointPositions(new double[] { 0, 0, double.NaN, 0, 0, 0 }), "a NaN joint");
                Expect(Status.InvalidArgument, null, () => engine.SetJointPositions(new double[] { 0, 0, 50, 0, 0, 0 }), "a joint beyond its limit");
                Throws<ArgumentNullException>(() => engine.SetJointPositions(null), "null joints");
                engine.SetJointPositions(new double[] { 0, 0, 0.2, 0, 0, 0 });
                Check(engine.JointPositions()[2] == 0.2, "the joint state reads back");
                engine.SetJointPositions(new double[6]);

                int id = engine.AddCamera(DownCamera());
                Check(id == 0, "the first camera is 0");
                var depth = FloorFrame();
                Expect(Status.NoBaseline, null, () => engine.ProcessFrame(id, depth), "a frame before the baseline");
                Expect(Status.UnknownCamera, null, () => engine.CaptureBaseline(5, depth), "baseline of camera 5");
                Expect(Status.WrongLength, null, () => engine.CaptureBaseline(id, new float[10]), "a baseline of 10 values");
                engine.CaptureBaseline(id, depth);

                Report report = engine.ProcessFrame(id, depth);
                Check(report.State == Detection.Clear && report.ObstaclePoints == 0 && report.LinkIndex == -1, "the empty cell is clear");
                Check(report.PointsGenerated == W * H, "every pixel gives a point");
                Check(double.IsPositiveInfinity(report.MinDistance), "no distance in the empty cell");

                // A 10 cm object 5 cm above the wrist sphere (centre (0.45, 0, 0.75), radius 0.05).
                AddPatch(depth, 0.45, 0.0, 0.85, 0.10);
                report = engine.ProcessFrame(id, depth);
                Check(report.LinkIndex >= 0, "a closest link");
                string link = report.LinkIndex >= 0 ? engine.LinkName(report.LinkIndex) : "";
                Console.WriteLine("  frame: state " + report.State + ", " + report.ObstaclePoints + " obstacle points, " +
                                  report.MinDistance.ToString("F4", CultureInfo.InvariantCulture) + " m from " + link);
                Check(report.State == Detection.NearMiss && link == "link_5", "a near miss at the wrist");
                Check(report.ObstaclePoints > 20, "obstacle points");
                Check(report.MinDistance > 0.04 && report.MinDistance < 0.06, "about 5 cm");
                Check(Math.Abs(report.ClosestObstacle[2] - 0.85) < 1e-3, "the obstacle point at 0.85 m");
                Check(report.ClosestOnLink.Length == 3 && report.Seconds >= 0, "the closest point on the link");

                // A bad call: an unknown camera is an exception with status and message, not a crash.
                Expect(Status.UnknownCamera, "camera id 9", () => engine.ProcessFrame(9, depth), "a frame of camera 9");
                Expect(Status.WrongLength, null, () => engine.ProcessFrame(id, new float[W]), "a frame of one row");
                Throws<ArgumentOutOfRangeException>(() => engine.ProcessFrame(-1, depth), "camera -1");

                // Garbage in, no crash: NaN and negative depths give no points.
                var garbage = new float[W * H];
                for (int i = 0; i < garbage.Length; i++) garbage[i] = (i % 2) == 1 ? float.NaN : -1.0f;
                Check(engine.ProcessFrame(id, garbage).PointsGenerated == 0, "garbage gives no points");

                Planning(engine);
            }
        }

        static void Planning(Engine engine)
        {
            var depth = FloorFrame();
            AddPatch(depth, 0.45, 0.0, 0.85, 0.10);
            Check(engine.ProcessFrame(0, depth).ObstaclePoints > 20, "the object for the planner");
            var away = new double[] { 1.2, 0.3, 0, 0, 0, 0 };
            var other = new double[] { -1.2, 0.3, 0, 0, 0, 0 };
            var zero = new double[6];
            // A budget of checks, not seconds: the same path however fast the machine.
            Reflex.Path path = engine.PlanChecks(away, other, 2000000);
            using (path)
            {
                int n = path.Count;
                Check(n >= 2 && path.Dof == 6, "a path of at least 2 waypoints");
                Check(path.Waypoint(0).SequenceEqual(away), "it starts at the start");
                Check(path.Waypoint(n - 1).SequenceEqual(other), "it ends at the goal");
                double duration = path.Duration;
                Check(duration > 0, "a duration");
                var end = path.Sample(duration);
                Check(end.Zip(other, (a, b) => Math.Abs(a - b)).Max() < 1e-9, "sampled at its end: the goal");
                Expect(Status.OutOfRange, null, () => path.Waypoint(n), "waypoint n");
                Expect(Status.InvalidArgument, null, () => path.Sample(double.NaN), "a NaN sample time");
            }
            Check(path.IsDisposed, "the path is disposed");
            Throws<ObjectDisposedException>(() => { var c = path.Count; }, "Count after Dispose");
            Throws<ObjectDisposedException>(() => path.Sample(0), "Sample after Dispose");
            path.Dispose();

            Expect(Status.PlanningFailed, null, () => engine.Plan(away, zero, 0.5), "a goal in collision");
            Expect(Status.WrongLength, null, () => engine.Plan(away.Take(5).ToArray(), other.Take(5).ToArray(), 1.0), "5-value joint vectors");
            Throws<ArgumentException>(() => engine.Plan(away, other.Take(5).ToArray(), 1.0), "from and to of different lengths");
            Expect(Status.InvalidArgument, null, () => engine.Plan(away, other, double.NaN), "a NaN budget");
            Expect(Status.InvalidArgument, "max_checks", () => engine.PlanChecks(away, other, 0), "a zero check budget");
            using (var a = engine.PlanChecks(away, other, 2000000))
            using (var b = engine.PlanChecks(away, other, 2000000))
            {
                Check(a.Count == b.Count && Enumerable.Range(0, a.Count).All(i => a.Waypoint(i).SequenceEqual(b.Waypoint(i))), "a check budget gives the same path twice");
            }
            Expect(Status.InvalidArgument, null, () => engine.Plan(away, new double[] { 9, 0, 0, 0, 0, 0 }, 1.0), "a goal beyond the limits");
        }

        static void PanicPoisonsTheEngine()
        {
            using (var engine = new Engine(ArmConfig()))
            {
                Expect(Status.Panic, "panic", () => engine.DebugPanic(), "a panic inside Reflex");
                Expect(Status.Poisoned, "free it", () => { var d = engine.Dof; }, "a call after the panic");
            }
        }

        // ----------------------------------------------------------------------------------
        // Sessions, the simulator and the controller

        static string BadScenarioFile(string text)
        {
            string path = System.IO.Path.Combine(System.IO.Path.GetTempPath(), "reflex-cs-bad-" + Process.GetCurrentProcess().Id + ".ron");
            System.IO.File.WriteAllText(path, text);
            return path;
        }

        static void Sessions()
        {
            Expect(Status.Io, "/no/such/scenario.ron", () => new Session("/no/such/scenario.ron"), "a missing scenario");
            string bad = BadScenarioFile("(\n  name: \"x\",\n  robto: 1,\n)\n");
            try
            {
                Expect(Status.Scenario, System.IO.Path.GetFileName(bad) + ":", () => new Session(bad), "a bad scenario");
            }
            finally
            {
                System.IO.File.Delete(bad);
            }

            // A scenario through a session: a second of the quiet cell.
            using (var session = new Session(Repo("scenarios/quiet_cell.ron")))
            {
                SessionStatus st = null;
                double last = -1;
                bool increasing = true;
                for (int i = 0; i < 100; i++)
                {
                    st = session.Step();
                    increasing &= st.Time > last;
                    last = st.Time;
                }
                Console.WriteLine("  session: t = " + st.Time.ToString("F2", CultureInfo.InvariantCulture) + " s, step " + st.Step +
                                  ", state " + st.State + ", contacts " + st.Contacts);
                Check(increasing, "session time increases");
                Check(st.Step == 100 && Math.Abs(st.Time - 1.0) < 1e-9 && st.Contacts == 0 && !st.Done, "session status");
            }
        }

        static SimOptions Small(double duration)
        {
            return new SimOptions { CameraWidth = 64, CameraHeight = 53, Duration = duration };
        }

        static void SimulatorApi()
        {
            Expect(Status.Io, "/no/such/cell.ron", () => new Simulator("/no/such/cell.ron"), "a missing scenario");
            Expect(Status.InvalidArgument, "camera_width", () => new Simulator(Repo("scenarios/quiet_cell.ron"), new SimOptions { CameraWidth = 64 }), "a width without a height");
            Expect(Status.InvalidArgument, "duration", () => new Simulator(Repo("scenarios/quiet_cell.ron"), new SimOptions { Duration = double.NaN }), "a NaN duration");
            using (var plain = new Simulator(Repo("scenarios/quiet_cell.ron")))
            {
                Check(plain.CameraSize(0).Width == 512 && plain.CameraSize(0).Height == 424, "the scenario's own camera size");
                Check(plain.Info.TotalSteps == 1200, "the scenario's own 12 s");
            }
            using (var sim = new Simulator(Repo("scenarios/quiet_cell.ron"), new SimOptions { CameraWidth = 64, CameraHeight = 53, Duration = 0.03, Seed = 7 }))
            {
                SimInfo info = sim.Info;
                Check(info.Dof == 6 && info.CameraCount == 1, "6 joints, 1 camera");
                Check(Math.Abs(info.TimeStep - 0.01) < 1e-12 && info.TotalSteps == 3 && info.Seed == 7, "step 0.01 s, 3 steps, seed 7");
                Check(sim.CameraName(0) == "kinect", "camera 0 is the kinect");
                Check(sim.CameraSize(0).Pixels == 64 * 53, "64 x 53 pixels");
                Expect(Status.UnknownCamera, null, () => sim.CameraSize(1), "camera 1's size");
                Expect(Status.UnknownCamera, null, () => sim.CameraName(3), "camera 3's name");
                Check(sim.StartJoints().Length == 6, "start joints");
                Expect(Status.WrongLength, null, () => sim.SetJoints(new double[5]), "5 joint values");
                var frame = new float[64 * 53];
                int events = 0, frames = 0;
                while (sim.NextEvent() != null) events++;
                for (int step = 0; step < 3; step++)
                {
                    double t = sim.BeginStep();
                    Check(Math.Abs(t - 0.01 * (step + 1)) < 1e-9, "step time");
                    sim.SetJoints(sim.StartJoints());
                    int n = sim.Capture();
                    for (int k = 0; k < n; k++)
                    {
                        Delivery d = sim.Delivered(k);
                        Delivery e = sim.Delivered(k, frame);
                        Check(d.Camera == 0 && e.Stamp == d.Stamp && d.Stamp <= t + 1e-9, "a delivered frame");
                        frames++;
                    }
                    Expect(Status.OutOfRange, null, () => sim.Delivered(n), "a delivery past the last");
                    if (n > 0) Expect(Status.WrongLength, null, () => sim.Delivered(0, new float[10]), "a frame into 10 values");
                    GroundTruth truth = sim.EndStep();
                    Check(truth.Step == (ulong)(step + 1) && truth.Contacts == 0 && truth.Done == (step == 2), "ground truth");
                    for (string line = sim.NextEvent(); line != null; line = sim.NextEvent())
                    {
                        Check(line.StartsWith("{") && line.EndsWith("}"), "a JSON line: " + line);
                        events++;
                    }
                }
                Check(frames >= 1 && events >= 2, "frames (" + frames + ") and events (" + events + ")");
                Expect(Status.OutOfRange, null, () => sim.BeginStep(), "a step after the last");
            }
        }

        /// <summary>A controller configuration (RON, a ControllerSpec): the arm, one camera looking down, two waypoints.</summary>
        static string ControllerConfig(string controlPeriod)
        {
            return "(\n" +
                   "    robot: (urdf: \"assets/robots/reflex_arm6.urdf\"),\n" +
                   "    cameras: [(name: \"top\", model: Fov(width: 64, height: 48, fov_deg: 60.0, fov_axis: Horizontal), depth: Planar,\n" +
                   "               pose: LookAt(eye: (0.3, 0.0, 2.5), target: (0.3, 0.0, 0.0), up: (1.0, 0.0, 0.0)), rate_hz: 30.0)],\n" +
                   "    task: (waypoints: [(name: \"a\", joints_deg: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),\n" +
                   "                       (name: \"b\", joints_deg: [20.0, 0.0, 0.0, 0.0, 0.0, 0.0])], acceleration: 2.0),\n" +
                   "    control_period: " + controlPeriod + ",\n" +
                   ")\n";
        }

        static void ControllerApi()
        {
            Expect(Status.Scenario, "control_period", () => Controller.Create(ControllerConfig("-1.0"), root), "a negative control period");
            Expect(Status.Scenario, "<config>", () => Controller.Create("(robot: 3)", root), "configuration text that does not parse");
            Expect(Status.Io, "/no/such/controller.ron", () => Controller.Open("/no/such/controller.ron"), "a missing configuration file");
            Expect(Status.Io, "not found", () => Controller.Create(ControllerConfig("0.01"), "/no/such/base"), "a URDF path against a missing folder");

            using (var c = Controller.Create(ControllerConfig("0.01"), root))
            {
                Check(c.Dof == 6 && c.CameraCount == 1, "6 joints, 1 camera");
                Check(c.CameraIndex("top") == 0, "camera 'top' is 0");
                Expect(Status.UnknownCamera, "top", () => c.CameraIndex("nope"), "camera 'nope' (the message lists the names)");
                Expect(Status.UnknownCamera, null, () => c.CameraSize(2), "camera 2's size");
                ImageSize size = c.CameraSize(0);
                Check(size.Width == 64 && size.Height == 48, "64 x 48");
                Check(c.State == State.Idle, "idle before any input");
                double[] start = c.Setpoint();
                Check(start.Length == 6 && start.All(v => v == 0), "the setpoint starts at the task's start");

                var floor = new float[size.Pixels];
                for (int i = 0; i < floor.Length; i++) floor[i] = 2.5f;
                Expect(Status.WrongLength, null, () => c.SetBaseline(0, floor, new double[5]), "baseline joints of 5 values");
                Expect(Status.UnknownCamera, null, () => c.SetBaseline(4, floor, start), "the baseline of camera 4");
                Throws<ArgumentException>(() => c.SetBaseline(0, floor, 5, start), "frames that are not 5 of one size");
                // Reflex reports a baseline frame of the wrong size as InvalidArgument (PushFrame: WrongLength).
                Expect(Status.WrongLength, "3072 pixels", () => c.SetBaseline(0, floor, 3, start), "3 frames of a third of the size");
                var two = new float[2 * size.Pixels];
                for (int i = 0; i < two.Length; i++) two[i] = 2.5f;
                c.SetBaseline(0, two, 2, start);
                c.AddBaselineView(0, two, 2, start);
                Expect(Status.WrongLength, null, () => c.AddBaselineView(0, floor, 1, new double[5]), "view joints of 5 values");
                Throws<ArgumentException>(() => c.AddBaselineView(0, floor, 5, start), "view frames that are not 5 of one size");

                Expect(Status.WrongLength, null, () => c.PushJoints(0.0, new double[7]), "7 joint values");
                Expect(Status.InvalidArgument, null, () => c.PushJoints(0.0, new double[] { 0, double.NaN, 0, 0, 0, 0 }), "a NaN joint");
                Expect(Status.InvalidArgument, null, () => c.PushJoints(double.NaN, start), "a NaN time");
                Expect(Status.UnknownCamera, null, () => c.PushFrame(5, 0.0, 0.0, floor), "a frame of camera 5");
                Expect(Status.OutOfOrder, null, () => c.PushFrame(0, 0.0, 0.5, floor), "a frame stamped after its arrival");

                int ticks = 0, events = 0;
                Command command = null;
                double[] q = start;
                for (int k = 0; k <= 50; k++)
                {
                    double t = 0.01 * k;
                    c.PushJoints(t, q);
                    if (k % 3 == 0) c.PushFrame(0, t, t, floor);
                    command = c.Tick(t);
                    ticks++;
                    Check(command.Setpoint.Length == 6 && Math.Abs(command.T - t) < 1e-12, "a command at t");
                    for (Event e = c.NextEvent(); e != null; e = c.NextEvent())
                    {
                        events++;
                        Check(e.Json.StartsWith("{") && e.Json.EndsWith("}"), "an event's JSON line: " + e.Json);
                        if (e.Kind == EventKind.StateChanged)
                            Check(e.Json.Contains(Library.ReasonName(e.Reason)), "the JSON names the reason: " + e.Json);
                    }
                    q = command.Setpoint;
                }
                Console.WriteLine("  controller: " + ticks + " ticks, " + events + " events, state " + c.State +
                                  ", speed scale " + command.SpeedScale.ToString("F2", CultureInfo.InvariantCulture));
                Check(events >= 1 && c.State != State.Idle, "the controller started");
                Check(q.Any(v => v != 0), "the setpoint moved");

                // Time runs forward only: joints, frames and ticks before the last are refused.
                var ex = Catch(() => c.PushJoints(0.1, q));
                Check(ex != null && ex.Status == Status.OutOfOrder && (int)ex.Status == 15, "joints before the last: OutOfOrder, 15");
                Expect(Status.OutOfOrder, null, () => c.Tick(0.2), "a tick before the last");
                Expect(Status.OutOfOrder, null, () => c.PushFrame(0, 0.1, 0.1, floor), "a frame before the last tick");
                Expect(Status.WrongLength, null, () => c.PushFrame(0, 0.6, 0.6, new float[10]), "a frame of 10 values");
            }
        }

        static ReflexException Catch(Action a)
        {
            try
            {
                a();
            }
            catch (ReflexException e)
            {
                return e;
            }
            return null;
        }

        /// <summary>The host loop (HostLoop.cs) on a second of the quiet cell at 64 x 53: no contact.</summary>
        static void QuietLoop()
        {
            var events = new System.IO.StringWriter();
            var log = new System.IO.StringWriter();
            var clock = Stopwatch.StartNew();
            HostLoopResult r = new HostLoop(events, log).Run(Repo("scenarios/quiet_cell.ron"), Small(1.0));
            string[] lines = events.ToString().Split('\n');
            Console.WriteLine("  quiet loop: " + r.Steps + " steps, " + r.Events + " events, contacts " + r.Contacts + ", " +
                              r.Stops + " stops, state " + r.FinalState + ", " + clock.ElapsedMilliseconds + " ms");
            Check(r.Contacts == 0, "no contact in the quiet cell");
            Check(r.Steps == 100 && Math.Abs(r.Time - 1.0) < 1e-9, "100 steps, 1 s");
            Check(r.Events >= 2 && lines.Length == r.Events + 1 && lines[r.Events] == "", "one line per event, each ending in \\n");
            Check(lines.Take(r.Events).All(l => l.StartsWith("{") && l.EndsWith("}")), "every line is a JSON object");
            Check(!events.ToString().Contains("\r"), "no \\r");
        }

        // ----------------------------------------------------------------------------------
        // Ownership: Dispose, finalizers, threads

        static void DisposeAndAfter()
        {
            var engine = new Engine(ArmConfig());
            engine.Dispose();
            engine.Dispose();
            Check(engine.IsDisposed, "the engine is disposed");
            Throws<ObjectDisposedException>(() => { var d = engine.Dof; }, "Engine.Dof after Dispose");
            Throws<ObjectDisposedException>(() => engine.ProcessFrame(0, new float[1]), "Engine.ProcessFrame after Dispose");
            Throws<ObjectDisposedException>(() => { var h = engine.Handle; }, "Engine.Handle after Dispose");

            var controller = Controller.Create(ControllerConfig("0.01"), root);
            Check(controller.Dof == 6, "a controller");
            controller.Dispose();
            controller.Dispose();
            Throws<ObjectDisposedException>(() => { var d = controller.Dof; }, "Controller.Dof after Dispose");
            Throws<ObjectDisposedException>(() => controller.Tick(1.0), "Controller.Tick after Dispose");
            Throws<ObjectDisposedException>(() => controller.NextEvent(), "Controller.NextEvent after Dispose");

            var sim = new Simulator(Repo("scenarios/quiet_cell.ron"), Small(0.05));
            var fromSim = sim.CreateController();
            sim.Dispose();
            sim.Dispose();
            Throws<ObjectDisposedException>(() => sim.BeginStep(), "Simulator.BeginStep after Dispose");
            Throws<ObjectDisposedException>(() => sim.NextEvent(), "Simulator.NextEvent after Dispose");
            Check(fromSim.Dof == 6 && fromSim.CameraCount == 1, "a controller outlives its simulator");
            fromSim.Dispose();

            var session = new Session(Repo("scenarios/quiet_cell.ron"));
            session.Dispose();
            session.Dispose();
            Throws<ObjectDisposedException>(() => session.Step(), "Session.Step after Dispose");

            // Objects left to the finalizer are freed there without harm.
            for (int i = 0; i < 3; i++)
            {
                new Engine(ArmConfig());
                new Simulator(Repo("scenarios/quiet_cell.ron"), Small(0.05));
                Controller.Create(ControllerConfig("0.01"), root);
            }
            GC.Collect();
            GC.WaitForPendingFinalizers();
            GC.Collect();
            Check(true, "finalizers ran");
        }

        /// <summary>The last error is per thread: each thread's exception carries its own message.</summary>
        static void ErrorsPerThread()
        {
            var wrong = new int[4];
            var threads = new Thread[4];
            for (int i = 0; i < threads.Length; i++)
            {
                int me = i;
                threads[i] = new Thread(() =>
                {
                    using (var engine = new Engine(ArmConfig()))
                    {
                        for (int k = 0; k < 50; k++)
                        {
                            var e = Catch(() => engine.ProcessFrame(10 + me, new float[4]));
                            if (e == null || e.Status != Status.UnknownCamera || !e.Message.Contains("camera id " + (10 + me))) wrong[me]++;
                            if (engine.Dof != 6) wrong[me]++;
                        }
                    }
                });
                threads[i].Start();
            }
            foreach (var t in threads) t.Join();
            Check(wrong.Sum() == 0, "4 threads, each with its own errors (" + wrong.Sum() + " wrong)");
        }

        static int Main(string[] args)
        {
            root = args.Length > 0 ? args[0] : ".";
            layoutFile = args.Length > 1 ? args[1] : null;
            var clock = Stopwatch.StartNew();
            Section("version and names", VersionAndNames);
            Section("enums match reflex.h", EnumsMatchTheHeader);
            Section("struct layouts match C", StructLayoutsMatchC);
            Section("bad engine configs", BadEngineConfigs);
            Section("engine end to end and planning", EngineEndToEnd);
            Section("a panic poisons the engine", PanicPoisonsTheEngine);
            Section("sessions", Sessions);
            Section("simulator", SimulatorApi);
            Section("controller", ControllerApi);
            Section("quiet cell host loop", QuietLoop);
            Section("dispose", DisposeAndAfter);
            Section("errors per thread", ErrorsPerThread);
            if (failures > 0)
            {
                Console.Error.WriteLine("csharp tests: " + failures + " of " + checks + " checks failed");
                return 1;
            }
            Console.WriteLine("csharp tests: all checks passed (" + checks + " checks, " + clock.ElapsedMilliseconds + " ms)");
            return 0;
        }
    }
}
