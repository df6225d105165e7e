//! The one font of every chart and image: DejaVu Sans, bundled (assets/fonts, Bitstream Vera
//! licence beside it) so that text renders the same on every machine, with no system fonts.

use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The family name charts use.
pub const FAMILY: &str = "sans-serif";

/// Registers the font with plotters (once per process).
pub fn register() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for style in [
            plotters::style::FontStyle::Normal,
            plotters::style::FontStyle::Bold,
        ] {
            // The bundled file is a valid TrueType font: a failure here is a build defect.
            plotters::style::register_font(FAMILY, style, FONT)
                .unwrap_or_else(|_| panic!("the bundled DejaVu Sans does not load"));
        }
    });
}

/// A plotters drawing error as the CLI's output error.
pub fn draw_error<E: std::fmt::Debug>(what: &str) -> impl Fn(E) -> crate::error::CliError + '_ {
    move |e| crate::error::CliError::Output(std::io::Error::other(format!("{what}: {e:?}")))
}

/// Encodes an RGB buffer as an 8-bit PNG.
pub fn write_rgb_png(
    rgb: &[u8],
    width: u32,
    height: u32,
    path: &std::path::Path,
) -> Result<(), crate::error::CliError> {
    use crate::error::CliError;
    let file = std::fs::File::create(path).map_err(|e| {
        CliError::Output(std::io::Error::new(
            e.kind(),
            format!("{}: {e}", path.display()),
        ))
    })?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let fail = |e: png::EncodingError| {
        CliError::Output(std::io::Error::other(format!("{}: {e}", path.display())))
    };
    let mut writer = encoder.write_header().map_err(fail)?;
    writer.write_image_data(rgb).map_err(fail)?;
    writer.finish().map_err(fail)?;
    Ok(())
}
