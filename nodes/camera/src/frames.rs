//! The frames of a folder: `*.png` files in name order, each decoded to packed RGB8.
use std::path::{Path, PathBuf};

/// Why a folder or a frame cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    #[error("{0}: {1}")]
    Io(String, std::io::Error),
    #[error("{0}: no .png files")]
    Empty(String),
    #[error("{0}: not a readable PNG: {1}")]
    Png(String, String),
    #[error("{0}: unsupported PNG layout {1:?} (8/16-bit grey, grey+alpha, RGB or RGBA only)")]
    Layout(String, png::ColorType),
}

/// One decoded frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// Packed RGB, `width * 3` bytes a row.
    pub rgb: Vec<u8>,
}

/// The `.png` files of `folder`, sorted by name.
pub fn list(folder: &Path) -> Result<Vec<PathBuf>, FrameError> {
    let shown = folder.display().to_string();
    let mut files: Vec<PathBuf> = std::fs::read_dir(folder)
        .map_err(|e| FrameError::Io(shown.clone(), e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
        .collect();
    if files.is_empty() {
        return Err(FrameError::Empty(shown));
    }
    files.sort();
    Ok(files)
}

/// Decodes one PNG to packed RGB8 (palettes expanded, 16-bit samples to their high byte, alpha dropped).
pub fn load(path: &Path) -> Result<Frame, FrameError> {
    let shown = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| FrameError::Io(shown.clone(), e))?;
    let mut dec = png::Decoder::new(std::io::BufReader::new(file));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec.read_info().map_err(|e| FrameError::Png(shown.clone(), e.to_string()))?;
    let size = reader.output_buffer_size().ok_or_else(|| FrameError::Png(shown.clone(), "image too large".into()))?;
    let mut buf = vec![0; size];
    let info = reader.next_frame(&mut buf).map_err(|e| FrameError::Png(shown.clone(), e.to_string()))?;
    buf.truncate(info.buffer_size());
    let channels = match info.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => return Err(FrameError::Layout(shown, other)),
    };
    let (w, h) = (info.width as usize, info.height as usize);
    let stride = info.line_size;
    let mut rgb = Vec::with_capacity(w * h * 3);
    for row in buf.chunks_exact(stride).take(h) {
        for px in row[..w * channels].chunks_exact(channels) {
            match channels {
                1 | 2 => rgb.extend_from_slice(&[px[0], px[0], px[0]]),
                _ => rgb.extend_from_slice(&px[..3]),
            }
        }
    }
    Ok(Frame { width: info.width, height: info.height, rgb })
}
