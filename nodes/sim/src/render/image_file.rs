//! The renderer's errors and writing images to PNG files.

use super::*;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("image data has {got} bytes, {width}x{height}x{channels} needs {want}")]
    Size { width: u32, height: u32, channels: u8, got: usize, want: usize },
    #[error("channels must be 1 (gray), 3 (RGB) or 4 (RGBA), got {0}")]
    Channels(u8),
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: {source}")]
    Png { path: String, source: png::EncodingError },
}

/// Writes 8-bit gray (`channels` = 1), RGB (3) or RGBA (4) pixels, row-major without padding.
pub fn write_png(path: &Path, width: u32, height: u32, data: &[u8], channels: u8) -> Result<(), RenderError> {
    let color = match channels {
        1 => png::ColorType::Grayscale,
        3 => png::ColorType::Rgb,
        4 => png::ColorType::Rgba,
        c => return Err(RenderError::Channels(c)),
    };
    let want = width as usize * height as usize * channels as usize;
    if data.len() != want {
        return Err(RenderError::Size { width, height, channels, got: data.len(), want });
    }
    let p = path.display().to_string();
    let file = std::fs::File::create(path).map_err(|source| RenderError::Io { path: p.clone(), source })?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    enc.set_color(color);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::High);
    let mut w = enc.write_header().map_err(|source| RenderError::Png { path: p.clone(), source })?;
    w.write_image_data(data).map_err(|source| RenderError::Png { path: p.clone(), source })?;
    w.finish().map_err(|source| RenderError::Png { path: p, source })
}
