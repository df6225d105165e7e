//! `reflex bench --transport`: four 512 x 424 cameras at 30 Hz and joint states at 500 Hz,
//! each from its own Zenoh session over localhost TCP, into one engine (`reflex serve`'s node
//! loop, ticking on the joint states: every joint state with the robot's 2 ms control period,
//! and once with the scenario's 10 ms for comparison). Per case: the time from a frame's
//! publication to its delivery by Zenoh, to the node loop taking it, to the end of its
//! decoding, of its processing, and to the command of the tick that used it (median, p99,
//! max), frames lost, bytes per frame, and CPU: the whole process, the receiving node's
//! thread (decoding and the controller), the publishers' threads (encoding and `put`), and
//! the rest (Zenoh's runtime: the links of every session). The decode-only cases (a
//! subscriber that decodes and drops) give the CPU the transport itself costs.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use reflex_app::{Controller, ControllerOptions};
use reflex_sim::simulation::BASELINE_FRAMES;
use reflex_sim::{Scenario, SimOptions, World};
use reflex_transport::node::{Inlet, Outlet, ServeOptions, ServeReport, serve};
use reflex_transport::stats::Latency;
use reflex_transport::wire::{self, Compression, DepthFormat, DepthMeta, Kind};
use reflex_transport::{Clock, Engine, Keys, NetConfig, TransportError};

use crate::error::CliError;

const CAMERAS: usize = 4;
const CAMERA_HZ: f64 = 30.0;
const JOINT_HZ: f64 = 500.0;

/// One measured case.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Case {
    pub format: &'static str,
    pub compression: &'static str,
    pub engine: bool,
    /// The engine's control period, seconds (it ticks on the first joint state after each).
    pub control_period: Option<f64>,
    /// Batches of a link's data queue (Zenoh's default: 2).
    pub data_queue: usize,
    /// A frame's capture stamp is this much before its publication, seconds (0: stamped at
    /// publication, so it waits for the robot's next joint state).
    pub capture_lead: f64,
    pub seconds: f64,
    pub frames_sent: u64,
    pub frames_received: u64,
    pub frames_lost: u64,
    pub bytes_per_frame: usize,
    pub to_delivery_ms: serde_json::Value,
    pub to_arrival_ms: serde_json::Value,
    pub to_decoded_ms: serde_json::Value,
    pub to_processed_ms: serde_json::Value,
    pub to_command_ms: serde_json::Value,
    /// `to_command_ms` of the frames published from the second second on (the steady state,
    /// without the controller's first frames).
    pub to_command_steady_ms: serde_json::Value,
    /// Decoding of one frame alone.
    pub decode_ms: serde_json::Value,
    /// One tick of the controller alone.
    pub tick_ms: serde_json::Value,
    /// Process CPU (all threads: publishers, Zenoh, engine) over the case, in cores.
    pub cpu_cores: f64,
    /// The receiving node's thread (receive, decode, the controller), cores.
    pub cpu_node: f64,
    /// The publishers' threads (encode, put), cores.
    pub cpu_publishers: f64,
    /// The rest of the process: Zenoh's runtime threads (every session's links), cores.
    pub cpu_zenoh: f64,
    /// `uptime`'s 1-minute load average at the start of the case.
    pub load_1min: Option<f64>,
}

/// utime + stime of a `/proc/.../stat` file, seconds (fields 14 and 15, in clock ticks).
fn cpu_of(stat: &str) -> f64 {
    let Ok(s) = std::fs::read_to_string(stat) else {
        return f64::NAN;
    };
    let after = s.rsplit_once(')').map_or("", |x| x.1);
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| {
        f.get(i)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    (ticks(11) + ticks(12)) / 100.0
}

fn cpu_seconds() -> f64 {
    cpu_of("/proc/self/stat")
}

/// The calling thread's CPU, seconds.
fn thread_cpu_seconds() -> f64 {
    cpu_of("/proc/thread-self/stat")
}

fn load_1min() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

struct Setup {
    spec: reflex_app::ControllerSpec,
    source: reflex_app::config::Source,
    frame: Vec<f32>,
    baseline: Vec<Vec<f32>>,
    meta: DepthMeta,
    q: Vec<f64>,
}

fn setup() -> Result<Setup, CliError> {
    let loaded = Scenario::load(std::path::Path::new(super::run::DEFAULT_SCENARIO))?;
    let robot = loaded.scenario.robot.load(&loaded.source)?;
    let options = SimOptions {
        react: true,
        ..Default::default()
    };
    let mut world = World::new(&loaded, &robot, &options.world())?;
    let baseline = world.baseline_frames(0, BASELINE_FRAMES)?;
    world.set_joints(&robot.start)?;
    let frame = world.capture_now(0)?.depth.clone();
    let meta = DepthMeta::for_camera(
        "",
        world.camera_model(0).expect("a camera"),
        DepthFormat::F32,
        Compression::None,
    );
    let mut spec = loaded.scenario.controller_spec(world.seed());
    let camera = spec.cameras[0].clone();
    spec.cameras = (0..CAMERAS)
        .map(|i| {
            let mut c = camera.clone();
            c.name = format!("cam{i}");
            c
        })
        .collect();
    Ok(Setup {
        spec,
        source: loaded.source,
        frame,
        baseline,
        meta,
        q: robot.start.clone(),
    })
}

fn net(endpoint: &str, listen: bool, c: &CaseSpec) -> NetConfig {
    let e = vec![endpoint.to_string()];
    NetConfig {
        listen: if listen { e.clone() } else { Vec::new() },
        connect: if listen { Vec::new() } else { e },
        multicast: false,
        client: false,
        data_queue: c.data_queue,
    }
}

/// What one case measures.
#[derive(Debug, Clone, Copy)]
struct CaseSpec {
    format: DepthFormat,
    compression: Compression,
    engine: bool,
    control_period: f64,
    data_queue: usize,
    capture_lead: f64,
}

/// When the publishers start: every publisher connects and declares first, then all start
/// together at one instant [`SETTLE`] later, as cameras that have been running do (a
/// publisher that started on its own clock before its session was up would send the frames
/// it missed in one burst).
struct StartLine {
    connected: std::sync::Barrier,
    start: std::sync::OnceLock<Instant>,
    go: std::sync::Barrier,
}

/// From the last publisher's connection to the first frame: Zenoh's routes to the
/// subscriber are set up by then.
const SETTLE: Duration = Duration::from_millis(500);

impl StartLine {
    fn new(publishers: usize) -> Arc<Self> {
        Arc::new(Self {
            connected: std::sync::Barrier::new(publishers + 1),
            start: std::sync::OnceLock::new(),
            go: std::sync::Barrier::new(publishers + 1),
        })
    }

    /// A publisher: connected; returns the common start.
    fn ready(&self) -> Instant {
        self.connected.wait();
        self.go.wait();
        *self.start.get().expect("set before the second barrier")
    }

    /// The measuring thread: waits for every publisher and returns the start.
    fn release(&self) -> Instant {
        self.connected.wait();
        let start = *self.start.get_or_init(|| Instant::now() + SETTLE);
        self.go.wait();
        start
    }
}

/// Publishes `send(k)` at `k / hz + phase` seconds after the common start for `k` while
/// that is before `until`, each on its own Zenoh session; returns the thread's CPU seconds.
fn periodic(
    endpoint: String,
    c: CaseSpec,
    key: String,
    line: Arc<StartLine>,
    (hz, phase, until): (f64, f64, f64),
    mut send: impl FnMut(&mut Outlet, &str, f64) -> Result<(), TransportError> + Send + 'static,
) -> std::thread::JoinHandle<Result<f64, TransportError>> {
    std::thread::spawn(move || {
        // A failed connection still reaches the start line, or the others would wait forever.
        let session = net(&endpoint, false, &c).open();
        let outlet = match &session {
            Ok(session) => {
                let mut out = Outlet::new(session, false);
                out.declare(&key).map(|()| out)
            }
            Err(e) => Err(TransportError::Zenoh(e.to_string())),
        };
        let start = line.ready();
        let mut out = outlet?;
        let cpu0 = thread_cpu_seconds();
        let mut k = 0u64;
        loop {
            let due = k as f64 / hz + phase;
            if due >= until {
                break;
            }
            let at = start + Duration::from_secs_f64(due);
            std::thread::sleep(at.saturating_duration_since(Instant::now()));
            let now = Instant::now().saturating_duration_since(start);
            send(&mut out, &key, now.as_secs_f64())?;
            k += 1;
        }
        let cpu = thread_cpu_seconds() - cpu0;
        // Let the last messages leave before the session closes.
        std::thread::sleep(Duration::from_millis(300));
        Ok(cpu)
    })
}

fn case(s: &Setup, c: CaseSpec, seconds: f64) -> Result<Case, CliError> {
    let port = reflex_transport::net::free_local_port()?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let keys = Keys::new(&format!("bench{port}"), "arm")?;
    let stop = Arc::new(AtomicBool::new(false));
    let received = Arc::new(AtomicU64::new(0));
    let load = load_1min();

    // The receiving side.
    let node = {
        let (keys, stop, received, endpoint) = (
            keys.clone(),
            stop.clone(),
            received.clone(),
            endpoint.clone(),
        );
        let controller = if c.engine {
            let mut spec = s.spec.clone();
            spec.control_period = c.control_period;
            Some(Controller::new(
                &spec,
                &s.source,
                ControllerOptions::default(),
            )?)
        } else {
            None
        };
        std::thread::spawn(move || -> Result<(ServeReport, f64), TransportError> {
            let session = net(&endpoint, true, &c).open()?;
            if let Some(controller) = controller {
                let mut engine = Engine::new(controller, Clock::Joints);
                let options = ServeOptions {
                    keys,
                    diagnostics_period: Duration::from_millis(100),
                    input_timeout: Duration::from_secs(1_000_000),
                    exit_idle: None,
                    max_run: Some(Duration::from_secs(600)),
                    stop: Some(stop),
                };
                // The thread's CPU from the first frame on (baselines excluded): the serve
                // loop runs in this thread.
                let cpu0 = thread_cpu_seconds();
                let r = serve(&session, &mut engine, Clock::Joints, &options, None)?;
                let cpu = thread_cpu_seconds() - cpu0;
                received.store(engine.counters().frames, Ordering::Relaxed);
                Ok((r, cpu))
            } else {
                let sub = reflex_transport::node::Receiver::new(&session, keys.cameras())?;
                let mut r = ServeReport::default();
                let (mut depth, mut scratch) = (Vec::new(), Vec::new());
                let cpu0 = thread_cpu_seconds();
                while !stop.load(Ordering::Relaxed) {
                    let Some(bytes) = sub.recv(Duration::from_millis(20))? else {
                        continue;
                    };
                    let taken = reflex_transport::net::wall_ns();
                    let (h, body) = wire::read_header(&bytes)?;
                    wire::decode_depth(body, h.kind, &mut depth, &mut scratch)?;
                    let decoded = reflex_transport::net::wall_ns();
                    if h.kind == Kind::Depth {
                        for (l, at) in [(&mut r.to_arrival, taken), (&mut r.to_decoded, decoded)] {
                            l.pending(h.sent_ns);
                            l.used(at);
                        }
                        r.decode.push(decoded - taken);
                        received.fetch_add(1, Ordering::Relaxed);
                    }
                }
                Ok((r, thread_cpu_seconds() - cpu0))
            }
        })
    };

    // Wait for the receiver; the engine also takes its baselines.
    let session = net(&endpoint, false, &c).open()?;
    let mut out = Outlet::new(&session, false);
    if c.engine {
        let inlet = Inlet::new(&session, &keys)?;
        inlet.diagnostics_until(Duration::from_secs(30), |_| true)?;
        loop {
            for i in 0..CAMERAS {
                let meta = DepthMeta {
                    camera: format!("cam{i}"),
                    step: s.baseline.len() as u64,
                    ..s.meta.clone()
                };
                for f in &s.baseline {
                    out.depth(&keys.baseline(&meta.camera), Kind::Baseline, 0.0, &meta, f)?;
                }
            }
            if inlet
                .diagnostics_until(Duration::from_secs(3), |v| v["ready"] == true)
                .is_ok()
            {
                break;
            }
        }
    } else {
        std::thread::sleep(Duration::from_millis(500));
    }

    let line = StartLine::new(CAMERAS + 1);
    let sent = Arc::new(AtomicU64::new(0));
    let bytes = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let mut threads = Vec::new();
    for i in 0..CAMERAS {
        let (sent, bytes) = (sent.clone(), bytes.clone());
        let meta = DepthMeta {
            camera: format!("cam{i}"),
            format: c.format,
            compression: c.compression,
            ..s.meta.clone()
        };
        let frame = s.frame.clone();
        // Cameras out of phase, as free-running devices are.
        let phase = i as f64 / CAMERAS as f64 / CAMERA_HZ;
        threads.push(periodic(
            endpoint.clone(),
            c,
            keys.depth(&meta.camera),
            line.clone(),
            (CAMERA_HZ, phase, seconds),
            move |out, key, now| {
                let stamp = (now - c.capture_lead).max(0.0);
                let n = out.depth(key, Kind::Depth, stamp, &meta, &frame)?;
                bytes.store(n, Ordering::Relaxed);
                sent.fetch_add(1, Ordering::Relaxed);
                Ok(())
            },
        ));
    }
    let q = s.q.clone();
    threads.push(periodic(
        endpoint.clone(),
        c,
        keys.joints(),
        line.clone(),
        (JOINT_HZ, 0.0, seconds + 0.2),
        move |out, key, t| out.joints(key, t, &q),
    ));
    let start = line.release();
    let steady_ns = reflex_transport::net::wall_ns()
        + start.saturating_duration_since(Instant::now()).as_nanos() as u64
        + 1_000_000_000;
    let cpu0 = cpu_seconds();
    let mut cpu_publishers = 0.0;
    for t in threads {
        cpu_publishers += t
            .join()
            .map_err(|_| CliError::Input("a publisher thread panicked".into()))??;
    }
    let cpu = cpu_seconds() - cpu0;
    let wall = start.elapsed().as_secs_f64();
    std::thread::sleep(Duration::from_millis(500));
    stop.store(true, Ordering::Relaxed);
    let (r, cpu_node) = node
        .join()
        .map_err(|_| CliError::Input("the receiving thread panicked".into()))??;
    let frames_sent = sent.load(Ordering::Relaxed);
    let frames_received = received.load(Ordering::Relaxed);
    let ms = |l: &Latency| l.summary_ms();
    Ok(Case {
        format: match c.format {
            DepthFormat::F32 => "f32",
            DepthFormat::U16Mm => "u16 mm",
        },
        compression: match c.compression {
            Compression::None => "none",
            Compression::Lz4 => "lz4",
        },
        engine: c.engine,
        control_period: c.engine.then_some(c.control_period),
        data_queue: c.data_queue,
        capture_lead: c.capture_lead,
        seconds,
        frames_sent,
        frames_received,
        frames_lost: frames_sent.saturating_sub(frames_received),
        bytes_per_frame: bytes.load(Ordering::Relaxed),
        to_delivery_ms: ms(&r.to_delivery),
        to_arrival_ms: ms(&r.to_arrival),
        to_decoded_ms: ms(&r.to_decoded),
        to_processed_ms: ms(&r.to_processed),
        to_command_ms: ms(&r.to_command),
        to_command_steady_ms: r.to_command.summary_from_ms(steady_ns),
        decode_ms: ms(&r.decode),
        tick_ms: ms(&r.tick),
        cpu_cores: cpu / wall,
        cpu_node: cpu_node / wall,
        cpu_publishers: cpu_publishers / wall,
        cpu_zenoh: (cpu - cpu_node - cpu_publishers).max(0.0) / wall,
        load_1min: load,
    })
}

/// Runs every case for `seconds` each.
pub fn run(seconds: f64, json: bool) -> Result<(), CliError> {
    let s = setup()?;
    let robot_period = 1.0 / JOINT_HZ;
    let scenario_period = s.spec.control_period;
    let q = reflex_transport::net::DATA_QUEUE;
    let mut specs = Vec::new();
    let formats = [
        (DepthFormat::U16Mm, Compression::None),
        (DepthFormat::U16Mm, Compression::Lz4),
        (DepthFormat::F32, Compression::None),
        (DepthFormat::F32, Compression::Lz4),
    ];
    for engine in [false, true] {
        for (format, compression) in formats {
            specs.push(CaseSpec {
                format,
                compression,
                engine,
                control_period: robot_period,
                data_queue: q,
                capture_lead: 0.0,
            });
        }
    }
    // The scenario's control period, and Zenoh's default queue, for comparison.
    let base = CaseSpec {
        format: DepthFormat::U16Mm,
        compression: Compression::None,
        engine: true,
        control_period: robot_period,
        data_queue: q,
        capture_lead: 0.0,
    };
    specs.push(CaseSpec {
        control_period: scenario_period,
        ..base
    });
    specs.push(CaseSpec {
        data_queue: 2,
        format: DepthFormat::F32,
        ..base
    });
    // Stamped at capture, a joint period before publication (as a camera stamps its
    // exposure): the frame needs no wait for the robot's clock.
    specs.push(CaseSpec {
        capture_lead: robot_period,
        ..base
    });
    let mut cases = Vec::new();
    for c in specs {
        eprintln!(
            "bench --transport: {} {:?} {:?}, control period {} ms, data queue {}, capture {} ms before publication, for {seconds} s",
            if c.engine { "engine" } else { "decode only" },
            c.format,
            c.compression,
            c.control_period * 1e3,
            c.data_queue,
            c.capture_lead * 1e3
        );
        cases.push(case(&s, c, seconds)?);
    }
    if json {
        let doc = serde_json::json!({
            "schema": "reflex.bench_transport",
            "version": 2,
            "cameras": CAMERAS,
            "camera_hz": CAMERA_HZ,
            "joint_hz": JOINT_HZ,
            "profile": if cfg!(debug_assertions) { "debug" } else { "release" },
            "cores": std::thread::available_parallelism().map_or(0, |n| n.get()),
            "cases": cases,
        });
        println!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
        return Ok(());
    }
    let ms = |v: &serde_json::Value| {
        let f = |k: &str| v[k].as_f64().map_or("-".to_string(), |x| format!("{x:.2}"));
        format!("{} / {} / {}", f("median"), f("p99"), f("max"))
    };
    println!(
        "{CAMERAS} cameras {}x{} at {CAMERA_HZ} Hz + joints at {JOINT_HZ} Hz, localhost TCP, one process (a Zenoh session per publisher), {} build, {} core(s); latencies from a frame's publication, median / p99 / max ms",
        s.meta.width,
        s.meta.height,
        if cfg!(debug_assertions) {
            "debug"
        } else {
            "release"
        },
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    println!(
        "| receiver | period ms | queue | stamp lead ms | pixels | lz4 | bytes/frame | sent | lost | delivered | taken | decoded | processed | command | command after 1 s | decode | tick | CPU cores: all / node / publishers / zenoh | load |"
    );
    println!(
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    );
    for c in &cases {
        println!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} / {:.2} / {:.2} / {:.2} | {} |",
            if c.engine { "engine" } else { "decode only" },
            c.control_period
                .map_or("-".to_string(), |p| format!("{:.0}", p * 1e3)),
            c.data_queue,
            c.capture_lead * 1e3,
            c.format,
            if c.compression == "lz4" { "yes" } else { "no" },
            c.bytes_per_frame,
            c.frames_sent,
            c.frames_lost,
            ms(&c.to_delivery_ms),
            ms(&c.to_arrival_ms),
            ms(&c.to_decoded_ms),
            ms(&c.to_processed_ms),
            ms(&c.to_command_ms),
            ms(&c.to_command_steady_ms),
            ms(&c.decode_ms),
            ms(&c.tick_ms),
            c.cpu_cores,
            c.cpu_node,
            c.cpu_publishers,
            c.cpu_zenoh,
            c.load_1min.map_or("-".to_string(), |l| format!("{l:.2}"))
        );
    }
    Ok(())
}
