// HostLoop: bindings/c/examples/host_loop.c in C#. A host that runs its own robot and Reflex's
// reactive controller, taking its depth frames from Reflex's virtual cameras (Simulator).
//
//   mono HostLoop.exe SCENARIO.ron EVENTS.jsonl [--size WxH] [--rate HZ] [--duration S]
//
// Per control period: the simulator moves its obstacles; the host's robot stands at the last
// setpoint (an ideal position-controlled arm that reaches each setpoint within the period);
// the virtual cameras render it; the host pushes its joint state and every delivered frame
// into the controller, ticks it, and takes the setpoint for the next period. Every event of
// the simulator and of the controller goes to EVENTS.jsonl in the order `reflex run` writes
// them, so the file equals host_loop.c's (and `reflex run`'s) byte for byte for the same
// scenario, seed and options. Prints the ground truth at the end; exits 0 when the run had
// no contact, 3 when it had one, 1 on an error.
using System;
using System.Globalization;
using System.IO;
using System.Text;

namespace Reflex
{
    /// <summary>What a host loop run measured.</summary>
    public sealed class HostLoopResult
    {
        public ulong Steps { get; internal set; }
        public double Time { get; internal set; }
        public ulong Contacts { get; internal set; }
        /// <summary>The smallest true distance of the run, metres; +Infinity when no obstacle was present.</summary>
        public double ClosestTrueDistance { get; internal set; }
        public ulong Stops { get; internal set; }
        public State FinalState { get; internal set; }
        /// <summary>Lines written to the event log.</summary>
        public int Events { get; internal set; }
    }

    public sealed class HostLoop
    {
        /// <summary>What the loop was doing (for error messages).</summary>
        public string Stage { get; private set; }

        private readonly TextWriter events;
        private readonly TextWriter log;
        private int lines;

        /// <summary>`events` receives the JSON lines ("\n" after each); `log` the stop messages.</summary>
        public HostLoop(TextWriter events, TextWriter log)
        {
            this.events = events;
            this.log = log;
            Stage = "starting";
        }

        /// <summary>Runs the scenario to its end (options may be null: the scenario's settings).</summary>
        public HostLoopResult Run(string scenario, SimOptions options)
        {
            Stage = "opening the scenario";
            using (var sim = new Simulator(scenario, options))
            {
                Stage = "reading the scenario";
                SimInfo info = sim.Info;
                Stage = "creating the controller";
                using (var controller = sim.CreateController())
                {
                    Stage = "reading a camera";
                    var frames = new float[info.CameraCount][];
                    for (int c = 0; c < info.CameraCount; c++) frames[c] = new float[sim.CameraSize(c).Pixels];
                    // The host's robot starts where the task starts.
                    Stage = "reading the start";
                    double[] q = controller.Setpoint();
                    WriteSimEvents(sim);

                    var result = new HostLoopResult { ClosestTrueDistance = double.PositiveInfinity };
                    GroundTruth truth = null;
                    while (truth == null || !truth.Done)
                    {
                        Stage = "stepping";
                        double t = sim.BeginStep();
                        Stage = "placing the robot";
                        sim.SetJoints(q);
                        Stage = "capturing";
                        int delivered = sim.Capture();
                        WriteSimEvents(sim);

                        Stage = "pushing joints";
                        controller.PushJoints(t, q);
                        for (int k = 0; k < delivered; k++)
                        {
                            Stage = "reading a frame";
                            Delivery d = sim.Delivered(k);
                            float[] depth = frames[d.Camera];
                            d = sim.Delivered(k, depth);
                            Stage = "pushing a frame";
                            controller.PushFrame(d.Camera, t, d.Stamp, depth);
                        }
                        Stage = "ticking";
                        Command command = controller.Tick(t);
                        WriteControllerEvents(controller, result);

                        Stage = "measuring";
                        truth = sim.EndStep();
                        WriteSimEvents(sim);
                        if (truth.MinDistance < result.ClosestTrueDistance) result.ClosestTrueDistance = truth.MinDistance;

                        // The host's robot: a position-controlled arm that reaches the setpoint in one period.
                        q = command.Setpoint;
                    }
                    Stage = "reading the state";
                    result.FinalState = controller.State;
                    result.Steps = truth.Step;
                    result.Time = truth.Time;
                    result.Contacts = truth.Contacts;
                    result.Events = lines;
                    Stage = "done";
                    return result;
                }
            }
        }

        private void WriteSimEvents(Simulator sim)
        {
            Stage = "reading events";
            for (string line = sim.NextEvent(); line != null; line = sim.NextEvent()) WriteLine(line);
        }

        private void WriteControllerEvents(Controller controller, HostLoopResult result)
        {
            Stage = "reading events";
            for (Event e = controller.NextEvent(); e != null; e = controller.NextEvent())
            {
                if (e.Kind == EventKind.StateChanged && e.To == State.Stopping)
                {
                    result.Stops++;
                    log.WriteLine("HostLoop: t = " + Fixed(e.T, 2) + " s: stopping (" + Library.ReasonName(e.Reason) +
                                  "), measured " + Fixed(e.MinDistance, 3) + " m");
                }
                WriteLine(e.Json);
            }
        }

        private void WriteLine(string line)
        {
            events.Write(line);
            events.Write('\n');
            lines++;
        }

        /// <summary>printf's %.Nf: invariant digits, "inf" and "nan" as C writes them.</summary>
        public static string Fixed(double v, int digits)
        {
            if (double.IsNaN(v)) return "nan";
            if (double.IsPositiveInfinity(v)) return "inf";
            if (double.IsNegativeInfinity(v)) return "-inf";
            return v.ToString("F" + digits, CultureInfo.InvariantCulture);
        }

        private static int Usage(string message)
        {
            Console.Error.WriteLine("HostLoop: " + message);
            return 1;
        }

        public static int Main(string[] args)
        {
            if (args.Length < 2)
                return Usage("usage: HostLoop SCENARIO.ron EVENTS.jsonl [--size WxH] [--rate HZ] [--duration S]");
            var options = new SimOptions(); // zero: the scenario's settings
            var inv = CultureInfo.InvariantCulture;
            for (int i = 2; i + 1 < args.Length; i += 2)
            {
                string value = args[i + 1];
                if (args[i] == "--size")
                {
                    string[] wh = value.Split('x');
                    int w, h;
                    if (wh.Length != 2 || !int.TryParse(wh[0], NumberStyles.None, inv, out w) ||
                        !int.TryParse(wh[1], NumberStyles.None, inv, out h))
                        return Usage("--size takes WxH, e.g. 128x106");
                    options.CameraWidth = w;
                    options.CameraHeight = h;
                }
                else if (args[i] == "--rate" || args[i] == "--duration")
                {
                    double x;
                    if (!double.TryParse(value, NumberStyles.Float, inv, out x))
                        return Usage(args[i] + " takes a number, got " + value);
                    if (args[i] == "--rate") options.MaxCameraRateHz = x;
                    else options.Duration = x;
                }
                else
                {
                    return Usage("unknown option " + args[i]);
                }
            }

            StreamWriter events;
            try
            {
                events = new StreamWriter(args[1], false, new UTF8Encoding(false), 1 << 16);
            }
            catch (Exception e)
            {
                return Usage(args[1] + ": " + e.Message);
            }
            var loop = new HostLoop(events, Console.Error);
            try
            {
                using (events)
                {
                    HostLoopResult r = loop.Run(args[0], options);
                    Console.WriteLine("HostLoop: " + r.Steps + " steps, " + Fixed(r.Time, 2) + " s, contacts " + r.Contacts +
                                      ", closest true distance " + Fixed(r.ClosestTrueDistance, 3) + " m, " + r.Stops +
                                      " stops, final state " + (int)r.FinalState);
                    return r.Contacts == 0 ? 0 : 3;
                }
            }
            catch (ReflexException e)
            {
                Console.Error.WriteLine("HostLoop: " + loop.Stage + ": " + e.StatusName + ": " + e.Message);
                return 1;
            }
            catch (IOException e)
            {
                Console.Error.WriteLine("HostLoop: " + args[1] + ": " + e.Message);
                return 1;
            }
            catch (DllNotFoundException)
            {
                Console.Error.WriteLine("HostLoop: libreflex.so not found: put its folder in LD_LIBRARY_PATH (or map it in Reflex.dll.config)");
                return 1;
            }
        }
    }
}
