//! Depth frame files: raw little-endian `f32` metres (`.f32`), NumPy arrays (`.npy`, `<f4`
//! metres or `<u2` millimetres), and 16-bit grayscale PNG in millimetres (`.png`).

use std::path::Path;

use crate::error::CliError;

/// Reads a depth frame as metres, checking that it has `width * height` values.
pub fn read_depth_file(path: &Path, width: u32, height: u32) -> Result<Vec<f32>, CliError> {
    let where_ = path.display();
    let bad = |message: String| CliError::Input(format!("depth file {where_}: {message}"));
    let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    let expected = width as usize * height as usize;
    let values = match path.extension().and_then(|e| e.to_str()) {
        Some("f32") => {
            if bytes.len() != expected * 4 {
                return Err(bad(format!(
                    "{} bytes, expected {} ({width} x {height} little-endian f32 values)",
                    bytes.len(),
                    expected * 4
                )));
            }
            bytes
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect()
        }
        Some("npy") => read_npy(&bytes, width, height).map_err(bad)?,
        Some("png") => read_png_mm(&bytes, width, height).map_err(bad)?,
        _ => {
            return Err(bad(
                "unknown format; use .f32 (raw metres), .npy or a 16-bit .png (mm)".into(),
            ));
        }
    };
    Ok(values)
}

fn read_npy(bytes: &[u8], width: u32, height: u32) -> Result<Vec<f32>, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a NumPy .npy file (bad magic)".into());
    }
    let (header_len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(format!("unsupported .npy version {v}")),
    };
    let header = bytes
        .get(start..start + header_len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or("truncated or non-text .npy header")?;
    let field = |name: &str| -> Option<&str> {
        let at = header.find(&format!("'{name}'"))?;
        let rest = header[at + name.len() + 2..]
            .trim_start()
            .strip_prefix(':')?
            .trim_start();
        Some(rest)
    };
    let descr = field("descr")
        .and_then(|r| r.strip_prefix('\''))
        .and_then(|r| r.split('\'').next());
    if field("fortran_order").is_some_and(|r| r.starts_with("True")) {
        return Err("Fortran-ordered arrays are not supported; save with order='C'".into());
    }
    let shape: Vec<usize> = field("shape")
        .and_then(|r| r.strip_prefix('('))
        .and_then(|r| r.split(')').next())
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .ok_or("no shape in the .npy header")?;
    if shape != [height as usize, width as usize] {
        return Err(format!(
            "array shape {shape:?}, expected ({height}, {width}) (rows, columns)"
        ));
    }
    let data = &bytes[start + header_len..];
    let n = width as usize * height as usize;
    match descr {
        Some("<f4") if data.len() == n * 4 => Ok(data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()),
        Some("<u2") if data.len() == n * 2 => Ok(data
            .chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]) as f32 * 0.001)
            .collect()),
        Some(d @ ("<f4" | "<u2")) => Err(format!(
            "{} data bytes do not fit shape {shape:?} of {d}",
            data.len()
        )),
        other => Err(format!(
            "dtype {other:?} is not supported; use float32 metres ('<f4') or uint16 millimetres ('<u2')"
        )),
    }
}

fn read_png_mm(bytes: &[u8], width: u32, height: u32) -> Result<Vec<f32>, String> {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder
        .read_info()
        .map_err(|e| format!("invalid PNG: {e}"))?;
    let info = reader.info();
    if info.bit_depth != png::BitDepth::Sixteen || info.color_type != png::ColorType::Grayscale {
        return Err(format!(
            "a depth PNG must be 16-bit grayscale in millimetres, this one is {:?} {:?}",
            info.bit_depth, info.color_type
        ));
    }
    if (info.width, info.height) != (width, height) {
        return Err(format!(
            "{} x {} pixels, expected {width} x {height}",
            info.width, info.height
        ));
    }
    let mut buf = vec![0u8; reader.output_buffer_size().ok_or("PNG too large")?];
    let frame = reader
        .next_frame(&mut buf)
        .map_err(|e| format!("invalid PNG data: {e}"))?;
    let data = &buf[..frame.buffer_size()];
    // PNG stores 16-bit samples big-endian.
    Ok(data
        .chunks_exact(2)
        .map(|c| u16::from_be_bytes([c[0], c[1]]) as f32 * 0.001)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commands::depth_image::{write_f32, write_mm_png};
    use reflex_core::sensing::virtual_camera::DepthFrame;

    fn frame(depth: &[f32], width: u32, height: u32) -> DepthFrame {
        DepthFrame {
            width,
            height,
            depth: depth.to_vec(),
            labels: vec![0; depth.len()],
        }
    }

    fn temp(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("reflex-depth-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    fn npy(descr: &str, shape: &str, data: &[u8]) -> Vec<u8> {
        let mut header =
            format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(data);
        out
    }

    #[test]
    fn all_three_formats_round_trip() {
        let depth = [0.0f32, 1.5, 2.25, 4.0, 0.5, 3.0];
        let raw = temp("d.f32");
        write_f32(&frame(&depth, 3, 2), &raw).unwrap();
        assert_eq!(read_depth_file(&raw, 3, 2).unwrap(), depth);

        let png_path = temp("d.png");
        write_mm_png(&frame(&depth, 3, 2), &png_path).unwrap();
        let back = read_depth_file(&png_path, 3, 2).unwrap();
        for (a, b) in back.iter().zip(&depth) {
            assert!((a - b).abs() < 1e-6);
        }

        let bytes: Vec<u8> = depth.iter().flat_map(|d| d.to_le_bytes()).collect();
        let npy_path = temp("d.npy");
        std::fs::write(&npy_path, npy("<f4", "(2, 3)", &bytes)).unwrap();
        assert_eq!(read_depth_file(&npy_path, 3, 2).unwrap(), depth);
        let mm: Vec<u8> = [0u16, 1500, 2250, 4000, 500, 3000]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        std::fs::write(&npy_path, npy("<u2", "(2, 3)", &mm)).unwrap();
        let back = read_depth_file(&npy_path, 3, 2).unwrap();
        assert!((back[1] - 1.5).abs() < 1e-6);
    }

    #[test]
    fn wrong_sizes_and_types_are_explained() {
        let raw = temp("short.f32");
        write_f32(&frame(&[1.0; 5], 5, 1), &raw).unwrap();
        let e = read_depth_file(&raw, 3, 2).unwrap_err().to_string();
        assert!(e.contains("20 bytes, expected 24"), "{e}");
        let npy_path = temp("bad.npy");
        std::fs::write(&npy_path, npy("<f8", "(2, 3)", &[0u8; 48])).unwrap();
        let e = read_depth_file(&npy_path, 3, 2).unwrap_err().to_string();
        assert!(e.contains("dtype"), "{e}");
        std::fs::write(&npy_path, npy("<f4", "(3, 2)", &[0u8; 24])).unwrap();
        let e = read_depth_file(&npy_path, 3, 2).unwrap_err().to_string();
        assert!(e.contains("expected (2, 3)"), "{e}");
        let e = read_depth_file(&temp("x.exr"), 3, 2)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("cannot read") || e.contains("unknown format"),
            "{e}"
        );
    }
}
