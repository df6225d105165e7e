// A C# host of the Reflex C ABI (P/Invoke), as the report's C# front end would embed it.
// Build: mcs -out:ReflexHost.exe ReflexHost.cs ; run: LD_LIBRARY_PATH=<dir of libreflex.so> mono ReflexHost.exe <repo root>
using System;
using System.Runtime.InteropServices;
using System.Text;

static class Native
{
    const string Lib = "reflex";

    [StructLayout(LayoutKind.Sequential)]
    public struct EngineConfig
    {
        public IntPtr urdf_path;
        public IntPtr package_roots;
        public UIntPtr package_root_count;
        public IntPtr base_to_world;
        public double padding;
        public double clearance;
        public double static_radius;
        public uint static_method;
    }

    [StructLayout(LayoutKind.Sequential)]
    public struct Camera
    {
        public uint width, height;
        public double fov_deg;
        public uint fov_axis;
        public double fx, fy, cx, cy;
        public uint depth_kind;
        public double min_range, max_range;
        [MarshalAs(UnmanagedType.ByValArray, SizeConst = 16)] public double[] camera_to_world;
    }

    [StructLayout(LayoutKind.Sequential)]
    public struct Report
    {
        public int state;
        public double min_distance;
        public int link_index;
        [MarshalAs(UnmanagedType.ByValArray, SizeConst = 3)] public double[] closest_on_link;
        [MarshalAs(UnmanagedType.ByValArray, SizeConst = 3)] public double[] closest_obstacle;
        public UIntPtr points_generated, after_robot_filter, after_static_filter, obstacle_points, clusters;
        public double seconds;
    }

    [StructLayout(LayoutKind.Sequential)]
    public struct SessionStatus
    {
        public double time;
        public ulong step;
        public int state;
        public double min_distance;
        public double true_min_distance;
        public ulong contacts;
        [MarshalAs(UnmanagedType.I1)] public bool done;
    }

    [DllImport(Lib)] public static extern int reflex_session_open(string path, out IntPtr session);
    [DllImport(Lib)] public static extern int reflex_session_step(IntPtr session, out SessionStatus status);
    [DllImport(Lib)] public static extern void reflex_session_free(IntPtr session);
    [DllImport(Lib)] public static extern IntPtr reflex_version();
    [DllImport(Lib)] public static extern uint reflex_abi_version();
    [DllImport(Lib)] public static extern UIntPtr reflex_last_error(byte[] buf, UIntPtr len);
    [DllImport(Lib)] public static extern int reflex_engine_config_default(out EngineConfig config);
    [DllImport(Lib)] public static extern int reflex_engine_new(ref EngineConfig config, out IntPtr engine);
    [DllImport(Lib)] public static extern void reflex_engine_free(IntPtr engine);
    [DllImport(Lib)] public static extern int reflex_engine_add_camera(IntPtr engine, ref Camera camera, out uint id);
    [DllImport(Lib)] public static extern int reflex_engine_capture_baseline(IntPtr engine, uint camera, float[] depth, UIntPtr len);
    [DllImport(Lib)] public static extern int reflex_engine_process_frame(IntPtr engine, uint camera, float[] depth, UIntPtr len, out Report report);
    [DllImport(Lib)] public static extern int reflex_engine_link_name(IntPtr engine, UIntPtr index, byte[] buf, UIntPtr len);

    public static string LastError()
    {
        var buf = new byte[1024];
        reflex_last_error(buf, (UIntPtr)buf.Length);
        return CString(buf);
    }

    public static string CString(byte[] buf)
    {
        int n = Array.IndexOf(buf, (byte)0);
        return Encoding.UTF8.GetString(buf, 0, n < 0 ? buf.Length : n);
    }
}

static class Program
{
    const int W = 160, H = 120;

    static void Check(bool ok, string what)
    {
        if (!ok) throw new Exception(what + ": " + Native.LastError());
    }

    static int Main(string[] args)
    {
        string root = args.Length > 0 ? args[0] : ".";
        Console.WriteLine("reflex " + Marshal.PtrToStringAnsi(Native.reflex_version()) + ", ABI " + Native.reflex_abi_version());

        Native.EngineConfig config;
        Check(Native.reflex_engine_config_default(out config) == 0, "config");
        IntPtr urdf = Marshal.StringToHGlobalAnsi(root + "/assets/robots/reflex_arm6.urdf");
        IntPtr engine = IntPtr.Zero;
        try
        {
            config.urdf_path = urdf;
            Check(Native.reflex_engine_new(ref config, out engine) == 0, "engine_new");

            // 2.5 m above the floor, looking down; planar depth; 60 degrees across.
            var camera = new Native.Camera
            {
                width = W, height = H, fov_deg = 60.0, fov_axis = 1, depth_kind = 1,
                min_range = 0.3, max_range = 5.0,
                camera_to_world = new double[] { 1, 0, 0, 0.3, 0, -1, 0, 0, 0, 0, -1, 2.5, 0, 0, 0, 1 },
            };
            uint id;
            Check(Native.reflex_engine_add_camera(engine, ref camera, out id) == 0, "add_camera");
            var depth = new float[W * H];
            for (int i = 0; i < depth.Length; i++) depth[i] = 2.5f;
            Check(Native.reflex_engine_capture_baseline(engine, id, depth, (UIntPtr)depth.Length) == 0, "baseline");

            // A 10 cm object 5 cm above the wrist sphere (centre (0.45, 0, 0.75), radius 0.05).
            double f = (W / 2.0) / Math.Tan(30.0 * Math.PI / 180.0), cx = (W - 1) / 2.0, cy = (H - 1) / 2.0, d = 2.5 - 0.85;
            for (int v = 0; v < H; v++)
                for (int u = 0; u < W; u++)
                {
                    double xw = 0.3 + (v - cy) / f * d, yw = -((cx - u) / f * d);
                    if (Math.Abs(xw - 0.45) <= 0.05 && Math.Abs(yw) <= 0.05) depth[v * W + u] = (float)d;
                }
            Native.Report report;
            Check(Native.reflex_engine_process_frame(engine, id, depth, (UIntPtr)depth.Length, out report) == 0, "frame");
            var name = new byte[64];
            Check(report.link_index >= 0, "a closest link");
            Check(Native.reflex_engine_link_name(engine, (UIntPtr)report.link_index, name, (UIntPtr)name.Length) == 0, "link name");
            string link = Native.CString(name);
            Console.WriteLine("frame: state " + report.state + ", " + report.obstacle_points + " obstacle points, " +
                              report.min_distance.ToString("F4") + " m from " + link);
            Check(report.state == 1 && link == "link_5", "a near miss at the wrist");

            // A bad call: an unknown camera is a status and a message, not a crash.
            Check(Native.reflex_engine_process_frame(engine, 9, depth, (UIntPtr)depth.Length, out report) == 7, "unknown camera status");
            Check(Native.LastError().Contains("camera id 9"), "message");

            // A scenario through a session: a second of the quiet cell.
            IntPtr session;
            Check(Native.reflex_session_open(root + "/scenarios/quiet_cell.ron", out session) == 0, "session_open");
            try
            {
                Native.SessionStatus st = new Native.SessionStatus();
                for (int i = 0; i < 100; i++) Check(Native.reflex_session_step(session, out st) == 0, "session_step");
                Console.WriteLine("session: t = " + st.time.ToString("F2") + " s, step " + st.step + ", state " + st.state + ", contacts " + st.contacts);
                Check(st.step == 100 && Math.Abs(st.time - 1.0) < 1e-9 && st.contacts == 0 && !st.done, "session status");
            }
            finally
            {
                Native.reflex_session_free(session);
            }
        }
        catch (Exception e)
        {
            Console.Error.WriteLine("C# host failed: " + e.Message);
            return 1;
        }
        finally
        {
            Native.reflex_engine_free(engine);
            Marshal.FreeHGlobal(urdf);
        }
        Console.WriteLine("csharp host: all checks passed");
        return 0;
    }
}
