//! An 8-bit RGB raster image with PNG output (and input, for tests and tools).

use std::io::{BufReader, BufWriter};
use std::path::Path;

use super::PreviewError;

/// Largest width or height [`Image::new`] accepts (and the renderers produce).
pub const MAX_IMAGE_SIDE: u32 = 16_384;

/// An 8-bit sRGB image, rows top to bottom, 3 bytes per pixel (`rgb.len() = 3·w·h`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

impl Image {
    /// An image of `width × height` filled with `colour`. Fails when a side is zero or
    /// above [`MAX_IMAGE_SIDE`].
    pub fn new(width: u32, height: u32, colour: [u8; 3]) -> Result<Self, PreviewError> {
        check_side("image width", width)?;
        check_side("image height", height)?;
        let n = width as usize * height as usize;
        let mut rgb = Vec::with_capacity(n * 3);
        for _ in 0..n {
            rgb.extend_from_slice(&colour);
        }
        Ok(Image { width, height, rgb })
    }

    /// The pixel at `(x, y)` (x to the right, y down), or `None` outside the image.
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        self.rgb.get(i..i + 3).map(|p| [p[0], p[1], p[2]])
    }

    /// Sets the pixel at `(x, y)`; coordinates outside the image are ignored.
    pub fn set_pixel(&mut self, x: u32, y: u32, colour: [u8; 3]) {
        if x >= self.width || y >= self.height {
            return;
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        if let Some(p) = self.rgb.get_mut(i..i + 3) {
            p.copy_from_slice(&colour);
        }
    }

    /// Copies `src` into this image with its top-left corner at `(x, y)`, clipped to
    /// this image.
    pub fn blit(&mut self, src: &Image, x: u32, y: u32) {
        let w = src.width.min(self.width.saturating_sub(x)) as usize;
        if w == 0 {
            return;
        }
        for row in 0..src.height.min(self.height.saturating_sub(y)) {
            let s = row as usize * src.width as usize * 3;
            let d = ((y + row) as usize * self.width as usize + x as usize) * 3;
            self.rgb[d..d + w * 3].copy_from_slice(&src.rgb[s..s + w * 3]);
        }
    }

    /// Checks that `rgb` holds exactly `3 · width · height` bytes and the sides are valid.
    pub fn validate(&self) -> Result<(), PreviewError> {
        check_side("image width", self.width)?;
        check_side("image height", self.height)?;
        let expected = self.width as usize * self.height as usize * 3;
        if self.rgb.len() != expected {
            return Err(PreviewError::BadImage(format!(
                "{}x{} RGB image needs {expected} bytes but has {}",
                self.width,
                self.height,
                self.rgb.len()
            )));
        }
        Ok(())
    }

    /// Encodes the image as an 8-bit RGB PNG.
    pub fn encode_png(&self) -> Result<Vec<u8>, PreviewError> {
        let mut out = Vec::new();
        self.write_png_to(&mut out)?;
        Ok(out)
    }

    /// Writes the image as an 8-bit RGB PNG file. Errors name the file.
    pub fn write_png(&self, path: impl AsRef<Path>) -> Result<(), PreviewError> {
        let path = path.as_ref();
        let io = |source| PreviewError::Io {
            path: path.display().to_string(),
            source,
        };
        let file = std::fs::File::create(path).map_err(io)?;
        let mut w = BufWriter::new(file);
        self.write_png_to(&mut w).map_err(|e| match e {
            PreviewError::Png(m) => PreviewError::Png(format!("{}: {m}", path.display())),
            e => e,
        })?;
        std::io::Write::flush(&mut w).map_err(io)
    }

    fn write_png_to<W: std::io::Write>(&self, w: W) -> Result<(), PreviewError> {
        self.validate()?;
        let mut enc = png::Encoder::new(w, self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let png_err = |e: png::EncodingError| PreviewError::Png(e.to_string());
        let mut writer = enc.write_header().map_err(png_err)?;
        writer.write_image_data(&self.rgb).map_err(png_err)?;
        writer.finish().map_err(png_err)
    }

    /// Reads a PNG file (any colour type and depth; alpha is dropped, grey expanded).
    pub fn read_png(path: impl AsRef<Path>) -> Result<Self, PreviewError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|source| PreviewError::Io {
            path: name.clone(),
            source,
        })?;
        Self::decode_png(BufReader::new(file)).map_err(|e| match e {
            PreviewError::Png(m) => PreviewError::Png(format!("{name}: {m}")),
            e => e,
        })
    }

    /// Decodes a PNG from memory (see [`Image::read_png`]).
    pub fn decode_png_bytes(bytes: &[u8]) -> Result<Self, PreviewError> {
        Self::decode_png(std::io::Cursor::new(bytes))
    }

    fn decode_png<R: std::io::BufRead + std::io::Seek>(r: R) -> Result<Self, PreviewError> {
        let png_err = |e: png::DecodingError| PreviewError::Png(e.to_string());
        let mut dec = png::Decoder::new(r);
        dec.set_transformations(png::Transformations::normalize_to_color8());
        let mut reader = dec.read_info().map_err(png_err)?;
        let (w, h) = (reader.info().width, reader.info().height);
        check_side("PNG width", w)?;
        check_side("PNG height", h)?;
        let size = reader
            .output_buffer_size()
            .ok_or_else(|| PreviewError::Png(format!("{w}x{h} PNG is too large")))?;
        let mut buf = vec![0u8; size];
        let info = reader.next_frame(&mut buf).map_err(png_err)?;
        let channels = match info.color_type {
            png::ColorType::Grayscale => 1,
            png::ColorType::GrayscaleAlpha => 2,
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            png::ColorType::Indexed => {
                return Err(PreviewError::Png("indexed PNG was not expanded".into()));
            }
        };
        let (w, h) = (info.width, info.height);
        let mut rgb = Vec::with_capacity(w as usize * h as usize * 3);
        for row in 0..h as usize {
            let line = &buf[row * info.line_size..row * info.line_size + w as usize * channels];
            for px in line.chunks_exact(channels) {
                match channels {
                    1 | 2 => rgb.extend_from_slice(&[px[0], px[0], px[0]]),
                    _ => rgb.extend_from_slice(&px[..3]),
                }
            }
        }
        Ok(Image {
            width: w,
            height: h,
            rgb,
        })
    }
}

fn check_side(what: &str, v: u32) -> Result<(), PreviewError> {
    if v == 0 || v > MAX_IMAGE_SIDE {
        return Err(PreviewError::BadImage(format!(
            "{what} {v} is not between 1 and {MAX_IMAGE_SIDE}"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trip_keeps_dims_and_pixels() {
        let mut img = Image::new(37, 21, [10, 20, 30]).unwrap();
        img.set_pixel(0, 0, [255, 0, 0]);
        img.set_pixel(36, 20, [0, 255, 7]);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.png");
        img.write_png(&p).unwrap();
        // Read back with the png crate's decoder directly.
        let dec = png::Decoder::new(BufReader::new(std::fs::File::open(&p).unwrap()));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (37, 21));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(&buf[..3], &[255, 0, 0]);
        // And with our reader.
        let back = Image::read_png(&p).unwrap();
        assert_eq!(back, img);
        assert_eq!(back.pixel(36, 20), Some([0, 255, 7]));
        assert_eq!(back.pixel(37, 0), None);
    }

    #[test]
    fn bad_images_are_errors() {
        assert!(Image::new(0, 4, [0; 3]).is_err());
        assert!(Image::new(4, MAX_IMAGE_SIDE + 1, [0; 3]).is_err());
        let bad = Image {
            width: 2,
            height: 2,
            rgb: vec![0; 11],
        };
        let e = bad.encode_png().unwrap_err();
        assert!(e.to_string().contains("12 bytes"), "{e}");
        let e = Image::decode_png_bytes(b"not a png").unwrap_err();
        assert!(matches!(e, PreviewError::Png(_)), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let e = Image::new(2, 2, [0; 3])
            .unwrap()
            .write_png(dir.path().join("no/such/dir.png"));
        assert!(e.unwrap_err().to_string().contains("dir.png"));
    }

    #[test]
    fn blit_clips() {
        let mut dst = Image::new(4, 3, [0; 3]).unwrap();
        let src = Image::new(3, 3, [9; 3]).unwrap();
        dst.blit(&src, 2, 1);
        assert_eq!(dst.pixel(1, 1), Some([0; 3]));
        assert_eq!(dst.pixel(2, 1), Some([9; 3]));
        assert_eq!(dst.pixel(3, 2), Some([9; 3]));
        assert_eq!(dst.pixel(3, 0), Some([0; 3]));
        dst.blit(&src, 10, 10);
    }
}
