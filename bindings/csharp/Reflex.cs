// Reflex for C#: the C ABI of bindings/c/include/reflex.h behind SafeHandle-owning classes.
//
// Every fallible call throws a ReflexException carrying the reflex_status and the message of
// reflex_last_error (read on the calling thread right after the call). Objects own their
// native handle through a SafeHandle: Dispose frees it at once (twice is harmless), the
// finalizer frees a forgotten one, and a call after Dispose throws ObjectDisposedException.
// Arrays cross the boundary as double[] / float[] and are read or written in place during
// the call only; lengths always come from the arrays themselves. Strings go in as UTF-8.
//
// Threading is the C contract's: an object is used by one thread at a time; distinct objects
// may be used from different threads in parallel.
using System;
using System.Runtime.CompilerServices;
using System.Runtime.InteropServices;
using System.Text;

[assembly: InternalsVisibleTo("Tests")]

namespace Reflex
{
    /// <summary>The outcome of a call (reflex_status); values are never reused.</summary>
    public enum Status
    {
        Ok = 0,
        NullPointer = 1,
        InvalidArgument = 2,
        WrongLength = 3,
        InvalidUtf8 = 4,
        Io = 5,
        Model = 6,
        UnknownCamera = 7,
        NoBaseline = 8,
        PlanningFailed = 9,
        Scenario = 10,
        OutOfRange = 11,
        Panic = 12,
        Poisoned = 13,
        Internal = 14,
        OutOfOrder = 15,
    }

    /// <summary>The controller's state (reflex_state).</summary>
    public enum State
    {
        Idle = 0,
        Executing = 1,
        Slowed = 2,
        Stopping = 3,
        Stopped = 4,
        Replanning = 5,
        Waiting = 6,
        Resuming = 7,
        Completed = 8,
        Fault = 9,
        Uncontrolled = 10,
    }

    /// <summary>Why the controller changed state (reflex_reason; the event log's "reason").</summary>
    public enum Reason
    {
        Start = 0,
        SlowDown = 1,
        SpeedRestored = 2,
        ProtectiveDistance = 3,
        NearMiss = 4,
        CollisionPredicted = 5,
        Halted = 6,
        PathClear = 7,
        PlanFound = 8,
        NoPath = 9,
        AtSpeed = 10,
        TaskComplete = 11,
        CameraStale = 12,
        StaleFrame = 13,
        FrozenFrame = 14,
        FrameSize = 15,
        DepthInvalid = 16,
        JointsStale = 17,
        InputsRecovered = 18,
        ObstacleApproaching = 19,
        RetreatEnded = 20,
        NoRetreat = 21,
    }

    /// <summary>The kind of a controller event (reflex_event_kind).</summary>
    public enum EventKind
    {
        StateChanged = 0,
        WaypointReached = 1,
        Task = 2,
    }

    /// <summary>Clear, near miss or collision (reflex_detection).</summary>
    public enum Detection
    {
        Clear = 0,
        NearMiss = 1,
        Collision = 2,
    }

    /// <summary>The static-environment filter (reflex_static_method; a uint32_t in the config).</summary>
    public enum StaticMethod : uint
    {
        Voxel = 0,
        KdTree = 1,
        Pixel = 2,
        Reference = 3,
    }

    /// <summary>How a camera's field of view is measured (reflex_fov_axis).</summary>
    public enum FovAxis : uint
    {
        Diagonal = 0,
        Horizontal = 1,
        Vertical = 2,
    }

    /// <summary>What a depth value measures (reflex_depth_kind).</summary>
    public enum DepthKind : uint
    {
        Radial = 0,
        Planar = 1,
    }

    /// <summary>A failed Reflex call: its status and the library's message for it.</summary>
    public class ReflexException : Exception
    {
        public ReflexException(Status status, string message) : base(message)
        {
            Status = status;
        }

        /// <summary>The status the call returned.</summary>
        public Status Status { get; private set; }

        /// <summary>The C name of the status, e.g. "REFLEX_STATUS_SCENARIO".</summary>
        public string StatusName { get { return Library.StatusName(Status); } }

        public override string ToString()
        {
            return StatusName + ": " + Message;
        }
    }

    /// <summary>The library as a whole: versions and names.</summary>
    public static class Library
    {
        /// <summary>The ABI version this binding was written against (REFLEX_ABI_VERSION).</summary>
        public const uint HeaderAbiVersion = 2;

        /// <summary>The library's version, e.g. "0.1.0".</summary>
        public static string Version { get { return Native.Utf8(Native.reflex_version()); } }

        /// <summary>The ABI version of the loaded library; compare with HeaderAbiVersion.</summary>
        public static uint AbiVersion { get { return Native.reflex_abi_version(); } }

        /// <summary>The C name of a status, e.g. "REFLEX_STATUS_OK"; "UNKNOWN" for other values.</summary>
        public static string StatusName(Status status)
        {
            return Native.Utf8(Native.reflex_status_name(unchecked((uint)status)));
        }

        /// <summary>The snake_case name of a reason, as in the event log.</summary>
        public static string ReasonName(Reason reason)
        {
            return Native.Utf8(Native.reflex_reason_name(unchecked((uint)reason)));
        }

        /// <summary>The last error message of the calling thread (empty after a success).</summary>
        public static string LastError()
        {
            return Native.LastError();
        }
    }

    // ---------------------------------------------------------------------------------------
    // Handles

    /// <summary>A native Reflex object; NULL is invalid. Subclasses free it with *_free.</summary>
    public abstract class ReflexHandle : SafeHandle
    {
        protected ReflexHandle() : base(IntPtr.Zero, true) { }

        public override bool IsInvalid { get { return handle == IntPtr.Zero; } }
    }

    /// <summary>Owns a reflex_engine.</summary>
    public sealed class EngineHandle : ReflexHandle
    {
        public EngineHandle() { }

        protected override bool ReleaseHandle()
        {
            Native.reflex_engine_free(handle);
            return true;
        }
    }

    /// <summary>Owns a reflex_path.</summary>
    public sealed class PathHandle : ReflexHandle
    {
        public PathHandle() { }

        protected override bool ReleaseHandle()
        {
            Native.reflex_path_free(handle);
            return true;
        }
    }

    /// <summary>Owns a reflex_controller.</summary>
    public sealed class ControllerHandle : ReflexHandle
    {
        public ControllerHandle() { }

        protected override bool ReleaseHandle()
        {
            Native.reflex_controller_free(handle);
            return true;
        }
    }

    /// <summary>Owns a reflex_sim.</summary>
    public sealed class SimHandle : ReflexHandle
    {
        public SimHandle() { }

        protected override bool ReleaseHandle()
        {
            Native.reflex_sim_free(handle);
            return true;
        }
    }

    /// <summary>Owns a reflex_session.</summary>
    public sealed class SessionHandle : ReflexHandle
    {
        public SessionHandle() { }

        protected override bool ReleaseHandle()
        {
            Native.reflex_session_free(handle);
            return true;
        }
    }

    /// <summary>The IDisposable side shared by the public classes.</summary>
    public abstract class ReflexObject<THandle> : IDisposable where THandle : ReflexHandle
    {
        private readonly THandle handle;

        internal ReflexObject(THandle handle)
        {
            this.handle = handle;
        }

        /// <summary>The native handle (for interop with other code); throws after Dispose.</summary>
        public THandle Handle
        {
            get
            {
                if (handle.IsClosed) throw new ObjectDisposedException(GetType().Name);
                return handle;
            }
        }

        /// <summary>Whether Dispose was called.</summary>
        public bool IsDisposed { get { return handle.IsClosed; } }

        /// <summary>Frees the native object now; calling it again does nothing.</summary>
        public void Dispose()
        {
            handle.Dispose();
        }
    }

    // ---------------------------------------------------------------------------------------
    // Values

    /// <summary>The protective separation distance S_p (ISO/TS 15066) and its terms, metres.</summary>
    public sealed class Separation
    {
        internal Separation(Native.reflex_separation s)
        {
            Valid = s.valid;
            SP = s.s_p;
            SH = s.s_h;
            SR = s.s_r;
            SS = s.s_s;
            C = s.c;
            ZD = s.z_d;
            ZR = s.z_r;
            ObstacleSpeed = s.obstacle_speed;
            RobotSpeed = s.robot_speed;
        }

        /// <summary>Whether an obstacle is tracked (all terms 0 otherwise).</summary>
        public bool Valid { get; private set; }
        public double SP { get; private set; }
        public double SH { get; private set; }
        public double SR { get; private set; }
        public double SS { get; private set; }
        public double C { get; private set; }
        public double ZD { get; private set; }
        public double ZR { get; private set; }
        public double ObstacleSpeed { get; private set; }
        public double RobotSpeed { get; private set; }
    }

    /// <summary>What the host does for the next control period (reflex_command plus the setpoint).</summary>
    public sealed class Command
    {
        internal Command(Native.reflex_command c, double[] setpoint)
        {
            T = c.t;
            State = c.state;
            Reason = c.reason;
            SpeedScale = c.speed_scale;
            TargetScale = c.target_scale;
            Stop = c.stop;
            NewPath = c.new_path;
            OnDetour = c.on_detour;
            TaskDone = c.task_done;
            MinDistance = c.min_distance;
            Separation = new Separation(c.separation);
            Setpoint = setpoint;
        }

        public double T { get; private set; }
        public State State { get; private set; }
        public Reason Reason { get; private set; }
        public double SpeedScale { get; private set; }
        public double TargetScale { get; private set; }
        public bool Stop { get; private set; }
        public bool NewPath { get; private set; }
        public bool OnDetour { get; private set; }
        public bool TaskDone { get; private set; }
        /// <summary>Nearest measured obstacle point, metres; +Infinity when none.</summary>
        public double MinDistance { get; private set; }
        public Separation Separation { get; private set; }
        /// <summary>The joint setpoint for t + control period.</summary>
        public double[] Setpoint { get; private set; }
    }

    /// <summary>A controller event and its event-log JSON line.</summary>
    public sealed class Event
    {
        internal Event(Native.reflex_event e, string json)
        {
            Kind = e.kind;
            T = e.t;
            From = e.from;
            To = e.to;
            Reason = e.reason;
            MinDistance = e.min_distance;
            SpeedScale = e.speed_scale;
            Waypoint = checked((int)e.waypoint);
            Count = e.count;
            Json = json;
        }

        public EventKind Kind { get; private set; }
        public double T { get; private set; }
        /// <summary>State changes: the state left.</summary>
        public State From { get; private set; }
        /// <summary>State changes: the state entered.</summary>
        public State To { get; private set; }
        /// <summary>State changes: why.</summary>
        public Reason Reason { get; private set; }
        public double MinDistance { get; private set; }
        public double SpeedScale { get; private set; }
        /// <summary>Waypoint arrivals: the waypoint's index in the task.</summary>
        public int Waypoint { get; private set; }
        /// <summary>Waypoint arrivals: arrivals so far, this one included.</summary>
        public ulong Count { get; private set; }
        /// <summary>The event as its events.jsonl line (no newline).</summary>
        public string Json { get; private set; }
    }

    /// <summary>The result of one processed frame (reflex_report).</summary>
    public sealed class Report
    {
        internal Report(Native.reflex_report r)
        {
            State = r.state;
            MinDistance = r.min_distance;
            LinkIndex = r.link_index;
            ClosestOnLink = r.closest_on_link;
            ClosestObstacle = r.closest_obstacle;
            PointsGenerated = Native.ToInt(r.points_generated);
            AfterRobotFilter = Native.ToInt(r.after_robot_filter);
            AfterStaticFilter = Native.ToInt(r.after_static_filter);
            ObstaclePoints = Native.ToInt(r.obstacle_points);
            Clusters = Native.ToInt(r.clusters);
            Seconds = r.seconds;
        }

        public Detection State { get; private set; }
        /// <summary>Metres; +Infinity when no obstacle point is within 1 m of the robot.</summary>
        public double MinDistance { get; private set; }
        /// <summary>The closest link (Engine.LinkName), -1 when none.</summary>
        public int LinkIndex { get; private set; }
        public double[] ClosestOnLink { get; private set; }
        public double[] ClosestObstacle { get; private set; }
        public int PointsGenerated { get; private set; }
        public int AfterRobotFilter { get; private set; }
        public int AfterStaticFilter { get; private set; }
        public int ObstaclePoints { get; private set; }
        public int Clusters { get; private set; }
        public double Seconds { get; private set; }
    }

    /// <summary>A camera's image size: each frame has Width * Height values.</summary>
    public struct ImageSize
    {
        public ImageSize(int width, int height) : this()
        {
            Width = width;
            Height = height;
        }

        public int Width { get; private set; }
        public int Height { get; private set; }
        public int Pixels { get { return Width * Height; } }
    }

    /// <summary>Sizes and clock of a simulation (reflex_sim_info).</summary>
    public sealed class SimInfo
    {
        internal SimInfo(Native.reflex_sim_info i)
        {
            Dof = Native.ToInt(i.dof);
            CameraCount = Native.ToInt(i.camera_count);
            TimeStep = i.time_step;
            TotalSteps = i.total_steps;
            Seed = i.seed;
        }

        public int Dof { get; private set; }
        public int CameraCount { get; private set; }
        public double TimeStep { get; private set; }
        public ulong TotalSteps { get; private set; }
        public ulong Seed { get; private set; }
    }

    /// <summary>The ground truth after a simulator step (reflex_ground_truth).</summary>
    public sealed class GroundTruth
    {
        internal GroundTruth(Native.reflex_ground_truth g)
        {
            Time = g.time;
            Step = g.step;
            MinDistance = g.min_distance;
            Contacts = g.contacts;
            Done = g.done;
        }

        public double Time { get; private set; }
        public ulong Step { get; private set; }
        /// <summary>True distance robot to obstacle, metres; +Infinity when none is present.</summary>
        public double MinDistance { get; private set; }
        /// <summary>Beginnings of contact so far.</summary>
        public ulong Contacts { get; private set; }
        public bool Done { get; private set; }
    }

    /// <summary>Where a session stands after a step (reflex_session_status).</summary>
    public sealed class SessionStatus
    {
        internal SessionStatus(Native.reflex_session_status s)
        {
            Time = s.time;
            Step = s.step;
            State = s.state;
            MinDistance = s.min_distance;
            TrueMinDistance = s.true_min_distance;
            Contacts = s.contacts;
            Done = s.done;
        }

        public double Time { get; private set; }
        public ulong Step { get; private set; }
        public State State { get; private set; }
        public double MinDistance { get; private set; }
        public double TrueMinDistance { get; private set; }
        public ulong Contacts { get; private set; }
        public bool Done { get; private set; }
    }

    /// <summary>A frame the simulator delivered: its camera and stamp.</summary>
    public struct Delivery
    {
        public Delivery(int camera, double stamp) : this()
        {
            Camera = camera;
            Stamp = stamp;
        }

        public int Camera { get; private set; }
        public double Stamp { get; private set; }
    }

    /// <summary>Overrides of a scenario's settings (reflex_sim_options); zero keeps the scenario's.</summary>
    public sealed class SimOptions
    {
        /// <summary>A seed instead of the scenario's; null keeps it.</summary>
        public ulong? Seed { get; set; }
        /// <summary>Seconds; 0 keeps the scenario's.</summary>
        public double Duration { get; set; }
        /// <summary>Image size of every camera (both or neither); 0 keeps their own.</summary>
        public int CameraWidth { get; set; }
        public int CameraHeight { get; set; }
        /// <summary>Upper bound on every camera's rate, Hz; 0 for none.</summary>
        public double MaxCameraRateHz { get; set; }

        internal Native.reflex_sim_options ToNative()
        {
            return new Native.reflex_sim_options
            {
                override_seed = Seed.HasValue,
                seed = Seed.GetValueOrDefault(),
                duration = Duration,
                camera_width = checked((uint)CameraWidth),
                camera_height = checked((uint)CameraHeight),
                max_camera_rate_hz = MaxCameraRateHz,
            };
        }
    }

    /// <summary>Parameters of a new engine (reflex_engine_config), defaults from the library.</summary>
    public sealed class EngineConfig
    {
        public EngineConfig(string urdfPath)
        {
            Native.reflex_engine_config c;
            Native.Check(Native.reflex_engine_config_default(out c));
            UrdfPath = urdfPath;
            PackageRoots = new string[0];
            Padding = c.padding;
            Clearance = c.clearance;
            StaticRadius = c.static_radius;
            StaticMethod = (StaticMethod)c.static_method;
        }

        /// <summary>The robot's URDF file. Required.</summary>
        public string UrdfPath { get; set; }
        /// <summary>Folders searched for package://NAME/... mesh URIs, in order.</summary>
        public string[] PackageRoots { get; set; }
        /// <summary>The robot's base in the world, 4x4 row-major (16 values); null for the identity.</summary>
        public double[] BaseToWorld { get; set; }
        public double Padding { get; set; }
        public double Clearance { get; set; }
        public double StaticRadius { get; set; }
        public StaticMethod StaticMethod { get; set; }
        /// <summary>The robot's SRDF (pairs not checked for self-collision when planning); null: computed from the URDF at the first plan.</summary>
        public string SrdfPath { get; set; }
    }

    /// <summary>A depth camera (reflex_camera). Camera frame: X down the rows, Y to the left, Z forward.</summary>
    public sealed class Camera
    {
        public Camera()
        {
            CameraToWorld = new double[] { 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1 };
        }

        public int Width { get; set; }
        public int Height { get; set; }
        /// <summary>Degrees across FovAxis; 0 to use Fx, Fy, Cx, Cy instead.</summary>
        public double FovDeg { get; set; }
        public FovAxis FovAxis { get; set; }
        public double Fx { get; set; }
        public double Fy { get; set; }
        public double Cx { get; set; }
        public double Cy { get; set; }
        public DepthKind DepthKind { get; set; }
        public double MinRange { get; set; }
        /// <summary>Metres; 0 means no limit.</summary>
        public double MaxRange { get; set; }
        /// <summary>The camera's pose in the world, 4x4 row-major (16 values).</summary>
        public double[] CameraToWorld { get; set; }

        internal Native.reflex_camera ToNative()
        {
            if (CameraToWorld == null || CameraToWorld.Length != 16)
                throw new ArgumentException("CameraToWorld must hold 16 values (4x4 row-major)");
            return new Native.reflex_camera
            {
                width = checked((uint)Width),
                height = checked((uint)Height),
                fov_deg = FovDeg,
                fov_axis = (uint)FovAxis,
                fx = Fx,
                fy = Fy,
                cx = Cx,
                cy = Cy,
                depth_kind = (uint)DepthKind,
                min_range = MinRange,
                max_range = MaxRange,
                camera_to_world = (double[])CameraToWorld.Clone(),
            };
        }
    }

    // ---------------------------------------------------------------------------------------
    // Objects

    /// <summary>An engine: one robot model and its cameras (reflex_engine_*).</summary>
    public sealed class Engine : ReflexObject<EngineHandle>
    {
        public Engine(EngineConfig config) : base(Create(config)) { }

        private static EngineHandle Create(EngineConfig config)
        {
            if (config == null) throw new ArgumentNullException("config");
            string[] roots = config.PackageRoots ?? new string[0];
            if (config.BaseToWorld != null && config.BaseToWorld.Length != 16)
                throw new ArgumentException("BaseToWorld must be null or hold 16 values (4x4 row-major)");
            var allocated = new IntPtr[roots.Length + 4];
            int count = 0;
            try
            {
                var c = new Native.reflex_engine_config
                {
                    padding = config.Padding,
                    clearance = config.Clearance,
                    static_radius = config.StaticRadius,
                    static_method = (uint)config.StaticMethod,
                    package_root_count = new UIntPtr((uint)roots.Length),
                };
                if (config.UrdfPath != null) c.urdf_path = allocated[count++] = Native.AllocUtf8(config.UrdfPath);
                if (config.SrdfPath != null) c.srdf_path = allocated[count++] = Native.AllocUtf8(config.SrdfPath);
                if (roots.Length > 0)
                {
                    var array = allocated[count++] = Marshal.AllocHGlobal(IntPtr.Size * roots.Length);
                    for (int i = 0; i < roots.Length; i++)
                    {
                        if (roots[i] == null) throw new ArgumentException("PackageRoots[" + i + "] is null");
                        var s = allocated[count++] = Native.AllocUtf8(roots[i]);
                        Marshal.WriteIntPtr(array, i * IntPtr.Size, s);
                    }
                    c.package_roots = array;
                }
                if (config.BaseToWorld != null)
                {
                    var m = allocated[count++] = Marshal.AllocHGlobal(16 * sizeof(double));
                    Marshal.Copy(config.BaseToWorld, 0, m, 16);
                    c.base_to_world = m;
                }
                EngineHandle h;
                Native.Check(Native.reflex_engine_new(ref c, out h));
                return h;
            }
            finally
            {
                for (int i = 0; i < count; i++) Marshal.FreeHGlobal(allocated[i]);
            }
        }

        /// <summary>Number of values in a joint vector.</summary>
        public int Dof
        {
            get
            {
                UIntPtr n;
                Native.Check(Native.reflex_engine_dof(Handle, out n));
                return Native.ToInt(n);
            }
        }

        /// <summary>Number of links (indices 0 to LinkCount - 1).</summary>
        public int LinkCount
        {
            get
            {
                UIntPtr n;
                Native.Check(Native.reflex_engine_link_count(Handle, out n));
                return Native.ToInt(n);
            }
        }

        /// <summary>The name of link `index`.</summary>
        public string LinkName(int index)
        {
            var h = Handle;
            // The C call gives no full length on truncation: grow until the name fits.
            for (int size = 64; ; size *= 4)
            {
                var buf = new byte[size];
                var s = Native.reflex_engine_link_name(h, Native.Index(index, "index"), buf, new UIntPtr((uint)size));
                if (s == Status.WrongLength && size < (1 << 20)) continue;
                Native.Check(s);
                return Native.Utf8(buf);
            }
        }

        /// <summary>Adds a camera; returns its id (0, 1, ... in order of addition).</summary>
        public int AddCamera(Camera camera)
        {
            if (camera == null) throw new ArgumentNullException("camera");
            var c = camera.ToNative();
            uint id;
            Native.Check(Native.reflex_engine_add_camera(Handle, ref c, out id));
            return checked((int)id);
        }

        /// <summary>The robot's joint state (Dof values); a new engine starts at home, zero
        /// clamped into the limits.</summary>
        public double[] JointPositions()
        {
            var q = new double[Dof];
            Native.Check(Native.reflex_engine_joint_positions(Handle, q, Native.Len(q)));
            return q;
        }

        /// <summary>Sets the robot's joint state (Dof values).</summary>
        public void SetJointPositions(double[] positions)
        {
            Native.NotNull(positions, "positions");
            Native.Check(Native.reflex_engine_set_joint_positions(Handle, positions, Native.Len(positions)));
        }

        /// <summary>Captures a camera's static baseline from one frame of the empty cell.</summary>
        public void CaptureBaseline(int camera, float[] depth)
        {
            Native.NotNull(depth, "depth");
            Native.Check(Native.reflex_engine_capture_baseline(Handle, Native.CameraId(camera), depth, Native.Len(depth)));
        }

        /// <summary>Processes one depth frame of a camera.</summary>
        public Report ProcessFrame(int camera, float[] depth)
        {
            Native.NotNull(depth, "depth");
            Native.reflex_report r;
            Native.Check(Native.reflex_engine_process_frame(Handle, Native.CameraId(camera), depth, Native.Len(depth), out r));
            return new Report(r);
        }

        /// <summary>Plans a collision-free path around the last frame's obstacle points.</summary>
        public Path Plan(double[] from, double[] to, double budgetSeconds)
        {
            return PlanWith(from, to, (out PathHandle p) => Native.reflex_engine_plan(Handle, from, to, Native.Len(from), budgetSeconds, out p));
        }

        /// <summary>Plans within <paramref name="maxChecks"/> configuration checks instead of
        /// seconds: the same query gives the same path on every machine.</summary>
        public Path PlanChecks(double[] from, double[] to, ulong maxChecks)
        {
            return PlanWith(from, to, (out PathHandle p) => Native.reflex_engine_plan_checks(Handle, from, to, Native.Len(from), maxChecks, out p));
        }

        delegate Status PlanCall(out PathHandle path);

        /// <summary>The checks and the result of both plan calls.</summary>
        static Path PlanWith(double[] from, double[] to, PlanCall call)
        {
            Native.NotNull(from, "from");
            Native.NotNull(to, "to");
            if (from.Length != to.Length)
                throw new ArgumentException("from has " + from.Length + " values, to has " + to.Length);
            PathHandle p;
            Native.Check(call(out p));
            return new Path(p, from.Length);
        }

        /// <summary>Panics inside the engine on purpose: for the tests of Panic and Poisoned,
        /// against the testing build of the library only (the production library has no such
        /// symbol), so it is not part of the public API.</summary>
        internal void DebugPanic()
        {
            Native.Check(Native.reflex_engine_debug_panic(Handle));
        }
    }

    /// <summary>A planned path: waypoints and their time parameterisation (reflex_path_*).</summary>
    public sealed class Path : ReflexObject<PathHandle>
    {
        internal Path(PathHandle handle, int dof) : base(handle)
        {
            Dof = dof;
        }

        /// <summary>Values per joint vector (the planning engine's dof).</summary>
        public int Dof { get; private set; }

        /// <summary>Number of waypoints, start and goal included.</summary>
        public int Count { get { return Native.ToInt(Native.reflex_path_len(Handle)); } }

        /// <summary>Duration of the time-parameterised path, seconds.</summary>
        public double Duration { get { return Native.reflex_path_duration(Handle); } }

        /// <summary>Waypoint `index`.</summary>
        public double[] Waypoint(int index)
        {
            var q = new double[Dof];
            Native.Check(Native.reflex_path_waypoint(Handle, Native.Index(index, "index"), q, Native.Len(q)));
            return q;
        }

        /// <summary>The joint vector at time t along the path (clamped to its duration).</summary>
        public double[] Sample(double t)
        {
            var q = new double[Dof];
            Native.Check(Native.reflex_path_sample(Handle, t, q, Native.Len(q)));
            return q;
        }
    }

    /// <summary>The reactive controller for hosts with their own robot and frames (reflex_controller_*).</summary>
    public sealed class Controller : ReflexObject<ControllerHandle>
    {
        private byte[] json = new byte[512];
        private int dof = -1;

        internal Controller(ControllerHandle handle) : base(handle) { }

        /// <summary>From configuration text (RON, a ControllerSpec); paths resolve against baseDir (null: the current directory).</summary>
        public static Controller Create(string config, string baseDir)
        {
            Native.NotNull(config, "config");
            ControllerHandle h;
            Native.Check(Native.reflex_controller_new(Native.Utf8z(config), baseDir == null ? null : Native.Utf8z(baseDir), out h));
            return new Controller(h);
        }

        /// <summary>From a configuration file; paths in it resolve against its folder.</summary>
        public static Controller Open(string path)
        {
            Native.NotNull(path, "path");
            ControllerHandle h;
            Native.Check(Native.reflex_controller_open(Native.Utf8z(path), out h));
            return new Controller(h);
        }

        /// <summary>The robot's joint count (the length of every joint vector).</summary>
        public int Dof
        {
            get
            {
                if (dof < 0)
                {
                    UIntPtr n;
                    Native.Check(Native.reflex_controller_dof(Handle, out n));
                    dof = Native.ToInt(n);
                }
                else if (IsDisposed)
                {
                    throw new ObjectDisposedException(GetType().Name);
                }
                return dof;
            }
        }

        /// <summary>The controller's state now.</summary>
        public State State
        {
            get
            {
                State s;
                Native.Check(Native.reflex_controller_state(Handle, out s));
                return s;
            }
        }

        /// <summary>The number of cameras.</summary>
        public int CameraCount
        {
            get
            {
                UIntPtr n;
                Native.Check(Native.reflex_controller_camera_count(Handle, out n));
                return Native.ToInt(n);
            }
        }

        /// <summary>The index of the camera called `name` (UnknownCamera lists the names).</summary>
        public int CameraIndex(string name)
        {
            Native.NotNull(name, "name");
            UIntPtr i;
            Native.Check(Native.reflex_controller_camera_index(Handle, Native.Utf8z(name), out i));
            return Native.ToInt(i);
        }

        /// <summary>A camera's image size.</summary>
        public ImageSize CameraSize(int camera)
        {
            uint w, h;
            Native.Check(Native.reflex_controller_camera_size(Handle, Native.Index(camera, "camera"), out w, out h));
            return new ImageSize(checked((int)w), checked((int)h));
        }

        /// <summary>A camera's static baseline from `frameCount` frames laid one after the other in `frames`, robot at `joints`.</summary>
        public void SetBaseline(int camera, float[] frames, int frameCount, double[] joints)
        {
            Baseline(Native.reflex_controller_set_baseline, camera, frames, frameCount, joints);
        }

        private delegate Status BaselineCall(ControllerHandle controller, UIntPtr camera, float[] frames, UIntPtr frame_count, UIntPtr values_per_frame, double[] joints, UIntPtr joint_count);

        // SetBaseline and AddBaselineView: frames laid one after the other, checked to divide.
        private void Baseline(BaselineCall call, int camera, float[] frames, int frameCount, double[] joints)
        {
            Native.NotNull(frames, "frames");
            Native.NotNull(joints, "joints");
            if (frameCount <= 0) throw new ArgumentOutOfRangeException("frameCount", "give at least one frame");
            if (frames.Length % frameCount != 0)
                throw new ArgumentException(frames.Length + " values are not " + frameCount + " frames of one size", "frames");
            Native.Check(call(Handle, Native.Index(camera, "camera"), frames,
                new UIntPtr((uint)frameCount), new UIntPtr((uint)(frames.Length / frameCount)), joints, Native.Len(joints)));
        }

        /// <summary>Adds a view to a camera's baseline: frames of the empty cell with the robot at another pose `joints` (fills what the robot hid in the views before; needs a baseline set first).</summary>
        public void AddBaselineView(int camera, float[] frames, int frameCount, double[] joints)
        {
            Baseline(Native.reflex_controller_add_baseline_view, camera, frames, frameCount, joints);
        }

        /// <summary>A camera's static baseline from one frame, robot at `joints`.</summary>
        public void SetBaseline(int camera, float[] frame, double[] joints)
        {
            SetBaseline(camera, frame, 1, joints);
        }

        /// <summary>The robot's measured joints at host time t (never running backwards).</summary>
        public void PushJoints(double t, double[] q)
        {
            Native.NotNull(q, "q");
            Native.Check(Native.reflex_controller_push_joints(Handle, t, q, Native.Len(q)));
        }

        /// <summary>A depth frame captured at `stamp`, arriving at host time t; false when the watchdog refused it.</summary>
        public bool PushFrame(int camera, double t, double stamp, float[] depth)
        {
            Native.NotNull(depth, "depth");
            byte accepted;
            Native.Check(Native.reflex_controller_push_frame(Handle, Native.Index(camera, "camera"), t, stamp, depth,
                Native.Len(depth), out accepted));
            return accepted != 0;
        }

        /// <summary>One control step at host time t; the command's setpoint is for t + control period.</summary>
        public Command Tick(double t)
        {
            var setpoint = new double[Dof];
            Native.reflex_command c;
            Native.Check(Native.reflex_controller_tick(Handle, t, out c, setpoint, Native.Len(setpoint)));
            return new Command(c, setpoint);
        }

        /// <summary>The current joint setpoint (at creation the task's start).</summary>
        public double[] Setpoint()
        {
            var q = new double[Dof];
            Native.Check(Native.reflex_controller_setpoint(Handle, q, Native.Len(q)));
            return q;
        }

        /// <summary>Takes the oldest pending event with its JSON line; null when there is none.</summary>
        public Event NextEvent()
        {
            var h = Handle;
            Native.reflex_event e;
            byte available;
            Native.Check(Native.reflex_controller_next_event(h, out e, out available));
            if (available == 0) return null;
            return new Event(e, Native.ReadJson(ref json, (b, n) => Native.reflex_controller_event_json(h, b, n)));
        }
    }

    /// <summary>Reflex's cell simulator as a frame source (reflex_sim_*).</summary>
    public sealed class Simulator : ReflexObject<SimHandle>
    {
        private byte[] json = new byte[512];
        private int dof = -1;

        /// <summary>Opens a scenario file at time 0; options null keeps the scenario's settings.</summary>
        public Simulator(string scenarioPath, SimOptions options = null) : base(Open(scenarioPath, options)) { }

        private static SimHandle Open(string path, SimOptions options)
        {
            Native.NotNull(path, "scenarioPath");
            SimHandle h;
            if (options == null)
            {
                Native.Check(Native.reflex_sim_open(Native.Utf8z(path), IntPtr.Zero, out h));
            }
            else
            {
                var o = options.ToNative();
                Native.Check(Native.reflex_sim_open(Native.Utf8z(path), ref o, out h));
            }
            return h;
        }

        /// <summary>Sizes and clock.</summary>
        public SimInfo Info
        {
            get
            {
                Native.reflex_sim_info i;
                Native.Check(Native.reflex_sim_get_info(Handle, out i));
                return new SimInfo(i);
            }
        }

        private int Dof
        {
            get
            {
                if (dof < 0) dof = Info.Dof;
                return dof;
            }
        }

        /// <summary>The robot's joints at time 0.</summary>
        public double[] StartJoints()
        {
            var q = new double[Dof];
            Native.Check(Native.reflex_sim_start_joints(Handle, q, Native.Len(q)));
            return q;
        }

        /// <summary>A camera's name.</summary>
        public string CameraName(int camera)
        {
            var h = Handle;
            var buf = new byte[64];
            UIntPtr full;
            Native.Check(Native.reflex_sim_camera_name(h, Native.Index(camera, "camera"), buf, Native.Len(buf), out full));
            int n = Native.ToInt(full);
            if (n >= buf.Length)
            {
                buf = new byte[n + 1];
                Native.Check(Native.reflex_sim_camera_name(h, Native.Index(camera, "camera"), buf, Native.Len(buf), out full));
            }
            return Encoding.UTF8.GetString(buf, 0, n);
        }

        /// <summary>A camera's image size (after the options).</summary>
        public ImageSize CameraSize(int camera)
        {
            uint w, h;
            Native.Check(Native.reflex_sim_camera_size(Handle, Native.Index(camera, "camera"), out w, out h));
            return new ImageSize(checked((int)w), checked((int)h));
        }

        /// <summary>The controller the scenario describes, baselines rendered from the empty cell.</summary>
        public Controller CreateController()
        {
            ControllerHandle c;
            Native.Check(Native.reflex_controller_from_scenario(Handle, out c));
            return new Controller(c);
        }

        /// <summary>Starts the next step (obstacles move); returns its time. OutOfRange after the last step.</summary>
        public double BeginStep()
        {
            double t;
            Native.Check(Native.reflex_sim_begin_step(Handle, out t));
            return t;
        }

        /// <summary>Places the robot at the host's joints.</summary>
        public void SetJoints(double[] q)
        {
            Native.NotNull(q, "q");
            Native.Check(Native.reflex_sim_set_joints(Handle, q, Native.Len(q)));
        }

        /// <summary>Captures every camera due now; returns the number of frames delivered.</summary>
        public int Capture()
        {
            UIntPtr n;
            Native.Check(Native.reflex_sim_capture(Handle, out n));
            return Native.ToInt(n);
        }

        /// <summary>The index-th delivered frame's camera and stamp, without its values.</summary>
        public Delivery Delivered(int index)
        {
            UIntPtr camera;
            double stamp;
            Native.Check(Native.reflex_sim_delivered(Handle, Native.Index(index, "index"), out camera, out stamp, null, UIntPtr.Zero));
            return new Delivery(Native.ToInt(camera), stamp);
        }

        /// <summary>The index-th delivered frame, its values copied into `depth` (the camera's Width * Height values).</summary>
        public Delivery Delivered(int index, float[] depth)
        {
            Native.NotNull(depth, "depth");
            UIntPtr camera;
            double stamp;
            Native.Check(Native.reflex_sim_delivered(Handle, Native.Index(index, "index"), out camera, out stamp, depth, Native.Len(depth)));
            return new Delivery(Native.ToInt(camera), stamp);
        }

        /// <summary>Ends the step: the ground truth.</summary>
        public GroundTruth EndStep()
        {
            Native.reflex_ground_truth g;
            Native.Check(Native.reflex_sim_end_step(Handle, out g));
            return new GroundTruth(g);
        }

        /// <summary>Takes the oldest pending simulator event as its JSON line; null when there is none.</summary>
        public string NextEvent()
        {
            var h = Handle;
            byte available;
            Native.Check(Native.reflex_sim_next_event(h, out available));
            if (available == 0) return null;
            return Native.ReadJson(ref json, (b, n) => Native.reflex_sim_event_json(h, b, n));
        }
    }

    /// <summary>A running scenario with Reflex's controller in the loop, as `reflex run` (reflex_session_*).</summary>
    public sealed class Session : ReflexObject<SessionHandle>
    {
        public Session(string scenarioPath) : base(Open(scenarioPath)) { }

        private static SessionHandle Open(string path)
        {
            Native.NotNull(path, "scenarioPath");
            SessionHandle h;
            Native.Check(Native.reflex_session_open(Native.Utf8z(path), out h));
            return h;
        }

        /// <summary>Advances by one time step; stepping a finished session changes nothing.</summary>
        public SessionStatus Step()
        {
            Native.reflex_session_status s;
            Native.Check(Native.reflex_session_step(Handle, out s));
            return new SessionStatus(s);
        }
    }

    // ---------------------------------------------------------------------------------------
    // P/Invoke

    /// <summary>The C ABI as declared in reflex.h. Struct and field names are the C ones.</summary>
    internal static class Native
    {
        private const string Lib = "reflex";

        [StructLayout(LayoutKind.Sequential)]
        internal struct reflex_separation
        {
            [MarshalAs(UnmanagedType.I1)] public bool valid;
            public double s_p;
            public double s_h;
            public double s_r;
            public double s_s;
            public double c;
            public double z_d;
            public double z_r;
            public double obstacle_speed;
            public double robot_speed;
        }

        [StructLayout(LayoutKind.Sequential)]
        internal struct reflex_command
        {
            public double t;
            public State state;
            public Reason reason;
            public double speed_scale;
            public double target_scale;
            [MarshalAs(UnmanagedType.I1)] public bool stop;
            [MarshalAs(UnmanagedType.I1)] public bool new_path;
            [MarshalAs(UnmanagedType.I1)] public bool on_detour;
            [MarshalAs(UnmanagedType.I1)] public bool task_done;
            public double min_distance;
            public reflex_separation separation;
        }

        [StructLayout(LayoutKind.Sequential)]
        internal struct reflex_event
        {
            public EventKind kind;
            public double t;
            public State from;
            public State to;
            public Reason reason;
            public double min_distance;
            public double speed_scale;
            public uint waypoint;
            public ulong count;
        }

        [StructLayout(LayoutKind.Sequential)]
        internal struct reflex_engine_config
        {
            public IntPtr urdf_path;
            public IntPtr package_roots;
            public UIntPtr package_root_count;
            public IntPtr base_to_world;
            public double padding;
            public double clearance;
            public double static_radius;
            public uint static_method;
            public IntPtr srdf_path;
        }

        [StructLayout(LayoutKind.Sequential)]
        internal struct reflex_camera
        {
            public uint width;
            public uint height;
            public double fov_deg;
            public uint fov_axis;
            public double fx;
            public double fy;
            public double cx;
            public double cy;
            public uint depth_kind;
            public double min_range;
            public double max_range;
            [MarshalAs(UnmanagedType.ByValArray, SizeConst = 16)] public double[] camera_to_world;
        }

        [StructLayout(LayoutKind.Sequential)]
        internal struct reflex_report
        {
            public Detection state;
            public double min_distance;
            public int link_index;
            [MarshalAs(UnmanagedType.ByValArray, SizeConst = 3)] public double[] closest_on_link;
            [MarshalAs(UnmanagedType.ByValArray, SizeConst = 3)] public double[] closest_obstacle;
            public UIntPtr points_generated;
            public UIntPtr after_robot_filter;
            public UIntPtr after_static_filter;
            public UIntPtr obstacle_points;
            public UIntPtr clusters;
            public double seconds;
        }

        [StructLayout(LayoutKind.Sequential)]
        internal struct reflex_session_status
        {
            public double time;
            public ulong step;
            public State state;
            public double min_distance;
            public double true_min_distance;
            public ulong contacts;
            [MarshalAs(UnmanagedType.I1)] public bool done;
        }

        [StructLayout(LayoutKind.Sequential)]
        internal struct reflex_sim_options
        {
            [MarshalAs(UnmanagedType.I1)] public bool override_seed;
            public ulong seed;
            public double duration;
            public uint camera_width;
            public uint camera_height;
            public double max_camera_rate_hz;
        }

        [StructLayout(LayoutKind.Sequential)]
        internal struct reflex_sim_info
        {
            public UIntPtr dof;
            public UIntPtr camera_count;
            public double time_step;
            public ulong total_steps;
            public ulong seed;
        }

        [StructLayout(LayoutKind.Sequential)]
        internal struct reflex_ground_truth
        {
            public double time;
            public ulong step;
            public double min_distance;
            public ulong contacts;
            [MarshalAs(UnmanagedType.I1)] public bool done;
        }

        // Library
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern IntPtr reflex_version();
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern uint reflex_abi_version();
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern IntPtr reflex_status_name(uint status);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern UIntPtr reflex_last_error([Out] byte[] buf, UIntPtr len);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern IntPtr reflex_reason_name(uint reason);

        // Controller
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_new(byte[] config, byte[] base_dir, out ControllerHandle controller);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_open(byte[] path, out ControllerHandle controller);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern void reflex_controller_free(IntPtr controller);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_dof(ControllerHandle controller, out UIntPtr dof);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_state(ControllerHandle controller, out State state);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_camera_count(ControllerHandle controller, out UIntPtr count);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_camera_index(ControllerHandle controller, byte[] name, out UIntPtr index);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_camera_size(ControllerHandle controller, UIntPtr camera, out uint width, out uint height);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_set_baseline(ControllerHandle controller, UIntPtr camera, float[] frames, UIntPtr frame_count, UIntPtr values_per_frame, double[] joints, UIntPtr joint_count);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_add_baseline_view(ControllerHandle controller, UIntPtr camera, float[] frames, UIntPtr frame_count, UIntPtr values_per_frame, double[] joints, UIntPtr joint_count);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_push_joints(ControllerHandle controller, double t, double[] q, UIntPtr len);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_push_frame(ControllerHandle controller, UIntPtr camera, double t, double stamp, float[] depth, UIntPtr len, out byte accepted);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_tick(ControllerHandle controller, double t, out reflex_command command, [Out] double[] setpoint, UIntPtr setpoint_len);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_setpoint(ControllerHandle controller, [Out] double[] q, UIntPtr len);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_next_event(ControllerHandle controller, out reflex_event e, out byte available);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern UIntPtr reflex_controller_event_json(ControllerHandle controller, [Out] byte[] buf, UIntPtr len);

        // Engine
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_engine_config_default(out reflex_engine_config config);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_engine_new(ref reflex_engine_config config, out EngineHandle engine);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern void reflex_engine_free(IntPtr engine);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_engine_dof(EngineHandle engine, out UIntPtr dof);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_engine_link_count(EngineHandle engine, out UIntPtr count);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_engine_link_name(EngineHandle engine, UIntPtr index, [Out] byte[] buf, UIntPtr len);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_engine_add_camera(EngineHandle engine, ref reflex_camera camera, out uint id);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_engine_joint_positions(EngineHandle engine, [Out] double[] q, UIntPtr len);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_engine_set_joint_positions(EngineHandle engine, double[] positions, UIntPtr len);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_engine_capture_baseline(EngineHandle engine, uint camera, float[] depth, UIntPtr len);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_engine_process_frame(EngineHandle engine, uint camera, float[] depth, UIntPtr len, out reflex_report report);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_engine_debug_panic(EngineHandle engine);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_engine_plan(EngineHandle engine, double[] from, double[] to, UIntPtr n, double budget_s, out PathHandle path);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_engine_plan_checks(EngineHandle engine, double[] from, double[] to, UIntPtr n, ulong max_checks, out PathHandle path);

        // Path
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern UIntPtr reflex_path_len(PathHandle path);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_path_waypoint(PathHandle path, UIntPtr index, [Out] double[] q, UIntPtr n);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern double reflex_path_duration(PathHandle path);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_path_sample(PathHandle path, double t, [Out] double[] q, UIntPtr n);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern void reflex_path_free(IntPtr path);

        // Session
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_session_open(byte[] scenario_path, out SessionHandle session);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_session_step(SessionHandle session, out reflex_session_status status);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern void reflex_session_free(IntPtr session);

        // Simulator
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_sim_open(byte[] scenario_path, ref reflex_sim_options options, out SimHandle sim);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_sim_open(byte[] scenario_path, IntPtr no_options, out SimHandle sim);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern void reflex_sim_free(IntPtr sim);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_sim_get_info(SimHandle sim, out reflex_sim_info info);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_sim_start_joints(SimHandle sim, [Out] double[] q, UIntPtr len);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_sim_camera_name(SimHandle sim, UIntPtr camera, [Out] byte[] buf, UIntPtr len, out UIntPtr name_len);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_sim_camera_size(SimHandle sim, UIntPtr camera, out uint width, out uint height);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_controller_from_scenario(SimHandle sim, out ControllerHandle controller);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_sim_begin_step(SimHandle sim, out double t);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_sim_set_joints(SimHandle sim, double[] q, UIntPtr len);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_sim_capture(SimHandle sim, out UIntPtr count);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_sim_delivered(SimHandle sim, UIntPtr index, out UIntPtr camera, out double stamp, [Out] float[] depth, UIntPtr len);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_sim_end_step(SimHandle sim, out reflex_ground_truth truth);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern Status reflex_sim_next_event(SimHandle sim, out byte available);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)] internal static extern UIntPtr reflex_sim_event_json(SimHandle sim, [Out] byte[] buf, UIntPtr len);

        // Helpers

        /// <summary>Throws a ReflexException with this thread's last error unless `status` is Ok.</summary>
        internal static void Check(Status status)
        {
            if (status != Status.Ok) throw new ReflexException(status, LastError());
        }

        internal static string LastError()
        {
            var buf = new byte[1024];
            int n = ToInt(reflex_last_error(buf, Len(buf)));
            if (n >= buf.Length)
            {
                buf = new byte[n + 1];
                reflex_last_error(buf, Len(buf));
            }
            return Encoding.UTF8.GetString(buf, 0, Math.Min(n, buf.Length - 1));
        }

        internal delegate UIntPtr JsonCopy(byte[] buf, UIntPtr len);

        /// <summary>A JSON line through a reused buffer: one call when it fits, two when it grows.</summary>
        internal static string ReadJson(ref byte[] buf, JsonCopy copy)
        {
            int n = ToInt(copy(buf, Len(buf)));
            if (n >= buf.Length)
            {
                buf = new byte[2 * (n + 1)];
                n = ToInt(copy(buf, Len(buf)));
            }
            return Encoding.UTF8.GetString(buf, 0, n);
        }

        /// <summary>A NUL-terminated UTF-8 copy of `s` (Reflex refuses other encodings).</summary>
        internal static byte[] Utf8z(string s)
        {
            var bytes = new byte[Encoding.UTF8.GetByteCount(s) + 1];
            Encoding.UTF8.GetBytes(s, 0, s.Length, bytes, 0);
            return bytes;
        }

        internal static IntPtr AllocUtf8(string s)
        {
            var bytes = Utf8z(s);
            var p = Marshal.AllocHGlobal(bytes.Length);
            Marshal.Copy(bytes, 0, p, bytes.Length);
            return p;
        }

        /// <summary>A NUL-terminated UTF-8 string in a buffer.</summary>
        internal static string Utf8(byte[] buf)
        {
            int n = Array.IndexOf(buf, (byte)0);
            return Encoding.UTF8.GetString(buf, 0, n < 0 ? buf.Length : n);
        }

        /// <summary>A static NUL-terminated UTF-8 string of the library.</summary>
        internal static string Utf8(IntPtr p)
        {
            if (p == IntPtr.Zero) return null;
            int n = 0;
            while (Marshal.ReadByte(p, n) != 0) n++;
            var bytes = new byte[n];
            Marshal.Copy(p, bytes, 0, n);
            return Encoding.UTF8.GetString(bytes);
        }

        internal static UIntPtr Len(Array a)
        {
            return new UIntPtr((uint)a.Length);
        }

        internal static int ToInt(UIntPtr n)
        {
            return checked((int)n.ToUInt64());
        }

        internal static UIntPtr Index(int i, string name)
        {
            if (i < 0) throw new ArgumentOutOfRangeException(name, i, "must not be negative");
            return new UIntPtr((uint)i);
        }

        internal static uint CameraId(int i)
        {
            if (i < 0) throw new ArgumentOutOfRangeException("camera", i, "must not be negative");
            return (uint)i;
        }

        internal static void NotNull(object o, string name)
        {
            if (o == null) throw new ArgumentNullException(name);
        }
    }
}
