//! Lighting (Lambert, a key and a fill light fixed to the camera, plus a sky-tinted
//! ambient term), the palette, and sRGB conversion. Shading happens in linear light.

use super::camera::Camera;
use crate::vec3::{add, dot, normalize_or_zero, scale};

/// Base colour of mesh and DF surfaces seen from outside (sRGB).
pub const SURFACE_COLOUR: [u8; 3] = [178, 192, 216];
/// Base colour of the back side of open surfaces (sRGB): a little warmer and darker.
pub const BACK_COLOUR: [u8; 3] = [196, 170, 150];
/// Base colour of the observed surface of a partial scan (sRGB).
pub const OBSERVED_COLOUR: [u8; 3] = [236, 150, 70];
/// Colour of the haze marking unknown space in a partial scan (sRGB).
pub const UNKNOWN_COLOUR: [u8; 3] = [110, 170, 240];

/// Lights resolved in the object frame for one camera.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Lights {
    key: [f32; 3],
    fill: [f32; 3],
}

const KEY: f32 = 0.80;
const FILL: f32 = 0.2;
const AMBIENT_LOW: f32 = 0.08;
const AMBIENT_HIGH: f32 = 0.22;

impl Lights {
    /// The key light comes from the upper left behind the camera, the fill from the
    /// right, so shapes read the same from any view.
    pub fn new(cam: &Camera) -> Self {
        let back = scale(cam.forward, -1.0);
        let at = |x: f32, y: f32, z: f32| {
            normalize_or_zero(add(
                add(scale(cam.right, x), scale(cam.up, y)),
                scale(back, z),
            ))
        };
        Lights {
            key: at(-0.37, 0.62, 0.68),
            fill: at(0.8, -0.1, 0.55),
        }
    }

    /// Linear radiance of a surface with unit normal `n` (already turned towards the
    /// viewer) and linear base colour `base`.
    #[inline]
    pub fn shade(&self, n: [f32; 3], base: [f32; 3]) -> [f32; 3] {
        let sky = 0.5 + 0.5 * n[1];
        let e = AMBIENT_LOW
            + (AMBIENT_HIGH - AMBIENT_LOW) * sky
            + KEY * dot(n, self.key).max(0.0)
            + FILL * dot(n, self.fill).max(0.0);
        scale(base, e)
    }
}

/// sRGB byte → linear light.
#[inline]
pub fn srgb_to_linear(v: u8) -> f32 {
    let c = v as f32 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear light → sRGB byte (clamped).
#[inline]
pub fn linear_to_srgb(v: f32) -> u8 {
    let c = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    let s = if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// An sRGB colour in linear light.
#[inline]
pub fn linear(c: [u8; 3]) -> [f32; 3] {
    [
        srgb_to_linear(c[0]),
        srgb_to_linear(c[1]),
        srgb_to_linear(c[2]),
    ]
}

/// Averages `ss × ss` blocks of a linear buffer of `w · ss` by `h · ss` pixels into an
/// sRGB image buffer of `w × h`.
pub(crate) fn resolve(buf: &[[f32; 3]], w: usize, h: usize, ss: usize) -> Vec<u8> {
    let sw = w * ss;
    let inv = 1.0 / (ss * ss) as f32;
    let mut out = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0f32; 3];
            for dy in 0..ss {
                let row = (y * ss + dy) * sw + x * ss;
                for c in &buf[row..row + ss] {
                    acc = add(acc, *c);
                }
            }
            out.extend(acc.iter().map(|v| linear_to_srgb(v * inv)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preview::View;

    #[test]
    fn srgb_round_trip_and_lighting_order() {
        for v in [0u8, 1, 10, 128, 200, 255] {
            assert_eq!(linear_to_srgb(srgb_to_linear(v)), v);
        }
        let cam = Camera::new(&View::default()).unwrap();
        let l = Lights::new(&cam);
        let base = [1.0, 1.0, 1.0];
        let towards_key = l.shade(l.key, base)[0];
        let facing_camera = l.shade(scale(cam.forward, -1.0), base)[0];
        let away = l.shade(scale(l.key, -1.0), base)[0];
        assert!(towards_key > facing_camera && facing_camera > away && away > 0.0);
    }

    #[test]
    fn resolve_averages_blocks() {
        let buf = vec![[0.0; 3], [1.0; 3], [1.0; 3], [0.0; 3]];
        let out = resolve(&buf, 1, 1, 2);
        assert_eq!(out, vec![linear_to_srgb(0.5); 3]);
    }
}
