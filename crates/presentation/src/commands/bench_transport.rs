//! `reflex bench --transport`: four 512 x 424 cameras at 30 Hz and joint states at 500 Hz,
//! each from its own Zenoh session over localhost TCP, into one engine (`reflex serve`'s node
//! loop, ticking on the joint states). Per case: the time from a frame's publication to its
//! arrival, to the end of its processing, and to the command of the tick that used it (median,
//! p99), frames lost, bytes per frame, and the process's CPU; the transport-only cases (a
//! subscriber that decodes and drops) give the CPU the transport itself costs.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use reflex_app::{Controller, ControllerOptions};
use reflex_sim::simulation::BASELINE_FRAMES;
use reflex_sim::{Scenario, SimOptions, World};
use reflex_transport::node::{Inlet, Outlet, ServeOptions, serve};
use reflex_transport::stats::Latency;
use reflex_transport::wire::{self, Compression, DepthFormat, DepthMeta, Kind, NO_STEP};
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
    pub seconds: f64,
    pub frames_sent: u64,
    pub frames_received: u64,
    pub frames_lost: u64,
    pub bytes_per_frame: usize,
    pub to_arrival_ms: serde_json::Value,
    pub to_processed_ms: serde_json::Value,
    pub to_command_ms: serde_json::Value,
    /// Process CPU (all threads: publishers, Zenoh, engine) over the case, in cores.
    pub cpu_cores: f64,
}

fn cpu_seconds() -> f64 {
    // utime + stime of this process, in clock ticks (fields 14 and 15 of /proc/self/stat).
    let Ok(s) = std::fs::read_to_string("/proc/self/stat") else {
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
    let m = world.camera_model(0).expect("a camera");
    let k = m.intrinsics();
    let meta = DepthMeta {
        camera: String::new(),
        width: m.width(),
        height: m.height(),
        intrinsics: [k.fx, k.fy, k.cx, k.cy],
        format: DepthFormat::F32,
        compression: Compression::None,
        step: NO_STEP,
    };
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

fn net(endpoint: &str, listen: bool) -> NetConfig {
    let e = vec![endpoint.to_string()];
    NetConfig {
        listen: if listen { e.clone() } else { Vec::new() },
        connect: if listen { Vec::new() } else { e },
        multicast: false,
        client: false,
    }
}

fn case(
    s: &Setup,
    format: DepthFormat,
    compression: Compression,
    engine: bool,
    seconds: f64,
) -> Result<Case, CliError> {
    let port = reflex_transport::net::free_local_port()?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let keys = Keys::new(&format!("bench{port}"), "arm")?;
    let stop = Arc::new(AtomicBool::new(false));
    let received = Arc::new(std::sync::atomic::AtomicU64::new(0));

    // The receiving side.
    let node = {
        let (keys, stop, received, endpoint) = (
            keys.clone(),
            stop.clone(),
            received.clone(),
            endpoint.clone(),
        );
        let controller = if engine {
            Some(Controller::new(
                &s.spec,
                &s.source,
                ControllerOptions::default(),
            )?)
        } else {
            None
        };
        std::thread::spawn(
            move || -> Result<(Latency, Latency, Latency), TransportError> {
                let session = net(&endpoint, true).open()?;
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
                    let r = serve(&session, &mut engine, Clock::Joints, &options, None)?;
                    let c = engine.counters();
                    received.store(c.frames, Ordering::Relaxed);
                    Ok((r.to_arrival, r.to_processed, r.to_command))
                } else {
                    let sub = reflex_transport::node::Receiver::new(&session, keys.cameras())?;
                    let (mut arrival, mut depth, mut scratch) =
                        (Latency::default(), Vec::new(), Vec::new());
                    while !stop.load(Ordering::Relaxed) {
                        let Some(bytes) = sub.recv(Duration::from_millis(20))? else {
                            continue;
                        };
                        let now = reflex_transport::net::wall_ns();
                        let (h, body) = wire::read_header(&bytes)?;
                        wire::decode_depth(body, h.kind, &mut depth, &mut scratch)?;
                        if h.kind == Kind::Depth {
                            arrival.pending(h.sent_ns);
                            arrival.used(now);
                            received.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    Ok((arrival, Latency::default(), Latency::default()))
                }
            },
        )
    };

    // Wait for the receiver; the engine also takes its baselines.
    let session = net(&endpoint, false).open()?;
    let mut out = Outlet::new(&session, false);
    if engine {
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

    let start = Instant::now();
    let cpu0 = cpu_seconds();
    let sent = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let bytes = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let mut threads = Vec::new();
    for i in 0..CAMERAS {
        let (keys, endpoint, sent, bytes) =
            (keys.clone(), endpoint.clone(), sent.clone(), bytes.clone());
        let meta = DepthMeta {
            camera: format!("cam{i}"),
            format,
            compression,
            ..s.meta.clone()
        };
        let frame = s.frame.clone();
        threads.push(std::thread::spawn(move || -> Result<(), TransportError> {
            let session = net(&endpoint, false).open()?;
            let mut out = Outlet::new(&session, false);
            let key = keys.depth(&meta.camera);
            out.declare(&key)?;
            let mut k = 0u64;
            loop {
                // Cameras out of phase, as free-running devices are.
                let due =
                    Duration::from_secs_f64((k as f64 + i as f64 / CAMERAS as f64) / CAMERA_HZ);
                if due.as_secs_f64() >= seconds {
                    break;
                }
                if let Some(wait) = due.checked_sub(start.elapsed()) {
                    std::thread::sleep(wait);
                }
                let stamp = start.elapsed().as_secs_f64();
                let n = out.depth(&key, Kind::Depth, stamp, &meta, &frame)?;
                bytes.store(n, Ordering::Relaxed);
                sent.fetch_add(1, Ordering::Relaxed);
                k += 1;
            }
            std::thread::sleep(Duration::from_millis(300));
            Ok(())
        }));
    }
    {
        let (keys, endpoint, q) = (keys.clone(), endpoint.clone(), s.q.clone());
        threads.push(std::thread::spawn(move || -> Result<(), TransportError> {
            let session = net(&endpoint, false).open()?;
            let mut out = Outlet::new(&session, false);
            let key = keys.joints();
            out.declare(&key)?;
            let mut k = 0u64;
            loop {
                let due = Duration::from_secs_f64(k as f64 / JOINT_HZ);
                if due.as_secs_f64() >= seconds + 0.2 {
                    break;
                }
                if let Some(wait) = due.checked_sub(start.elapsed()) {
                    std::thread::sleep(wait);
                }
                out.joints(&key, start.elapsed().as_secs_f64(), &q)?;
                k += 1;
            }
            Ok(())
        }));
    }
    for t in threads {
        t.join()
            .map_err(|_| CliError::Input("a publisher thread panicked".into()))??;
    }
    let cpu = cpu_seconds() - cpu0;
    let wall = start.elapsed().as_secs_f64();
    std::thread::sleep(Duration::from_millis(500));
    stop.store(true, Ordering::Relaxed);
    let (arrival, processed, command) = node
        .join()
        .map_err(|_| CliError::Input("the receiving thread panicked".into()))??;
    let frames_sent = sent.load(Ordering::Relaxed);
    let frames_received = received.load(Ordering::Relaxed);
    Ok(Case {
        format: match format {
            DepthFormat::F32 => "f32",
            DepthFormat::U16Mm => "u16 mm",
        },
        compression: match compression {
            Compression::None => "none",
            Compression::Lz4 => "lz4",
        },
        engine,
        seconds,
        frames_sent,
        frames_received,
        frames_lost: frames_sent.saturating_sub(frames_received),
        bytes_per_frame: bytes.load(Ordering::Relaxed),
        to_arrival_ms: arrival.summary_ms(),
        to_processed_ms: processed.summary_ms(),
        to_command_ms: command.summary_ms(),
        cpu_cores: cpu / wall,
    })
}

/// Runs every case for `seconds` each.
pub fn run(seconds: f64, json: bool) -> Result<(), CliError> {
    let s = setup()?;
    let mut cases = Vec::new();
    let formats = [
        (DepthFormat::F32, Compression::None),
        (DepthFormat::U16Mm, Compression::None),
        (DepthFormat::U16Mm, Compression::Lz4),
    ];
    for engine in [false, true] {
        for (f, c) in formats {
            eprintln!(
                "bench --transport: {} {f:?} {c:?} for {seconds} s",
                if engine { "engine" } else { "transport only" }
            );
            cases.push(case(&s, f, c, engine, seconds)?);
        }
    }
    if json {
        let doc = serde_json::json!({
            "schema": "reflex.bench_transport",
            "version": 1,
            "cameras": CAMERAS,
            "camera_hz": CAMERA_HZ,
            "joint_hz": JOINT_HZ,
            "cases": cases,
        });
        println!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
        return Ok(());
    }
    let ms = |v: &serde_json::Value, k: &str| {
        v[k].as_f64().map_or("-".to_string(), |x| format!("{x:.2}"))
    };
    println!(
        "{CAMERAS} cameras {}x{} at {CAMERA_HZ} Hz + joints at {JOINT_HZ} Hz, localhost TCP, one process (a Zenoh session per publisher)",
        s.meta.width, s.meta.height
    );
    println!(
        "| receiver | pixels | compression | bytes/frame | sent | lost | arrival median / p99 ms | processed median / p99 ms | command median / p99 ms | CPU cores |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for c in &cases {
        println!(
            "| {} | {} | {} | {} | {} | {} | {} / {} | {} / {} | {} / {} | {:.2} |",
            if c.engine { "engine" } else { "decode only" },
            c.format,
            c.compression,
            c.bytes_per_frame,
            c.frames_sent,
            c.frames_lost,
            ms(&c.to_arrival_ms, "median"),
            ms(&c.to_arrival_ms, "p99"),
            ms(&c.to_processed_ms, "median"),
            ms(&c.to_processed_ms, "p99"),
            ms(&c.to_command_ms, "median"),
            ms(&c.to_command_ms, "p99"),
            c.cpu_cores
        );
    }
    Ok(())
}
