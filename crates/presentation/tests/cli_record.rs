//! `reflex run --record FILE.mcap`: the recording read back with the `mcap` crate's reader.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn record(path: &std::path::Path) {
    let o = Command::new(env!("CARGO_BIN_EXE_reflex"))
        .args([
            "run",
            "scenarios/bin_picking.ron",
            "--duration",
            "3.5",
            "--record",
            path.to_str().unwrap(),
        ])
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_recording_reads_back_with_foxglove_schemas_counts_and_ordered_times() {
    let dir = std::env::temp_dir().join(format!("reflex-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    record(&path);
    let bytes = std::fs::read(&path).unwrap();

    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let topics: BTreeMap<String, (String, String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().expect("every channel has a schema");
            (
                c.topic.clone(),
                (
                    s.name.clone(),
                    s.encoding.clone(),
                    c.message_encoding.clone(),
                ),
            )
        })
        .collect();
    let expect = [
        ("/tf", "foxglove.FrameTransforms"),
        ("/scene/robot", "foxglove.SceneUpdate"),
        ("/scene/obstacles", "foxglove.SceneUpdate"),
        ("/control", "reflex.ControlState"),
        ("/kinect/points/raw", "foxglove.PointCloud"),
        ("/kinect/points/after_robot_filter", "foxglove.PointCloud"),
        ("/kinect/points/after_static_filter", "foxglove.PointCloud"),
        ("/kinect/points/obstacles", "foxglove.PointCloud"),
        ("/kinect/depth", "foxglove.RawImage"),
    ];
    assert_eq!(topics.len(), expect.len(), "{topics:?}");
    for (topic, schema) in expect {
        let (name, encoding, message_encoding) = &topics[topic];
        assert_eq!(
            (name.as_str(), encoding.as_str(), message_encoding.as_str()),
            (schema, "jsonschema", "json"),
            "{topic}"
        );
    }
    // Schemas are JSON Schema documents titled with their name.
    for c in summary.channels.values() {
        let s = c.schema.as_ref().unwrap();
        let doc: serde_json::Value = serde_json::from_slice(&s.data).unwrap();
        assert_eq!(doc["title"], s.name.as_str());
    }

    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut last = 0u64;
    let mut clouds = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert!(m.log_time >= last, "log times go forward");
        last = m.log_time;
        *counts.entry(m.channel.topic.clone()).or_default() += 1;
        let v: serde_json::Value = serde_json::from_slice(&m.data).expect("JSON messages");
        if m.channel.topic.starts_with("/kinect/points/") {
            clouds += 1;
            assert_eq!(v["point_stride"], 16);
            assert_eq!(v["frame_id"], "world");
            let data = v["data"].as_str().unwrap();
            assert_eq!(data.len() % 4, 0, "base64");
            let ts = &v["timestamp"];
            let ns = ts["sec"].as_u64().unwrap() * 1_000_000_000 + ts["nsec"].as_u64().unwrap();
            assert_eq!(ns, m.log_time, "the message's stamp is its log time");
        }
        if m.channel.topic == "/tf" {
            let names: Vec<&str> = v["transforms"]
                .as_array()
                .unwrap()
                .iter()
                .map(|t| t["child_frame_id"].as_str().unwrap())
                .collect();
            assert!(
                names.contains(&"camera_kinect") && names.contains(&"link_1"),
                "{names:?}"
            );
        }
    }
    // 3.5 s of 0.01 s steps: one transform, scene and control message per step.
    for topic in ["/tf", "/scene/robot", "/scene/obstacles", "/control"] {
        assert_eq!(counts[topic], 350, "{topic}");
    }
    // Clouds and depth once a second of simulated time: at 0, 1, 2 and 3 s.
    assert_eq!(counts["/kinect/depth"], 4);
    assert_eq!(clouds, 16);
    let stats = summary.stats.expect("statistics");
    assert_eq!(stats.message_count, counts.values().sum::<u64>());

    // Same scenario and seed: the same file.
    let again = dir.join("again.mcap");
    record(&again);
    assert!(std::fs::read(&again).unwrap() == bytes, "recordings differ");
    std::fs::remove_dir_all(&dir).unwrap();
}
