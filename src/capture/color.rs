//! Colour images as they arrive (the wire's and the capture folders' PNG or JPEG files)
//! decoded into [`ColorImage`]s of a known size: [`decode_color_image`]. PNG through
//! the `png` crate (any colour type and bit depth, turned into 8-bit RGB: grey
//! replicated, alpha dropped, palettes expanded, 16-bit samples to their high byte);
//! JPEG through `zune-jpeg` (baseline and progressive, greyscale, YCbCr and CMYK, out
//! as RGB). The format is found from the first bytes, and the decoders' memory is
//! capped by the expected size.

use crate::scan::ColorImage;

/// Why a colour image was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ColorImageError {
    /// Neither a PNG nor a JPEG, or a broken one.
    #[error("{0}")]
    Malformed(String),
    /// A good image of the wrong size.
    #[error("{0}")]
    Invalid(String),
}

/// Decodes a PNG or JPEG of `w`×`h` pixels into 8-bit RGB.
pub fn decode_color_image(bytes: &[u8], w: usize, h: usize) -> Result<ColorImage, ColorImageError> {
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        decode_png(bytes, w, h)
    } else if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        decode_jpeg(bytes, w, h)
    } else {
        Err(ColorImageError::Malformed(
            "neither a PNG nor a JPEG (the first bytes are no PNG signature and no JPEG SOI \
             marker)"
                .into(),
        ))
    }
}

fn wrong_size(pw: usize, ph: usize, w: usize, h: usize) -> ColorImageError {
    ColorImageError::Invalid(format!(
        "the image is {pw}×{ph} but the intrinsics describe {w}×{h}"
    ))
}

fn decode_png(bytes: &[u8], w: usize, h: usize) -> Result<ColorImage, ColorImageError> {
    let limits = png::Limits {
        bytes: 8 * w * h + (1 << 20),
    };
    let mut decoder = png::Decoder::new_with_limits(std::io::Cursor::new(bytes), limits);
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let bad = |e: png::DecodingError| ColorImageError::Malformed(format!("not a valid PNG: {e}"));
    let mut reader = decoder.read_info().map_err(bad)?;
    let (pw, ph) = {
        let info = reader.info();
        (info.width as usize, info.height as usize)
    };
    if (pw, ph) != (w, h) {
        return Err(wrong_size(pw, ph, w, h));
    }
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| ColorImageError::Invalid("the image is too large to decode".into()))?;
    let mut buf = vec![0u8; size];
    let out = reader.next_frame(&mut buf).map_err(bad)?;
    let channels = match out.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => {
            return Err(ColorImageError::Malformed(
                "a palette PNG the decoder did not expand".into(),
            ));
        }
    };
    let mut rgb = Vec::with_capacity(3 * w * h);
    for row in buf.chunks_exact(out.line_size).take(h) {
        for px in row[..channels * w].chunks_exact(channels) {
            match channels {
                1 | 2 => rgb.extend_from_slice(&[px[0]; 3]),
                _ => rgb.extend_from_slice(&px[..3]),
            }
        }
    }
    if rgb.len() != 3 * w * h {
        return Err(ColorImageError::Malformed(
            "the PNG holds fewer rows than its header says".into(),
        ));
    }
    Ok(ColorImage {
        width: w,
        height: h,
        rgb,
    })
}

fn decode_jpeg(bytes: &[u8], w: usize, h: usize) -> Result<ColorImage, ColorImageError> {
    use zune_jpeg::JpegDecoder;
    use zune_jpeg::zune_core::bytestream::ZCursor;
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    use zune_jpeg::zune_core::options::DecoderOptions;
    let options = DecoderOptions::default()
        .jpeg_set_out_colorspace(ColorSpace::RGB)
        .set_max_width(w.max(1))
        .set_max_height(h.max(1));
    let mut decoder = JpegDecoder::new_with_options(ZCursor::new(bytes), options);
    let bad = |e: zune_jpeg::errors::DecodeErrors| {
        ColorImageError::Malformed(format!("not a valid JPEG: {e}"))
    };
    match decoder.decode_headers() {
        Ok(()) => {}
        // The size limits speak first for a larger image: say what the size is.
        Err(e) => {
            let text = format!("{e:?}");
            if text.contains("greater than width limit")
                || text.contains("greater than height limit")
            {
                return Err(ColorImageError::Invalid(format!(
                    "the image is larger than the {w}×{h} the intrinsics describe ({e})"
                )));
            }
            return Err(bad(e));
        }
    }
    let (pw, ph) = decoder
        .dimensions()
        .ok_or_else(|| ColorImageError::Malformed("not a valid JPEG: no frame header".into()))?;
    if (pw, ph) != (w, h) {
        return Err(wrong_size(pw, ph, w, h));
    }
    let rgb = decoder.decode().map_err(bad)?;
    if rgb.len() != 3 * w * h {
        return Err(ColorImageError::Malformed(format!(
            "the JPEG decoded to {} bytes, not {w}×{h} RGB pixels",
            rgb.len()
        )));
    }
    Ok(ColorImage {
        width: w,
        height: h,
        rgb,
    })
}

/// Encodes an image as an 8-bit RGB PNG (the capture folders' writer and tests).
pub fn encode_color_png(image: &ColorImage) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, image.width as u32, image.height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().expect("a PNG header into memory");
        wr.write_image_data(&image.rgb)
            .expect("PNG data into memory");
    }
    out
}

/// Gives every frame a colour image registered to its depth: each pixel with a reading
/// takes `color_of` the world point it saw (OpenCV poses of `spec`), the others black.
/// For tests of the colour path with a known answer.
#[cfg(test)]
pub(crate) fn synthetic_colors(
    spec: &super::CaptureSpec,
    frames: &mut [super::CaptureFrame],
    color_of: impl Fn([f32; 3]) -> [u8; 3],
) {
    let intr = spec.intrinsics;
    for f in frames {
        let metres: Vec<f32> = match &f.depth {
            super::Depth::Raw(v) => v.iter().map(|&d| d as f32 / spec.depth_scale).collect(),
            super::Depth::Metres(m) => m.clone(),
        };
        let mut rgb = vec![0u8; 3 * intr.pixel_count()];
        for (i, &z) in metres.iter().enumerate() {
            if z.is_finite() && z > 0.0 {
                let (u, v) = ((i % intr.width) as f32, (i / intr.width) as f32);
                let p = f.pose.transform_point(intr.unproject(u, v, z));
                rgb[3 * i..3 * i + 3].copy_from_slice(&color_of(p));
            }
        }
        f.color = Some(ColorImage {
            width: intr.width,
            height: intr.height,
            rgb,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: usize, h: usize) -> ColorImage {
        let rgb = (0..w * h)
            .flat_map(|i| [(i % 256) as u8, (i / w * 7 % 256) as u8, 33])
            .collect();
        ColorImage {
            width: w,
            height: h,
            rgb,
        }
    }

    #[test]
    fn png_round_trips_and_grey_and_alpha_become_rgb() {
        let im = image(7, 5);
        assert_eq!(
            decode_color_image(&encode_color_png(&im), 7, 5).unwrap(),
            im
        );
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, 2, 1);
            enc.set_color(png::ColorType::GrayscaleAlpha);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().unwrap();
            wr.write_image_data(&[10, 255, 200, 0]).unwrap();
        }
        let got = decode_color_image(&out, 2, 1).unwrap();
        assert_eq!(got.rgb, vec![10, 10, 10, 200, 200, 200]);
    }

    #[test]
    fn jpeg_decodes_and_bad_images_are_named() {
        // 16×8 JPEGs (Pillow, quality 95, no chroma subsampling), baseline and
        // progressive: the left half (200, 60, 20), the right half (30, 90, 220).
        for bytes in [
            &include_bytes!("../../tests/data/two_colours_16x8.jpg")[..],
            &include_bytes!("../../tests/data/two_colours_16x8_progressive.jpg")[..],
        ] {
            let im = decode_color_image(bytes, 16, 8).unwrap();
            assert_eq!((im.width, im.height, im.rgb.len()), (16, 8, 16 * 8 * 3));
            for (x, want) in [(1, [200, 60, 20]), (14, [30, 90, 220])] {
                let o = 3 * (4 * 16 + x);
                for c in 0..3 {
                    let got = i32::from(im.rgb[o + c]);
                    assert!((got - want[c]).abs() <= 4, "x {x}: {:?}", &im.rgb[o..o + 3]);
                }
            }
            match decode_color_image(bytes, 8, 8).unwrap_err() {
                ColorImageError::Invalid(m) => assert!(m.contains("8×8"), "{m}"),
                e => panic!("{e:?}"),
            }
            match decode_color_image(bytes, 32, 8).unwrap_err() {
                ColorImageError::Invalid(m) => assert!(m.contains("16×8"), "{m}"),
                e => panic!("{e:?}"),
            }
            match decode_color_image(&bytes[..bytes.len() / 3], 16, 8).unwrap_err() {
                ColorImageError::Malformed(m) => assert!(m.contains("JPEG"), "{m}"),
                e => panic!("{e:?}"),
            }
        }
        let png = encode_color_png(&image(7, 5));
        match decode_color_image(&png, 8, 5).unwrap_err() {
            ColorImageError::Invalid(m) => assert!(m.contains("7×5"), "{m}"),
            e => panic!("{e:?}"),
        }
        match decode_color_image(b"GIF89a....", 8, 5).unwrap_err() {
            ColorImageError::Malformed(m) => assert!(m.contains("neither a PNG nor a JPEG")),
            e => panic!("{e:?}"),
        }
        match decode_color_image(&png[..40], 7, 5).unwrap_err() {
            ColorImageError::Malformed(m) => assert!(m.contains("PNG"), "{m}"),
            e => panic!("{e:?}"),
        }
        match decode_color_image(&[0xFF, 0xD8, 0xFF, 0xE0, 0, 16, 1, 2], 7, 5).unwrap_err() {
            ColorImageError::Malformed(m) => assert!(m.contains("JPEG"), "{m}"),
            e => panic!("{e:?}"),
        }
    }
}
