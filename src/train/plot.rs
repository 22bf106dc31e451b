//! Loss-curve images drawn into an RGB buffer and written with the `png` crate (no
//! plotting dependency). The picture: the per-step training loss (light blue), its
//! moving average (blue), the per-epoch mean training loss (dark blue dots) and the
//! per-epoch test loss (orange dots and line); x = optimizer step, y = loss, with
//! numeric tick labels in a small built-in bitmap font.

use std::io::BufWriter;
use std::path::Path;

use anyhow::{Context, Result};

use super::checkpoint::RunState;

/// An RGB image.
pub struct Canvas {
    w: usize,
    h: usize,
    px: Vec<u8>,
}

type Rgb = [u8; 3];

const GLYPHS: &[(char, [u8; 5])] = &[
    ('0', [0b111, 0b101, 0b101, 0b101, 0b111]),
    ('1', [0b010, 0b110, 0b010, 0b010, 0b111]),
    ('2', [0b111, 0b001, 0b111, 0b100, 0b111]),
    ('3', [0b111, 0b001, 0b111, 0b001, 0b111]),
    ('4', [0b101, 0b101, 0b111, 0b001, 0b001]),
    ('5', [0b111, 0b100, 0b111, 0b001, 0b111]),
    ('6', [0b111, 0b100, 0b111, 0b101, 0b111]),
    ('7', [0b111, 0b001, 0b010, 0b010, 0b010]),
    ('8', [0b111, 0b101, 0b111, 0b101, 0b111]),
    ('9', [0b111, 0b101, 0b111, 0b001, 0b111]),
    ('.', [0b000, 0b000, 0b000, 0b000, 0b010]),
    ('-', [0b000, 0b000, 0b111, 0b000, 0b000]),
    ('e', [0b000, 0b111, 0b111, 0b100, 0b111]),
];

impl Canvas {
    /// A white canvas.
    pub fn new(w: usize, h: usize) -> Self {
        Canvas {
            w,
            h,
            px: vec![255; w * h * 3],
        }
    }

    /// Sets one pixel (ignored outside).
    pub fn set(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let i = (y as usize * self.w + x as usize) * 3;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }

    /// The colour of a pixel.
    pub fn get(&self, x: usize, y: usize) -> Rgb {
        let i = (y * self.w + x) * 3;
        [self.px[i], self.px[i + 1], self.px[i + 2]]
    }

    /// A line (DDA).
    pub fn line(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: Rgb) {
        let steps = (x1 - x0).abs().max((y1 - y0).abs()).ceil().max(1.0) as i64;
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            self.set(
                (x0 + (x1 - x0) * t).round() as i64,
                (y0 + (y1 - y0) * t).round() as i64,
                c,
            );
        }
    }

    /// A filled square of side `2r + 1` centred at `(x, y)`.
    pub fn dot(&mut self, x: f64, y: f64, r: i64, c: Rgb) {
        let (cx, cy) = (x.round() as i64, y.round() as i64);
        for dy in -r..=r {
            for dx in -r..=r {
                self.set(cx + dx, cy + dy, c);
            }
        }
    }

    /// Text in the 3×5 font (digits, `.`, `-`, `e`), `scale` pixels per font pixel.
    pub fn text(&mut self, x: i64, y: i64, s: &str, scale: i64, c: Rgb) {
        let mut cx = x;
        for ch in s.chars() {
            if let Some((_, rows)) = GLYPHS.iter().find(|(g, _)| *g == ch) {
                for (ry, bits) in rows.iter().enumerate() {
                    for rx in 0..3 {
                        if bits & (0b100 >> rx) != 0 {
                            for sy in 0..scale {
                                for sx in 0..scale {
                                    self.set(cx + rx * scale + sx, y + ry as i64 * scale + sy, c);
                                }
                            }
                        }
                    }
                }
            }
            cx += 4 * scale;
        }
    }

    /// Writes the canvas as an 8-bit RGB PNG.
    pub fn save_png(&self, path: &Path) -> Result<()> {
        let f =
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut enc = png::Encoder::new(BufWriter::new(f), self.w as u32, self.h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc
            .write_header()
            .with_context(|| format!("writing {}", path.display()))?;
        w.write_image_data(&self.px)
            .with_context(|| format!("writing {}", path.display()))?;
        w.finish()
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(())
    }
}

/// A "nice" tick spacing (1, 2 or 5 × 10^k) giving about `target` ticks over `range`.
fn nice_step(range: f64, target: usize) -> f64 {
    let raw = range / target.max(1) as f64;
    if !(raw > 0.0 && raw.is_finite()) {
        return 1.0;
    }
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let f = if norm < 1.5 {
        1.0
    } else if norm < 3.0 {
        2.0
    } else if norm < 7.0 {
        5.0
    } else {
        10.0
    };
    f * mag
}

fn tick_label(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 0.01 && v.abs() < 1000.0 {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.1e}")
    }
}

const LIGHT: Rgb = [180, 205, 235];
const BLUE: Rgb = [30, 90, 200];
const DARK: Rgb = [10, 30, 90];
const ORANGE: Rgb = [235, 120, 20];
const GREY: Rgb = [200, 200, 200];
const BLACK: Rgb = [0, 0, 0];

/// Draws a run's loss curves (see the module docs) into a `w × h` canvas.
pub fn loss_canvas(state: &RunState, w: usize, h: usize) -> Canvas {
    let mut c = Canvas::new(w, h);
    let (left, right, top, bottom) = (60.0, 15.0, 15.0, 35.0);
    let pw = w as f64 - left - right;
    let ph = h as f64 - top - bottom;
    let losses: Vec<f64> = state
        .step_losses
        .iter()
        .map(|&v| v as f64)
        .filter(|v| v.is_finite())
        .collect();
    let steps = losses.len().max(1) as f64;
    let win = (losses.len() / 50).max(1);
    let smooth: Vec<f64> = (0..losses.len())
        .map(|i| {
            let lo = i.saturating_sub(win - 1);
            losses[lo..=i].iter().sum::<f64>() / (i - lo + 1) as f64
        })
        .collect();
    let mut ymax = smooth.iter().copied().fold(0.0f64, f64::max);
    for r in &state.history {
        ymax = ymax.max(r.train_loss as f64);
        if let Some(t) = r.test_loss {
            ymax = ymax.max(t as f64);
        }
    }
    // The per-step losses may go off the top rather than flatten everything.
    let ystep = nice_step(if ymax > 0.0 { ymax * 1.05 } else { 1.0 }, 5);
    let ymax = ((ymax * 1.05 / ystep).ceil() * ystep).max(ystep);
    let sx = |s: f64| left + pw * (s / steps).clamp(0.0, 1.0);
    let sy = |v: f64| top + ph * (1.0 - (v / ymax).clamp(0.0, 1.0));
    let mut v = 0.0;
    while v <= ymax * (1.0 + 1e-9) {
        let y = sy(v);
        c.line(left, y, left + pw, y, GREY);
        c.text(4, y as i64 - 5, &tick_label(v), 2, BLACK);
        v += ystep;
    }
    let xstep = nice_step(steps, 6).max(1.0);
    let mut s = 0.0;
    while s <= steps * (1.0 + 1e-9) {
        let x = sx(s);
        c.line(x, top + ph, x, top + ph + 4.0, BLACK);
        let label = format!("{}", s.round() as u64);
        c.text(
            x as i64 - 4 * label.len() as i64,
            (top + ph + 10.0) as i64,
            &label,
            2,
            BLACK,
        );
        s += xstep;
    }
    c.line(left, top, left, top + ph, BLACK);
    c.line(left, top + ph, left + pw, top + ph, BLACK);
    for i in 1..losses.len() {
        c.line(
            sx(i as f64 - 0.5),
            sy(losses[i - 1]),
            sx(i as f64 + 0.5),
            sy(losses[i]),
            LIGHT,
        );
    }
    for i in 1..smooth.len() {
        c.line(
            sx(i as f64 - 0.5),
            sy(smooth[i - 1]),
            sx(i as f64 + 0.5),
            sy(smooth[i]),
            BLUE,
        );
    }
    let mut prev: Option<(f64, f64)> = None;
    for r in &state.history {
        let x = sx(r.steps as f64);
        c.dot(x, sy(r.train_loss as f64), 2, DARK);
        if let Some(t) = r.test_loss {
            let y = sy(t as f64);
            if let Some((px, py)) = prev {
                c.line(px, py, x, y, ORANGE);
            }
            c.dot(x, y, 3, ORANGE);
            prev = Some((x, y));
        }
    }
    c
}

/// Writes a run's loss curves to `path` (PNG, 720 × 400).
pub fn plot_losses(state: &RunState, path: &Path) -> Result<()> {
    loss_canvas(state, 720, 400).save_png(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_text_lines_and_writes_png() {
        let mut c = Canvas::new(40, 20);
        c.text(0, 0, "1", 1, BLACK);
        // '1' = 010 / 110 / 010 / 010 / 111
        assert_eq!(c.get(1, 0), BLACK);
        assert_eq!(c.get(0, 0), [255; 3]);
        assert_eq!(c.get(0, 4), BLACK);
        c.line(0.0, 10.0, 39.0, 10.0, BLUE);
        assert_eq!(c.get(20, 10), BLUE);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.png");
        c.save_png(&p).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        assert_eq!(tick_label(0.25), "0.25");
        assert_eq!(tick_label(2.0), "2");
        assert_eq!(tick_label(0.0005), "5.0e-4");
        assert_eq!(nice_step(1.0, 5), 0.2);
        assert_eq!(nice_step(360.0, 6), 50.0);
        assert_eq!(nice_step(0.0, 5), 1.0);
    }
}
