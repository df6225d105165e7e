//! The encodings: round trips, and malformed payloads refused with errors that say what is
//! wrong (never a panic).

use proptest::prelude::*;
use reflex_transport::TransportError;
use reflex_transport::wire::{self, *};

fn header(kind: Kind, seq: u64, stamp: f64) -> Header {
    Header {
        kind,
        seq,
        stamp,
        sent_ns: 123,
    }
}

fn meta(w: u32, h: u32, format: DepthFormat, compression: Compression) -> DepthMeta {
    DepthMeta {
        camera: "overhead".into(),
        width: w,
        height: h,
        intrinsics: [365.0, 365.5, 255.5, 211.5],
        format,
        compression,
        step: 7,
    }
}

fn roundtrip_depth(m: &DepthMeta, depth: &[f32]) -> (Header, DepthMeta, Vec<f32>) {
    let (mut out, mut scratch) = (Vec::new(), Vec::new());
    wire::encode_depth(
        &mut out,
        &mut scratch,
        &header(Kind::Depth, 3, 1.25),
        m,
        depth,
    )
    .unwrap();
    let (h, body) = wire::read_header(&out).unwrap();
    let mut back = Vec::new();
    let got = wire::decode_depth(body, h.kind, &mut back, &mut scratch).unwrap();
    (h, got, back)
}

#[test]
fn a_depth_frame_round_trips_exactly_in_f32_with_and_without_lz4() {
    let depth: Vec<f32> = (0..12)
        .map(|i| i as f32 * 0.37 + 0.001)
        .chain([f32::NAN, 0.0, -1.0])
        .collect();
    for c in [Compression::None, Compression::Lz4] {
        let m = meta(5, 3, DepthFormat::F32, c);
        let (h, got, back) = roundtrip_depth(&m, &depth);
        assert_eq!(
            (h.kind, h.seq, h.stamp, h.sent_ns),
            (Kind::Depth, 3, 1.25, 123)
        );
        assert_eq!(got, m);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&depth), "{c:?}");
    }
}

#[test]
fn millimetres_keep_depth_to_half_a_millimetre_and_invalid_pixels_become_zero() {
    let depth = [1.2344_f32, 0.0005, f32::NAN, -2.0, 70.0, f32::INFINITY];
    let (_, _, back) = roundtrip_depth(&meta(3, 2, DepthFormat::U16Mm, Compression::None), &depth);
    assert!((back[0] - 1.234).abs() < 1e-6, "{}", back[0]);
    assert!((back[1] - 0.001).abs() < 1e-6, "{}", back[1]);
    assert_eq!(&back[2..], &[0.0; 4], "invalid and out-of-range pixels");
}

#[test]
fn lz4_shrinks_a_smooth_frame() {
    let depth: Vec<f32> = (0..512 * 424)
        .map(|i| 2.0 + ((i / 512) / 50) as f32 * 0.01)
        .collect();
    let (mut plain, mut packed, mut s) = (Vec::new(), Vec::new(), Vec::new());
    let h = header(Kind::Depth, 0, 0.0);
    wire::encode_depth(
        &mut plain,
        &mut s,
        &h,
        &meta(512, 424, DepthFormat::U16Mm, Compression::None),
        &depth,
    )
    .unwrap();
    wire::encode_depth(
        &mut packed,
        &mut s,
        &h,
        &meta(512, 424, DepthFormat::U16Mm, Compression::Lz4),
        &depth,
    )
    .unwrap();
    assert!(
        packed.len() * 4 < plain.len(),
        "{} vs {}",
        packed.len(),
        plain.len()
    );
}

#[test]
fn joints_ticks_commands_and_texts_round_trip() {
    let mut out = Vec::new();
    let q = [0.1, -2.5, 3.0, 0.0, 1e-9, -0.0];
    wire::encode_joints(&mut out, &header(Kind::Joints, 9, 0.5), &q).unwrap();
    let (h, body) = wire::read_header(&out).unwrap();
    let mut back = Vec::new();
    wire::decode_joints(body, &mut back).unwrap();
    assert_eq!((h.kind, h.seq, back.as_slice()), (Kind::Joints, 9, &q[..]));

    wire::encode_tick(&mut out, &header(Kind::Tick, 1, 0.51), 51, 2);
    let (_, body) = wire::read_header(&out).unwrap();
    assert_eq!(wire::decode_tick(body).unwrap(), (51, 2));

    let c = CommandMsg {
        step: 51,
        events: 2,
        state: "slowing".into(),
        reason: "slow_down".into(),
        speed_scale: 0.4,
        target_scale: 0.25,
        stop: false,
        new_path: true,
        on_detour: false,
        task_done: true,
        min_distance: Some(0.8),
        s_p: None,
        setpoint: q.to_vec(),
    };
    wire::encode_command(&mut out, &header(Kind::Command, 4, 0.51), &c).unwrap();
    let (_, body) = wire::read_header(&out).unwrap();
    assert_eq!(wire::decode_command(body).unwrap(), c);

    wire::encode_text(
        &mut out,
        &header(Kind::Event, 5, 0.51),
        51,
        "{\"event\":\"x\"}",
    );
    let (h, body) = wire::read_header(&out).unwrap();
    assert_eq!(
        wire::decode_text(body, h.kind).unwrap(),
        (51, "{\"event\":\"x\"}")
    );
}

fn err_text(e: TransportError) -> String {
    e.to_string()
}

#[test]
fn bad_headers_say_what_is_wrong() {
    let mut out = Vec::new();
    wire::encode_tick(&mut out, &header(Kind::Tick, 1, 0.5), 1, 0);
    assert!(
        err_text(wire::read_header(&out[..10]).unwrap_err())
            .contains("shorter than the 32-byte header")
    );
    let mut m = out.clone();
    m[0] = b'X';
    assert!(err_text(wire::read_header(&m).unwrap_err()).contains("not a Reflex message"));
    let mut v = out.clone();
    v[4] = 9;
    assert!(err_text(wire::read_header(&v).unwrap_err()).contains("version 9"));
    let mut k = out.clone();
    k[6] = 42;
    assert!(err_text(wire::read_header(&k).unwrap_err()).contains("kind 42 is unknown"));
    let mut s = out.clone();
    s[16..24].copy_from_slice(&f64::NAN.to_le_bytes());
    assert!(err_text(wire::read_header(&s).unwrap_err()).contains("not finite"));
}

#[test]
fn bad_depth_bodies_say_what_is_wrong() {
    let (mut out, mut s, mut d) = (Vec::new(), Vec::new(), Vec::new());
    let m = meta(4, 2, DepthFormat::F32, Compression::None);
    wire::encode_depth(
        &mut out,
        &mut s,
        &header(Kind::Depth, 0, 0.0),
        &m,
        &[1.0; 8],
    )
    .unwrap();
    let body = &out[HEADER_LEN..];
    let e = err_text(
        wire::decode_depth(&body[..body.len() - 3], Kind::Depth, &mut d, &mut s).unwrap_err(),
    );
    assert!(e.contains("the pixels needs 32 more"), "{e}");
    let mut extra = body.to_vec();
    extra.push(0);
    let e = err_text(wire::decode_depth(&extra, Kind::Depth, &mut d, &mut s).unwrap_err());
    assert!(e.contains("1 bytes left over"), "{e}");
    // The format byte sits after the name (2 + 8), the size (8) and the intrinsics (32).
    let mut f = body.to_vec();
    f[2 + 8 + 8 + 32] = 9;
    let e = err_text(wire::decode_depth(&f, Kind::Depth, &mut d, &mut s).unwrap_err());
    assert!(e.contains("depth format 9 is unknown"), "{e}");
    let mut big = body.to_vec();
    big[10..14].copy_from_slice(&100_000u32.to_le_bytes());
    big[14..18].copy_from_slice(&100_000u32.to_le_bytes());
    let e = err_text(wire::decode_depth(&big, Kind::Depth, &mut d, &mut s).unwrap_err());
    assert!(e.contains("outside 1 to"), "{e}");
}

#[test]
fn a_task_round_trips_as_its_json_and_bad_ones_say_what_is_wrong() {
    let task: reflex_app::config::TaskSpec = reflex_app::config::parse_ron(
        "(waypoints: [(name: \"home\", joints_deg: [0, 4.8, 20.4, 0, 64.9, 0.1], duration: 2.5)], velocity_scale: 0.25, acceleration: 3.0, dwell: 0.2, repeat: false)",
        "<test>",
    )
    .unwrap();
    let mut out = Vec::new();
    wire::encode_task(&mut out, &header(Kind::Task, 3, 1.5), &task).unwrap();
    let (h, body) = read_header(&out).unwrap();
    assert_eq!(h, header(Kind::Task, 3, 1.5));
    let back = wire::parse_task(wire::task_text(body).unwrap()).unwrap();
    assert_eq!(back, task);
    // Not UTF-8, not JSON, an unknown field: each refused, saying what.
    assert!(err_text(wire::task_text(&[0xff, 0xfe]).unwrap_err()).contains("not UTF-8"));
    let e = err_text(wire::parse_task("{\"waypoints\": [").unwrap_err());
    assert!(e.contains("task message") && e.contains("waypoints"), "{e}");
    let e = err_text(
        wire::parse_task("{\"waypoints\": [], \"acceleration\": 1.0, \"speed\": 2}").unwrap_err(),
    );
    assert!(e.contains("speed"), "{e}");
}

#[test]
fn a_corrupt_lz4_block_is_refused() {
    let (mut out, mut s, mut d) = (Vec::new(), Vec::new(), Vec::new());
    let m = meta(64, 8, DepthFormat::U16Mm, Compression::Lz4);
    wire::encode_depth(
        &mut out,
        &mut s,
        &header(Kind::Depth, 0, 0.0),
        &m,
        &[1.5; 512],
    )
    .unwrap();
    let n = out.len();
    out.truncate(n - 2);
    let e =
        err_text(wire::decode_depth(&out[HEADER_LEN..], Kind::Depth, &mut d, &mut s).unwrap_err());
    assert!(e.contains("LZ4"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Any bytes: every decoder answers Ok or Err, never panics; an Ok depth has its size.
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
        let (mut d, mut s, mut q) = (Vec::new(), Vec::new(), Vec::new());
        let _ = wire::read_header(&bytes);
        if let Ok(m) = wire::decode_depth(&bytes, Kind::Depth, &mut d, &mut s) {
            prop_assert_eq!(d.len(), (m.width * m.height) as usize);
        }
        let _ = wire::decode_joints(&bytes, &mut q);
        let _ = wire::decode_tick(&bytes);
        let _ = wire::decode_command(&bytes);
        let _ = wire::decode_text(&bytes, Kind::Event);
    }

    /// A valid message with one byte changed or cut short: decoding never panics, and a cut
    /// message is always refused.
    #[test]
    fn damaged_messages_never_panic(
        cut in 0usize..200, at in 0usize..200, byte in any::<u8>(),
        q in proptest::collection::vec(-10.0f64..10.0, 1..8),
    ) {
        let mut out = Vec::new();
        let c = CommandMsg {
            step: 1, events: 0, state: "running".into(), reason: "start".into(),
            speed_scale: 1.0, target_scale: 1.0, stop: false, new_path: false,
            on_detour: false, task_done: false, min_distance: None, s_p: Some(0.5),
            setpoint: q.clone(),
        };
        wire::encode_command(&mut out, &header(Kind::Command, 0, 0.0), &c).unwrap();
        let full = out.len();
        let cut = cut % full;
        prop_assert!(wire::read_header(&out[..cut]).and_then(|(_, b)| wire::decode_command(b)).is_err());
        let mut m = out.clone();
        let at = at % full;
        m[at] = byte;
        let _ = wire::read_header(&m).and_then(|(_, b)| wire::decode_command(b));
        let (mut o2, mut s, mut d) = (Vec::new(), Vec::new(), Vec::new());
        let depth: Vec<f32> = q.iter().map(|v| *v as f32).collect();
        let m2 = DepthMeta { width: depth.len() as u32, height: 1, ..meta(1, 1, DepthFormat::F32, Compression::Lz4) };
        wire::encode_depth(&mut o2, &mut s, &header(Kind::Depth, 0, 0.0), &m2, &depth).unwrap();
        let at2 = at % o2.len();
        o2[at2] = byte;
        let _ = wire::read_header(&o2).and_then(|(h, b)| wire::decode_depth(b, h.kind, &mut d, &mut s));
    }
}

/// The rounding `metres_to_mm` replaces: `round` (halves away from zero), 0 for what has no
/// millimetre value.
fn mm_by_round(v: f32) -> u16 {
    if v.is_finite() && v > 0.0 {
        let mm = (v * 1000.0).round();
        if mm <= u16::MAX as f32 { mm as u16 } else { 0 }
    } else {
        0
    }
}

#[test]
fn millimetres_round_exactly_as_round_does_over_every_range() {
    // Every f32 from 0 to 70 m at a stride of 61 bit patterns (about 18 million values, every
    // binade), the exact halves of each millimetre, and the edges.
    let end = 70.0f32.to_bits();
    let mut checked = 0u64;
    for bits in (0..=end).step_by(61) {
        let v = f32::from_bits(bits);
        assert_eq!(wire::metres_to_mm(v), mm_by_round(v), "{v:e} ({bits:#x})");
        checked += 1;
    }
    for k in 0..=u16::MAX as u32 {
        for v in [
            (k as f32 + 0.5) / 1000.0,
            k as f32 / 1000.0,
            f32::from_bits(((k as f32 + 0.5) / 1000.0).to_bits() - 1),
        ] {
            assert_eq!(wire::metres_to_mm(v), mm_by_round(v), "{v:e}");
        }
    }
    for v in [
        0.0,
        -0.0,
        -1.0,
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::MIN_POSITIVE,
        65.5349,
        65.535,
        65.5351,
        f32::MAX,
    ] {
        assert_eq!(wire::metres_to_mm(v), mm_by_round(v), "{v:e}");
    }
    assert!(checked > 10_000_000);
}
