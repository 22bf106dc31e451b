//! Lamps ([`SUBTYPES`]): table lamps with turned (lathe) bases, floor lamps, arc
//! lamps, torchieres, tripods, articulated desk lamps, pendants, chandeliers, street
//! lamps (arm and cobra head, or post-top lantern), wall sconces, hurricane lanterns and
//! spotlights on a yoke, with drum, empire (cone), bell, dome, globe and square shades.
//!
//! Built in metres, standing on (or, for ceiling lamps, hanging down to) y = 0, front
//! facing +z.

use super::extra::{bezier2, bezier3, catmull_rom_2d, pick_weighted, rot_y, shell_of_revolution};
use super::primitives::{self as p, Builder, V3, vec3::*};
use crate::mesh::Mesh;
use crate::rng::Rng;
use std::f32::consts::{FRAC_PI_2, PI, TAU};

/// Segments around large round parts (shades, bases).
const SEG: usize = 40;
/// Segments around small round parts (poles, tubes, knobs).
const SEG_S: usize = 16;

const UP: V3 = [0.0, 1.0, 0.0];

/// Names of the structurally distinct sub-types, in [`generate_kind`] order.
pub const SUBTYPES: [&str; 12] = [
    "table",
    "floor",
    "arc",
    "torchiere",
    "tripod",
    "desk",
    "pendant",
    "chandelier",
    "street_lamp",
    "wall_sconce",
    "lantern",
    "spotlight",
];

/// Relative frequency of each sub-type in [`generate`].
pub(crate) const WEIGHTS: [f32; 12] = [2.0, 1.5, 1.0, 1.0, 1.0, 2.0, 1.5, 1.2, 0.9, 0.9, 0.9, 0.9];

/// Generates one lamp in world units (metres, y up, front +z), its sub-type drawn
/// from `rng` (see [`SUBTYPES`]).
pub fn generate(rng: &mut Rng) -> Mesh {
    let kind = pick_weighted(rng, &WEIGHTS);
    generate_kind(kind, rng)
}

/// Generates one lamp of sub-type `kind` (index into [`SUBTYPES`]; larger values
/// are taken modulo the count) with continuous parameters drawn from `rng`.
pub fn generate_kind(kind: usize, rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    match kind % SUBTYPES.len() {
        0 => table_lamp(rng, &mut b),
        1 => floor_lamp(rng, &mut b),
        2 => arc_lamp(rng, &mut b),
        3 => torchiere(rng, &mut b),
        4 => tripod_lamp(rng, &mut b),
        5 => desk_lamp(rng, &mut b),
        6 => pendant(rng, &mut b),
        7 => chandelier(rng, &mut b),
        8 => street_lamp(rng, &mut b),
        9 => wall_sconce(rng, &mut b),
        10 => lantern(rng, &mut b),
        _ => spotlight(rng, &mut b),
    }
    b.finish()
}

/// Shade styles.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Shade {
    /// Straight cylinder.
    Drum,
    /// Truncated cone, narrower at the top.
    Empire,
    /// Concave flare towards the bottom rim.
    Bell,
    /// Quarter ellipse, open at the bottom.
    Dome,
    /// Closed sphere or ellipsoid.
    Globe,
    /// Four trapezoid panels.
    Square,
}

fn pick_shade(rng: &mut Rng, weights: [f32; 6]) -> Shade {
    [
        Shade::Drum,
        Shade::Empire,
        Shade::Bell,
        Shade::Dome,
        Shade::Globe,
        Shade::Square,
    ][pick_weighted(rng, &weights)]
}

/// Adds a shade whose bottom rim is centred at `bottom`, opening towards `-axis`, of
/// height `h` along `axis`, bottom radius `rb` and top radius `rt`.
#[allow(clippy::too_many_arguments)]
fn add_shade(
    b: &mut Builder,
    style: Shade,
    bottom: V3,
    axis: V3,
    h: f32,
    rb: f32,
    rt: f32,
    thick: f32,
    seg: usize,
) {
    let axis = normalize(axis);
    let small = seg < 32;
    if style != Shade::Globe {
        // The bulb inside.
        let r = (0.25 * rb).clamp(0.006, 0.035);
        b.add(p::sphere(
            add_scaled(bottom, axis, 0.45 * h),
            r,
            if small { 8 } else { SEG_S },
        ));
    }
    match style {
        Shade::Drum | Shade::Empire => {
            let rt = if style == Shade::Drum { rb } else { rt };
            let prof: Vec<[f32; 2]> = (0..=5)
                .map(|k| {
                    let t = k as f32 / 5.0;
                    [rb + (rt - rb) * t, h * t]
                })
                .collect();
            b.add(shell_of_revolution(bottom, axis, &prof, thick, seg));
            if !small {
                // Rolled trims at both rims.
                b.add(trim(bottom, axis, rb, 1.5 * thick));
                b.add(trim(add_scaled(bottom, axis, h), axis, rt, 1.5 * thick));
            }
        }
        Shade::Bell => {
            let prof: Vec<[f32; 2]> = (0..=10)
                .map(|k| {
                    let t = k as f32 / 10.0;
                    [rt + (rb - rt) * (1.0 - t).powf(2.2), h * t]
                })
                .collect();
            b.add(shell_of_revolution(bottom, axis, &prof, thick, seg));
        }
        Shade::Dome => {
            // Quarter ellipse from the rim (radius rb) up to a small hole (radius rt).
            let top_angle = (rt / rb).clamp(0.05, 0.6).acos();
            let prof: Vec<[f32; 2]> = (0..=10)
                .map(|k| {
                    let a = (FRAC_PI_2 - top_angle) * k as f32 / 10.0;
                    [rb * a.cos(), h * a.sin() / (FRAC_PI_2 - top_angle).sin()]
                })
                .collect();
            b.add(shell_of_revolution(bottom, axis, &prof, thick, seg));
        }
        Shade::Globe => {
            let c = add_scaled(bottom, axis, 0.5 * h);
            if axis[1].abs() > 0.99 {
                b.add(p::ellipsoid(c, [rb, 0.5 * h, rb], seg));
            } else {
                b.add(p::sphere(c, 0.5 * (rb + 0.5 * h), seg));
            }
        }
        Shade::Square => {
            let u0 = any_perpendicular(axis);
            let v0 = cross(axis, u0);
            for k in 0..4 {
                let a = k as f32 * FRAC_PI_2;
                let out = add(scale(u0, a.cos()), scale(v0, a.sin()));
                let side = cross(axis, out);
                let bot_mid = add_scaled(bottom, out, rb);
                let top_mid = add_scaled(add_scaled(bottom, axis, h), out, rt);
                let up = sub(top_mid, bot_mid);
                let len = length(up);
                let (hb, ht) = (rb + thick, rt + thick);
                let poly = [[-hb, 0.0], [hb, 0.0], [ht, len], [-ht, len]];
                b.add(super::extra::plate(bot_mid, side, up, &poly, thick));
            }
        }
    }
}

/// A thin rolled ring (shade trim) of radius `r` and wire radius `minor`.
fn trim(center: V3, axis: V3, r: f32, minor: f32) -> Mesh {
    let prof: Vec<[f32; 2]> = (0..6)
        .map(|k| {
            let t = TAU * k as f32 / 6.0;
            [r + minor * t.cos(), minor * t.sin()]
        })
        .collect();
    p::lathe_loop(center, axis, &prof, SEG)
}

/// A turned profile: a vase, column, gourd or candlestick base standing at `at`, of
/// height `h` and greatest radius `r`. Returns the radius at the top.
fn add_turned_base(rng: &mut Rng, b: &mut Builder, at: V3, h: f32, r: f32) -> f32 {
    let style = rng.int(0, 4);
    let ctrl: Vec<[f32; 2]> = match style {
        // Vase: foot, belly, neck, lip.
        0 => {
            let belly = rng.range(0.3, 0.65);
            let foot = r * rng.range(0.45, 0.8);
            let neck = r * rng.range(0.2, 0.45);
            vec![
                [foot, 0.0],
                [foot * 1.02, 0.04 * h],
                [r * 0.85, (belly - 0.2).max(0.08) * h],
                [r, belly * h],
                [r * 0.8, (belly + 0.2).min(0.8) * h],
                [neck, 0.88 * h],
                [neck * rng.range(1.0, 1.5), h],
            ]
        }
        // Gourd: two bulbs.
        1 => {
            let r2 = r * rng.range(0.5, 0.8);
            let w = r * rng.range(0.25, 0.45);
            vec![
                [r * 0.5, 0.0],
                [r, 0.25 * h],
                [w, 0.5 * h],
                [r2, 0.72 * h],
                [w * 0.7, 0.92 * h],
                [w * 0.8, h],
            ]
        }
        // Column with a plinth and capital.
        2 => {
            let c = r * rng.range(0.35, 0.6);
            vec![
                [r, 0.0],
                [r, 0.06 * h],
                [c * 1.2, 0.12 * h],
                [c, 0.2 * h],
                [c * rng.range(0.85, 1.1), 0.8 * h],
                [c * 1.25, 0.9 * h],
                [c * 1.1, h],
            ]
        }
        // Candlestick: wide foot, thin stem with knops.
        3 => {
            let s = r * rng.range(0.12, 0.22);
            let k = r * rng.range(0.3, 0.5);
            vec![
                [r, 0.0],
                [r * 0.9, 0.05 * h],
                [s * 1.6, 0.15 * h],
                [s, 0.3 * h],
                [k, 0.45 * h],
                [s, 0.58 * h],
                [s * 1.1, 0.85 * h],
                [k * 0.8, 0.95 * h],
                [s * 1.5, h],
            ]
        }
        // Urn / ginger jar: wide shoulder high up.
        _ => {
            let f = r * rng.range(0.5, 0.7);
            vec![
                [f, 0.0],
                [f * 0.95, 0.08 * h],
                [r * 0.9, 0.4 * h],
                [r, 0.7 * h],
                [r * 0.55, 0.9 * h],
                [r * 0.35, h],
            ]
        }
    };
    let prof = catmull_rom_2d(&ctrl, 4);
    let prof: Vec<[f32; 2]> = prof
        .iter()
        .map(|q| [q[0].max(0.004), q[1].clamp(0.0, h)])
        .collect();
    let top = prof.last().map(|q| q[0]).unwrap_or(r * 0.3);
    b.add(p::lathe(at, UP, &prof, SEG));
    top
}

/// A flat base for poles: disc, domed disc, square plate, cross feet or a block.
/// Returns its height.
fn add_floor_base(rng: &mut Rng, b: &mut Builder, r: f32) -> f32 {
    match rng.int(0, 4) {
        0 => {
            let h = rng.range(0.015, 0.04);
            b.add(p::cylinder([0.0; 3], [0.0, h, 0.0], r, SEG));
            h
        }
        1 => {
            let h = rng.range(0.04, 0.09);
            let prof: Vec<[f32; 2]> = (0..=8)
                .map(|k| {
                    let a = FRAC_PI_2 * k as f32 / 8.0;
                    [r * a.cos().max(0.12), h * a.sin()]
                })
                .collect();
            let mut prof = prof;
            prof.insert(0, [r, 0.0]);
            prof[1] = [r, 0.01 * h.max(0.5)];
            b.add(p::lathe([0.0; 3], UP, &prof, SEG));
            h
        }
        2 => {
            let h = rng.range(0.015, 0.04);
            let s = 1.7 * r;
            b.add(p::rounded_box([0.0, 0.5 * h, 0.0], [s, h, s], 0.3 * h, 2));
            h
        }
        3 => {
            // Cross or star of feet.
            let n = rng.int(3, 5) as usize;
            let h = rng.range(0.02, 0.035);
            let a0 = rng.range(0.0, TAU);
            for k in 0..n {
                let a = a0 + TAU * k as f32 / n as f32;
                let end = [r * 1.2 * a.cos(), 0.5 * h, r * 1.2 * a.sin()];
                b.add(p::beam([0.0, 0.5 * h, 0.0], end, 0.03, h, UP));
            }
            b.add(p::cylinder([0.0; 3], [0.0, h * 1.4, 0.0], 0.05, SEG_S));
            h
        }
        _ => {
            let h = rng.range(0.05, 0.12);
            let s = rng.range(1.0, 1.5) * r;
            b.add(p::rounded_box(
                [0.0, 0.5 * h, 0.0],
                [s, h, s * rng.range(0.7, 1.0)],
                0.1 * h,
                2,
            ));
            h
        }
    }
}

fn table_lamp(rng: &mut Rng, b: &mut Builder) {
    let base_h = rng.range(0.2, 0.45);
    let base_r = rng.range(0.07, 0.14);
    let neck_top = if rng.chance(0.2) {
        // Block or ball base instead of a turned one.
        if rng.chance(0.5) {
            let s = 2.0 * base_r * rng.range(0.8, 1.1);
            b.add(p::rounded_box(
                [0.0, 0.5 * base_h, 0.0],
                [s, base_h, s * rng.range(0.6, 1.0)],
                0.1 * s,
                2,
            ));
        } else {
            let rr = base_r * 1.1;
            b.add(p::cylinder([0.0; 3], [0.0, 0.02, 0.0], rr * 0.6, SEG));
            b.add(p::sphere([0.0, 0.02 + rr, 0.0], rr, SEG));
            b.add(p::cylinder(
                [0.0, 0.02 + 1.9 * rr, 0.0],
                [0.0, base_h.max(0.02 + 2.2 * rr), 0.0],
                0.015,
                SEG_S,
            ));
        }
        base_h
    } else {
        add_turned_base(rng, b, [0.0; 3], base_h, base_r);
        base_h
    };
    // Socket neck and stem up into the shade.
    let stem = rng.range(0.04, 0.14);
    b.add(p::cylinder(
        [0.0, neck_top - 0.01, 0.0],
        [0.0, neck_top + stem, 0.0],
        rng.range(0.008, 0.016),
        SEG_S,
    ));
    b.add(p::cylinder(
        [0.0, neck_top + stem, 0.0],
        [0.0, neck_top + stem + 0.05, 0.0],
        0.018,
        SEG_S,
    ));
    let style = pick_shade(rng, [3.0, 3.0, 1.5, 0.8, 0.6, 1.0]);
    let hs = rng.range(0.6, 1.0) * base_h.max(0.2) * rng.range(0.7, 1.1);
    let rb = (base_r * rng.range(1.3, 2.4)).max(0.09);
    let rt = rb * rng.range(0.45, 0.85);
    let bottom = neck_top + stem - rng.range(0.1, 0.35) * hs;
    add_shade(b, style, [0.0, bottom, 0.0], UP, hs, rb, rt, 0.006, SEG);
    if style != Shade::Globe && rng.chance(0.6) {
        // Harp and finial.
        let top = bottom + hs;
        b.add(p::cylinder(
            [0.0, neck_top + stem + 0.05, 0.0],
            [0.0, top + 0.02, 0.0],
            0.004,
            8,
        ));
        b.add(p::sphere(
            [0.0, top + 0.03, 0.0],
            rng.range(0.012, 0.025),
            SEG_S,
        ));
    }
}

/// A pole from `y0` to `y1`, straight or with decorative rings.
fn add_pole(rng: &mut Rng, b: &mut Builder, y0: f32, y1: f32, r: f32) {
    b.add(p::cylinder([0.0, y0, 0.0], [0.0, y1, 0.0], r, SEG_S));
    if rng.chance(0.4) {
        let n = rng.int(1, 3);
        for k in 0..n {
            let y = y0 + (y1 - y0) * (k + 1) as f32 / (n + 1) as f32;
            b.add(p::torus([0.0, y, 0.0], UP, r * 1.2, r * 0.6, SEG_S));
        }
    }
}

fn floor_lamp(rng: &mut Rng, b: &mut Builder) {
    let base_r = rng.range(0.13, 0.22);
    let bh = add_floor_base(rng, b, base_r);
    let height = rng.range(1.3, 1.75);
    let pole_r = rng.range(0.01, 0.02);
    let style = pick_shade(rng, [3.0, 3.0, 1.5, 0.5, 0.5, 1.0]);
    let hs = rng.range(0.22, 0.4);
    let rb = rng.range(0.17, 0.27);
    let rt = rb * rng.range(0.55, 0.9);
    let shade_bottom = height - hs;
    if rng.chance(0.3) {
        // Tree lamp: several branches each with a small shade.
        add_pole(rng, b, bh, height - 0.25, pole_r);
        let n = rng.int(3, 5) as usize;
        let a0 = rng.range(0.0, TAU);
        let small = pick_shade(rng, [1.0, 2.0, 1.0, 2.0, 1.0, 0.0]);
        for k in 0..n {
            let a = a0 + TAU * k as f32 / n as f32;
            let y0 = height - 0.25 - rng.range(0.0, 0.5);
            let reach = rng.range(0.2, 0.4);
            let dir = [a.cos(), 0.0, a.sin()];
            let end = add([0.0, y0 + rng.range(0.1, 0.3), 0.0], scale(dir, reach));
            let c = add([0.0, y0 + 0.1, 0.0], scale(dir, 0.5 * reach));
            b.add(p::tube(
                &bezier2([0.0, y0, 0.0], c, end, 10),
                pole_r * 0.6,
                8,
            ));
            let tilt = normalize(add(scale(dir, rng.range(0.0, 0.8)), UP));
            let hh = rng.range(0.1, 0.16);
            add_shade(
                b,
                small,
                add_scaled(end, tilt, -0.3 * hh),
                tilt,
                hh,
                hh * rng.range(0.7, 1.1),
                0.03,
                0.004,
                24,
            );
        }
        return;
    }
    add_pole(rng, b, bh, height - 0.05 * hs, pole_r);
    add_shade(
        b,
        style,
        [0.0, shade_bottom, 0.0],
        UP,
        hs,
        rb,
        rt,
        0.006,
        SEG,
    );
    if rng.chance(0.3) {
        // Reading arm: a gooseneck with a small cone.
        let y0 = rng.range(0.9, 1.15);
        let dir = rot_y([0.0, 0.0, 1.0], rng.range(-0.8, 0.8));
        let end = add(
            [0.0, y0 + rng.range(0.1, 0.25), 0.0],
            scale(dir, rng.range(0.25, 0.4)),
        );
        let c = add([0.0, y0 + 0.2, 0.0], scale(dir, 0.05));
        b.add(p::tube(&bezier2([0.0, y0, 0.0], c, end, 12), 0.008, 8));
        let ax = normalize(add(scale(dir, -0.5), UP));
        add_shade(
            b,
            Shade::Empire,
            add_scaled(end, ax, -0.09),
            ax,
            0.1,
            0.07,
            0.025,
            0.004,
            24,
        );
    }
}

fn arc_lamp(rng: &mut Rng, b: &mut Builder) {
    // Heavy base.
    let bh = if rng.chance(0.5) {
        let h = rng.range(0.06, 0.12);
        let s = rng.range(0.25, 0.4);
        b.add(p::rounded_box(
            [0.0, 0.5 * h, 0.0],
            [s, h, s * rng.range(0.7, 1.0)],
            0.015,
            2,
        ));
        h
    } else {
        {
            let r = rng.range(0.18, 0.25);
            add_floor_base(rng, b, r)
        }
    };
    let apex = rng.range(1.6, 2.1);
    let reach = rng.range(0.9, 1.8);
    let end_y = apex - rng.range(0.25, 0.6);
    let k = rng.range(1.0, 1.2);
    let path = bezier3(
        [0.0, bh, 0.0],
        [0.0, apex * k, 0.0],
        [0.0, apex * k, reach],
        [0.0, end_y, reach],
        28,
    );
    b.add(p::tube(&path, rng.range(0.01, 0.02), SEG_S));
    let end = *path.last().unwrap_or(&[0.0, end_y, reach]);
    let rb = rng.range(0.15, 0.3);
    let hs = rb * rng.range(0.5, 0.9);
    let style = pick_shade(rng, [1.0, 0.5, 1.0, 4.0, 1.0, 0.0]);
    add_shade(
        b,
        style,
        [end[0], end[1] - hs, end[2]],
        UP,
        hs,
        rb,
        0.03,
        0.006,
        SEG,
    );
    if rng.chance(0.5) {
        // Counterweight ball on the base.
        b.add(p::sphere(
            [0.0, bh + 0.08, -0.08],
            rng.range(0.05, 0.09),
            SEG_S,
        ));
    }
}

fn torchiere(rng: &mut Rng, b: &mut Builder) {
    let r = rng.range(0.14, 0.22);
    let bh = add_floor_base(rng, b, r);
    let height = rng.range(1.5, 1.9);
    let pole_r = rng.range(0.01, 0.022);
    if rng.chance(0.4) {
        // Turned, tapering column.
        let prof = catmull_rom_2d(
            &[
                [pole_r * 1.8, 0.0],
                [pole_r * 1.2, 0.2 * (height - bh)],
                [pole_r * 2.2, 0.5 * (height - bh)],
                [pole_r * 1.0, 0.75 * (height - bh)],
                [pole_r * 1.4, height - bh],
            ],
            4,
        );
        b.add(p::lathe([0.0, bh, 0.0], UP, &prof, SEG_S + 4));
    } else {
        add_pole(rng, b, bh, height, pole_r);
    }
    let r_top = rng.range(0.18, 0.3);
    let h = rng.range(0.06, 0.2);
    let r_bot = rng.range(0.03, 0.08);
    let prof: Vec<[f32; 2]> = (0..=8)
        .map(|k| {
            let t = k as f32 / 8.0;
            let e = rng_free_curve(t, 0.6);
            [r_bot + (r_top - r_bot) * e, h * t]
        })
        .collect();
    b.add(shell_of_revolution(
        [0.0, height, 0.0],
        UP,
        &prof,
        0.006,
        SEG,
    ));
    b.add(p::cylinder(
        [0.0, height - 0.02, 0.0],
        [0.0, height + 0.01, 0.0],
        r_bot + 0.01,
        SEG_S + 4,
    ));
    if rng.chance(0.3) {
        let y0 = rng.range(0.9, 1.2);
        let end = [0.0, y0 + 0.2, 0.3];
        b.add(p::tube(
            &bezier2([0.0, y0, 0.0], [0.0, y0 + 0.2, 0.05], end, 12),
            0.008,
            8,
        ));
        let ax = normalize([0.0, 1.0, -0.6]);
        add_shade(
            b,
            Shade::Empire,
            add_scaled(end, ax, -0.09),
            ax,
            0.1,
            0.07,
            0.025,
            0.004,
            24,
        );
    }
}

/// A smooth monotone curve on [0, 1]: `t^p` eased, for flared profiles.
fn rng_free_curve(t: f32, p: f32) -> f32 {
    t.clamp(0.0, 1.0).powf(p)
}

fn tripod_lamp(rng: &mut Rng, b: &mut Builder) {
    let floor = rng.chance(0.7);
    let hub_y = if floor {
        rng.range(0.9, 1.3)
    } else {
        rng.range(0.25, 0.4)
    };
    let spread = hub_y * rng.range(0.3, 0.5);
    let leg_r = if floor {
        rng.range(0.012, 0.025)
    } else {
        rng.range(0.006, 0.012)
    };
    let a0 = rng.range(0.0, TAU);
    let overshoot = rng.range(0.0, 0.25) * hub_y;
    for k in 0..3 {
        let a = a0 + TAU * k as f32 / 3.0;
        let foot = [spread * a.cos(), 0.0, spread * a.sin()];
        let hub = [0.0, hub_y, 0.0];
        let dir = normalize(sub(hub, foot));
        let top = add_scaled(hub, dir, overshoot);
        b.add(p::cylinder(foot, top, leg_r, SEG_S));
    }
    b.add(p::cylinder(
        [0.0, hub_y - 0.03, 0.0],
        [0.0, hub_y + 0.03, 0.0],
        leg_r * 2.0,
        SEG_S,
    ));
    if rng.chance(0.35) {
        // Spotlight head in a yoke, aimed forward and down.
        let r = hub_y * rng.range(0.12, 0.2);
        let len = r * rng.range(1.2, 2.0);
        let c = [0.0, hub_y + 0.05 + r * 1.3, 0.0];
        b.add(p::cylinder(
            [0.0, hub_y, 0.0],
            [0.0, c[1] - r * 1.2, 0.0],
            leg_r,
            SEG_S,
        ));
        b.add(p::torus_arc(
            c,
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0],
            r * 1.2,
            leg_r * 0.8,
            -PI,
            SEG,
        ));
        let tilt = rng.range(0.1, 0.6);
        let ax = normalize([0.0, -tilt, 1.0]);
        let back = add_scaled(c, ax, -0.5 * len);
        let front = add_scaled(c, ax, 0.5 * len);
        b.add(p::cylinder(back, front, r, SEG));
        b.add(p::frustum(
            add_scaled(back, ax, -0.1 * len),
            back,
            r * 0.6,
            r,
            SEG,
        ));
        b.add(p::torus(front, ax, r, r * 0.12, SEG));
        for s in [-1.0f32, 1.0] {
            b.add(p::cylinder(
                add(c, [s * r * 1.2, 0.0, 0.0]),
                add(c, [s * r, 0.0, 0.0]),
                leg_r,
                8,
            ));
        }
    } else {
        let stem_top = hub_y + overshoot + rng.range(0.05, 0.2);
        b.add(p::cylinder(
            [0.0, hub_y, 0.0],
            [0.0, stem_top, 0.0],
            leg_r * 0.7,
            SEG_S,
        ));
        let style = pick_shade(rng, [4.0, 2.0, 1.0, 0.5, 0.3, 1.0]);
        let rb = if floor {
            rng.range(0.2, 0.3)
        } else {
            rng.range(0.1, 0.16)
        };
        let hs = rb * rng.range(0.7, 1.2);
        add_shade(
            b,
            style,
            [0.0, stem_top - 0.6 * hs, 0.0],
            UP,
            hs,
            rb,
            rb * rng.range(0.6, 1.0),
            0.006,
            SEG,
        );
    }
}

fn desk_lamp(rng: &mut Rng, b: &mut Builder) {
    match pick_weighted(rng, &[3.0, 1.0, 1.0]) {
        0 => articulated_lamp(rng, b),
        1 => gooseneck_lamp(rng, b),
        _ => bankers_lamp(rng, b),
    }
}

/// A desk-lamp base: disc, rounded block or clamp. Returns the pivot height.
fn add_desk_base(rng: &mut Rng, b: &mut Builder) -> f32 {
    match rng.int(0, 2) {
        0 => {
            let r = rng.range(0.07, 0.11);
            let h = rng.range(0.015, 0.035);
            b.add(p::frustum(
                [0.0; 3],
                [0.0, h, 0.0],
                r,
                r * rng.range(0.8, 1.0),
                SEG,
            ));
            h
        }
        1 => {
            let h = rng.range(0.02, 0.05);
            let s = rng.range(0.12, 0.2);
            b.add(p::rounded_box(
                [0.0, 0.5 * h, 0.0],
                [s, h, s * rng.range(0.7, 1.2)],
                0.3 * h,
                2,
            ));
            h
        }
        _ => {
            // Table clamp: C shape of three blocks and a screw.
            let w = rng.range(0.04, 0.06);
            let g = rng.range(0.04, 0.07);
            b.add(p::cuboid([-0.5 * w, 0.0, -0.06], [0.5 * w, 0.02, 0.02]));
            b.add(p::cuboid(
                [-0.5 * w, -g - 0.02, -0.06],
                [0.5 * w, 0.02, -0.04],
            ));
            b.add(p::cuboid([-0.5 * w, -g - 0.02, -0.06], [0.5 * w, -g, 0.0]));
            b.add(p::cylinder(
                [0.0, -g - 0.06, -0.02],
                [0.0, -g, -0.02],
                0.006,
                8,
            ));
            b.add(p::cylinder(
                [0.0, 0.02, 0.0],
                [0.0, 0.06, 0.0],
                0.012,
                SEG_S,
            ));
            0.06
        }
    }
}

/// The lamp head of a desk lamp, attached at `at`, its light axis `dir` (pointing
/// where the light goes).
fn add_desk_head(rng: &mut Rng, b: &mut Builder, at: V3, dir: V3) {
    let dir = normalize(dir);
    match rng.int(0, 3) {
        0 => {
            // Cone shade with a socket housing at its apex.
            let h = rng.range(0.09, 0.16);
            let rb = h * rng.range(0.5, 0.8);
            let back = at;
            let rim = add_scaled(back, dir, h);
            add_shade(
                b,
                Shade::Empire,
                rim,
                scale(dir, -1.0),
                h,
                rb,
                rb * rng.range(0.25, 0.4),
                0.004,
                SEG,
            );
            b.add(p::cylinder(
                add_scaled(back, dir, -0.04),
                add_scaled(back, dir, 0.02),
                rb * 0.3,
                SEG_S + 4,
            ));
        }
        1 => {
            // Dome shade.
            let r = rng.range(0.06, 0.09);
            let h = r * rng.range(0.7, 1.0);
            let rim = add_scaled(at, dir, h);
            add_shade(
                b,
                Shade::Dome,
                rim,
                scale(dir, -1.0),
                h,
                r,
                r * 0.2,
                0.004,
                SEG,
            );
            b.add(p::cylinder(
                add_scaled(at, dir, -0.03),
                add_scaled(at, dir, 0.02),
                r * 0.25,
                SEG_S,
            ));
        }
        2 => {
            // Cylindrical can.
            let r = rng.range(0.03, 0.05);
            let len = rng.range(0.1, 0.18);
            b.add(p::cylinder(at, add_scaled(at, dir, len), r, SEG));
            b.add(p::torus(add_scaled(at, dir, len), dir, r, r * 0.15, SEG));
        }
        _ => {
            // Flat LED bar, perpendicular to the arm's plane.
            let len = rng.range(0.2, 0.35);
            let side = [1.0, 0.0, 0.0];
            let fwd = normalize(cross(side, dir));
            let c = add_scaled(add_scaled(at, fwd, 0.4 * len), dir, 0.0);
            b.add(p::oriented_box(
                c,
                [0.025, 0.5 * len, 0.008],
                [side, fwd, dir],
            ));
            b.add(p::capsule(
                add_scaled(c, fwd, -0.5 * len),
                add_scaled(c, fwd, 0.5 * len),
                0.012,
                SEG_S,
            ));
        }
    }
}

fn articulated_lamp(rng: &mut Rng, b: &mut Builder) {
    let base_y = add_desk_base(rng, b);
    let twin = rng.chance(0.5);
    let r = rng.range(0.005, 0.01);
    let segments = if rng.chance(0.35) { 3 } else { 2 };
    let mut at: V3 = [0.0, base_y, 0.0];
    // Pivot on the base.
    b.add(p::cylinder(
        [-0.025, base_y + 0.02, 0.0],
        [0.025, base_y + 0.02, 0.0],
        0.018,
        SEG_S,
    ));
    at[1] += 0.02;
    let lens = [
        rng.range(0.28, 0.45),
        rng.range(0.25, 0.42),
        rng.range(0.1, 0.2),
    ];
    // Angles in the y-z plane measured from +z (forward), radians.
    let angs = [
        rng.range(60.0f32, 115.0).to_radians(),
        rng.range(-25.0f32, 35.0).to_radians(),
        rng.range(-80.0f32, -30.0).to_radians(),
    ];
    for i in 0..segments {
        let d = [0.0, angs[i].sin(), angs[i].cos()];
        let end = add_scaled(at, d, lens[i]);
        if twin {
            for s in [-1.0f32, 1.0] {
                let o = [s * 0.012, 0.0, 0.0];
                b.add(p::cylinder(add(at, o), add(end, o), r, SEG_S));
            }
            if rng.chance(0.6) {
                // Balance spring beside the arm.
                let o = [0.0, -0.015 * d[2], 0.015 * d[1]];
                let a = add_scaled(add(at, o), d, 0.15 * lens[i]);
                let e = add_scaled(add(at, o), d, 0.7 * lens[i]);
                b.add(p::cylinder(a, e, 0.006, SEG_S));
            }
        } else {
            b.add(p::cylinder(at, end, r * 1.5, SEG_S));
        }
        // Hinge along x.
        b.add(p::cylinder(
            add(end, [-0.02, 0.0, 0.0]),
            add(end, [0.02, 0.0, 0.0]),
            0.014,
            SEG_S,
        ));
        at = end;
    }
    let head_dir = [0.0, rng.range(-1.0, -0.3), rng.range(0.1, 0.7)];
    add_desk_head(rng, b, at, head_dir);
}

fn gooseneck_lamp(rng: &mut Rng, b: &mut Builder) {
    let base_y = add_desk_base(rng, b);
    let h = rng.range(0.3, 0.5);
    let reach = rng.range(0.1, 0.3);
    let path = bezier3(
        [0.0, base_y, 0.0],
        [0.0, base_y + h * 0.6, 0.0],
        [0.0, base_y + h * rng.range(1.0, 1.3), reach * 0.3],
        [0.0, base_y + h, reach],
        24,
    );
    b.add(p::tube(&path, rng.range(0.006, 0.01), 8));
    let end = *path.last().unwrap_or(&[0.0, base_y + h, reach]);
    let dz = rng.range(0.1, 0.6);
    add_desk_head(rng, b, end, [0.0, -1.0, dz]);
}

fn bankers_lamp(rng: &mut Rng, b: &mut Builder) {
    let w = rng.range(0.18, 0.3);
    let d = rng.range(0.1, 0.16);
    let bh = rng.range(0.02, 0.04);
    b.add(p::rounded_box(
        [0.0, 0.5 * bh, 0.0],
        [w * 0.8, bh, d],
        0.01,
        2,
    ));
    let stem_h = rng.range(0.25, 0.38);
    b.add(p::cylinder(
        [0.0, bh, -0.02],
        [0.0, stem_h, -0.02],
        0.008,
        SEG_S,
    ));
    if rng.chance(0.5) {
        b.add(p::sphere([0.0, 0.5 * stem_h, -0.02], 0.02, SEG_S));
    }
    // Half-cylinder shade along x, open downwards, tilted slightly towards the front.
    let r = rng.range(0.06, 0.09);
    let t = 0.004;
    let mut poly = Vec::new();
    for k in 0..=12 {
        let a = PI * k as f32 / 12.0;
        poly.push([r * a.cos(), r * a.sin()]);
    }
    for k in (0..=12).rev() {
        let a = PI * k as f32 / 12.0;
        poly.push([(r - t) * a.cos(), (r - t) * a.sin()]);
    }
    // Polygon in (z, y) for Plane::YZ: embed maps [p0, p1] → (x, y=p0, z=p1); use (y, z).
    let poly_yz: Vec<[f32; 2]> = poly.iter().map(|q| [q[1], q[0]]).collect();
    let cy = stem_h + 0.01;
    let shade = p::extrude(&poly_yz, p::Plane::YZ, -0.5 * w, 0.5 * w);
    let tilt = rng.range(0.0, 0.35);
    let shade = super::primitives::MeshExt::rotated(shade, [1.0, 0.0, 0.0], tilt);
    b.add(super::primitives::MeshExt::translated(
        shade,
        [0.0, cy, 0.0],
    ));
    for s in [-1.0f32, 1.0] {
        let cap: Vec<[f32; 2]> = (0..=12)
            .map(|k| {
                let a = PI * k as f32 / 12.0;
                [r * a.sin(), r * a.cos()]
            })
            .collect();
        let x0 = s * 0.5 * w;
        let m = p::extrude(&cap, p::Plane::YZ, x0 - 0.5 * t, x0 + 0.5 * t);
        let m = super::primitives::MeshExt::rotated(m, [1.0, 0.0, 0.0], tilt);
        b.add(super::primitives::MeshExt::translated(m, [0.0, cy, 0.0]));
    }
}

fn pendant(rng: &mut Rng, b: &mut Builder) {
    // Hangs from a ceiling canopy at y = top down to the shade's bottom near y = 0.
    let cluster = if rng.chance(0.3) {
        rng.int(3, 5) as usize
    } else {
        1
    };
    let top = rng.range(0.6, 1.4);
    let canopy_r = if cluster > 1 {
        rng.range(0.15, 0.3)
    } else {
        rng.range(0.05, 0.08)
    };
    let linear = cluster > 1 && rng.chance(0.5);
    let spacing = rng.range(0.18, 0.32);
    let len = spacing * (cluster as f32 - 1.0);
    if linear {
        b.add(p::rounded_box(
            [0.0, top + 0.02, 0.0],
            [len + 0.1, 0.04, 0.08],
            0.01,
            2,
        ));
    } else {
        b.add(p::cylinder(
            [0.0, top, 0.0],
            [0.0, top + 0.04, 0.0],
            canopy_r,
            SEG,
        ));
    }
    let style = pick_shade(rng, [1.0, 1.5, 1.0, 3.0, 1.5, 0.5]);
    let special = if cluster == 1 { rng.int(0, 4) } else { 0 };
    let pseg = if cluster == 1 { SEG } else { 24 };
    for i in 0..cluster {
        let pos: V3 = if cluster == 1 {
            [0.0, 0.0, 0.0]
        } else if linear {
            [-0.5 * len + len * i as f32 / (cluster - 1) as f32, 0.0, 0.0]
        } else {
            let a = TAU * i as f32 / cluster as f32;
            [0.8 * canopy_r * a.cos(), 0.0, 0.8 * canopy_r * a.sin()]
        };
        let drop = if cluster == 1 {
            0.0
        } else {
            rng.range(0.0, 0.35)
        };
        let rb = if cluster == 1 {
            rng.range(0.12, 0.3)
        } else {
            rng.range(0.07, 0.13)
        };
        let hs = rb * rng.range(0.5, 1.2);
        let x = pos[0];
        let z = pos[2];
        let y_bot = drop;
        b.add(p::cylinder([x, y_bot + hs * 0.9, z], [x, top, z], 0.004, 6));
        match special {
            1 => {
                // Stacked rings (tiers).
                let n = rng.int(3, 5);
                for k in 0..n {
                    let f = k as f32 / n as f32;
                    let r = rb * (1.0 - 0.55 * f);
                    let y = y_bot + hs * f;
                    b.add(shell_of_revolution(
                        [x, y, z],
                        UP,
                        &[[r, 0.0], [r * 0.85, hs / n as f32 * 0.9]],
                        0.004,
                        SEG,
                    ));
                }
                b.add(p::sphere([x, y_bot + 0.4 * hs, z], 0.04, SEG_S));
            }
            2 => {
                // Wire cage around a bulb.
                let ribs = rng.int(6, 10);
                let r = rb * 0.7;
                for k in 0..ribs {
                    let a = TAU * k as f32 / ribs as f32;
                    let path: Vec<V3> = (0..=10)
                        .map(|j| {
                            let t = PI * j as f32 / 10.0;
                            [
                                x + r * t.sin() * a.cos(),
                                y_bot + hs * 0.5 * (1.0 - t.cos()),
                                z + r * t.sin() * a.sin(),
                            ]
                        })
                        .collect();
                    b.add(p::tube(&path, 0.003, 6));
                }
                b.add(p::torus([x, y_bot + 0.5 * hs, z], UP, r, 0.004, SEG));
                b.add(p::sphere([x, y_bot + 0.5 * hs, z], r * 0.4, SEG_S + 4));
            }
            3 => {
                // Wide industrial cone.
                add_shade(
                    b,
                    Shade::Empire,
                    [x, y_bot, z],
                    UP,
                    hs * 0.6,
                    rb * 1.2,
                    rb * 0.2,
                    0.004,
                    pseg,
                );
                b.add(p::cylinder(
                    [x, y_bot + hs * 0.55, z],
                    [x, y_bot + hs * 0.9, z],
                    rb * 0.22,
                    SEG_S + 4,
                ));
            }
            _ => {
                add_shade(
                    b,
                    style,
                    [x, y_bot, z],
                    UP,
                    hs,
                    rb,
                    rb * rng.range(0.15, 0.5),
                    0.005,
                    pseg,
                );
                if style != Shade::Globe {
                    b.add(p::cylinder(
                        [x, y_bot + hs * 0.7, z],
                        [x, y_bot + hs * 1.05, z],
                        0.025,
                        SEG_S,
                    ));
                    b.add(p::sphere([x, y_bot + hs * 0.45, z], rb * 0.25, SEG_S));
                }
            }
        }
    }
}

fn chandelier(rng: &mut Rng, b: &mut Builder) {
    let body_y = rng.range(0.25, 0.45);
    let top = body_y + rng.range(0.5, 1.0);
    b.add(p::cylinder(
        [0.0, top, 0.0],
        [0.0, top + 0.04, 0.0],
        rng.range(0.06, 0.12),
        SEG,
    ));
    match rng.int(0, 2) {
        // Sputnik: bulbs on straight rods around a ball.
        0 => {
            let r0 = rng.range(0.06, 0.12);
            let c = [0.0, body_y, 0.0];
            b.add(p::cylinder(c, [0.0, top, 0.0], 0.01, SEG_S));
            b.add(p::sphere(c, r0, SEG));
            let n = rng.int(10, 24) as usize;
            let len = rng.range(0.25, 0.5);
            let bulb = rng.range(0.02, 0.04);
            let golden = PI * (3.0 - 5f32.sqrt());
            for k in 0..n {
                let yk = 1.0 - 2.0 * (k as f32 + 0.5) / n as f32;
                let rr = (1.0 - yk * yk).sqrt();
                let a = golden * k as f32;
                let d = [rr * a.cos(), yk, rr * a.sin()];
                if d[1] > 0.9 {
                    continue;
                }
                let e = add_scaled(c, d, len);
                b.add(p::cylinder(add_scaled(c, d, r0 * 0.8), e, 0.005, 6));
                b.add(p::sphere(add_scaled(e, d, bulb), bulb, 10));
            }
        }
        // Ring chandelier hung on three cables.
        1 => {
            let r = rng.range(0.3, 0.6);
            let tube_r = rng.range(0.01, 0.03);
            let c = [0.0, body_y, 0.0];
            b.add(p::torus(c, UP, r, tube_r, 48));
            if rng.chance(0.5) {
                b.add(p::torus(
                    [0.0, body_y - rng.range(0.1, 0.25), 0.0],
                    UP,
                    r * rng.range(0.5, 0.8),
                    tube_r,
                    48,
                ));
            }
            for k in 0..3 {
                let a = TAU * k as f32 / 3.0;
                b.add(p::cylinder(
                    [r * a.cos(), body_y, r * a.sin()],
                    [0.0, top, 0.0],
                    0.003,
                    6,
                ));
            }
            let n = rng.int(6, 14);
            for k in 0..n {
                let a = TAU * (k as f32 + 0.5) / n as f32;
                let q = [r * a.cos(), body_y + tube_r, r * a.sin()];
                let ch = rng.range(0.06, 0.12);
                b.add(p::cylinder(q, add(q, [0.0, ch, 0.0]), 0.012, 8));
                b.add(p::ellipsoid(
                    add(q, [0.0, ch + 0.02, 0.0]),
                    [0.01, 0.02, 0.01],
                    8,
                ));
            }
        }
        // Classic arms around a turned column, one or two tiers.
        _ => {
            let col_h = rng.range(0.3, 0.6);
            let col_r = rng.range(0.03, 0.06);
            let y0 = body_y - 0.4 * col_h;
            let prof = catmull_rom_2d(
                &[
                    [0.004, 0.0],
                    [col_r * 0.6, 0.05 * col_h],
                    [col_r * 1.3, 0.25 * col_h],
                    [col_r * 0.5, 0.45 * col_h],
                    [col_r * 1.0, 0.6 * col_h],
                    [col_r * 0.4, 0.8 * col_h],
                    [col_r * 0.6, col_h],
                ],
                4,
            );
            b.add(p::lathe([0.0, y0, 0.0], UP, &prof, SEG_S + 8));
            b.add(p::cylinder(
                [0.0, y0 + col_h, 0.0],
                [0.0, top, 0.0],
                0.008,
                8,
            ));
            let tiers = if rng.chance(0.35) { 2 } else { 1 };
            let small = pick_shade(rng, [1.0, 2.0, 1.0, 0.0, 1.0, 0.0]);
            let with_shades = rng.chance(0.4);
            for t in 0..tiers {
                let n = rng.int(4, 8) as usize;
                let reach = rng.range(0.25, 0.5) * if t == 1 { 0.6 } else { 1.0 };
                let ya = y0 + col_h * (0.25 + 0.35 * t as f32);
                let sag = rng.range(0.05, 0.2);
                let rise = rng.range(0.05, 0.2);
                let a0 = rng.range(0.0, TAU);
                for k in 0..n {
                    let a = a0 + TAU * k as f32 / n as f32;
                    let dir = [a.cos(), 0.0, a.sin()];
                    let s = add([0.0, ya, 0.0], scale(dir, col_r));
                    let e = add([0.0, ya + rise, 0.0], scale(dir, reach));
                    let c1 = add([0.0, ya - sag, 0.0], scale(dir, reach * 0.4));
                    let c2 = add([0.0, ya - sag, 0.0], scale(dir, reach));
                    b.add(p::tube(&bezier3(s, c1, c2, e, 14), 0.008, 8));
                    // Bobeche, candle, flame or shade.
                    b.add(p::frustum(
                        add(e, [0.0, -0.01, 0.0]),
                        add(e, [0.0, 0.015, 0.0]),
                        0.015,
                        0.035,
                        SEG_S,
                    ));
                    let ch = rng.range(0.06, 0.12);
                    b.add(p::cylinder(e, add(e, [0.0, ch, 0.0]), 0.011, 8));
                    if with_shades {
                        let hh = rng.range(0.08, 0.12);
                        add_shade(
                            b,
                            small,
                            add(e, [0.0, ch - 0.3 * hh, 0.0]),
                            UP,
                            hh,
                            hh * 0.8,
                            hh * 0.45,
                            0.003,
                            16,
                        );
                    } else {
                        b.add(p::ellipsoid(
                            add(e, [0.0, ch + 0.02, 0.0]),
                            [0.012, 0.025, 0.012],
                            8,
                        ));
                    }
                }
            }
            if rng.chance(0.5) {
                b.add(p::sphere([0.0, y0 - 0.03, 0.0], col_r * 0.8, SEG_S + 4));
            }
        }
    }
}

/// Street lamp: a tapered pole 4–8 m tall on a plinth, either with an arm curving out
/// over the road to a flat "cobra head" luminaire (≈ 0.6–0.8 m long) or topped by a
/// four-sided post lantern.
fn street_lamp(rng: &mut Rng, b: &mut Builder) {
    let h = rng.range(4.0, 8.0);
    let r0 = rng.range(0.07, 0.12);
    let plinth = rng.range(0.3, 0.6);
    b.add(p::cylinder([0.0; 3], [0.0, plinth, 0.0], r0 * 1.6, SEG));
    b.add(p::frustum(
        [0.0, plinth, 0.0],
        [0.0, h, 0.0],
        r0,
        r0 * 0.5,
        SEG,
    ));
    if rng.chance(0.6) {
        let reach = rng.range(1.2, 2.2);
        let arm = bezier2(
            [0.0, h - 0.05, 0.0],
            [0.0, h + 0.5, 0.3 * reach],
            [0.0, h + 0.3, reach],
            12,
        );
        b.add(p::tube(&arm, r0 * 0.45, 10));
        let l = rng.range(0.6, 0.8);
        b.add(p::ellipsoid(
            [0.0, h + 0.25, reach + 0.35 * l],
            [rng.range(0.18, 0.25), 0.1, 0.5 * l],
            SEG_S + 4,
        ));
    } else {
        // Post-top lantern: a tapered glass box under a pyramid roof with a finial.
        let w = rng.range(0.35, 0.5);
        let lh = rng.range(0.5, 0.8);
        b.add(p::cylinder(
            [0.0, h, 0.0],
            [0.0, h + 0.08, 0.0],
            0.5 * w,
            SEG_S,
        ));
        b.add(p::loft(&[
            p::superellipse(
                [0.0, h + 0.08, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0],
                0.35 * w,
                0.35 * w,
                8.0,
                16,
            ),
            p::superellipse(
                [0.0, h + 0.08 + lh, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0],
                0.5 * w,
                0.5 * w,
                8.0,
                16,
            ),
        ]));
        b.add(p::cone(
            [0.0, h + 0.08 + lh, 0.0],
            [0.0, h + 0.08 + lh + 0.4 * w, 0.0],
            0.65 * w,
            4,
        ));
        b.add(p::sphere([0.0, h + 0.12 + lh + 0.4 * w, 0.0], 0.05, 8));
    }
}

/// Wall sconce: a back plate on the wall (z = 0, facing +z) from y = 0, an arm reaching
/// 0.1–0.3 m out and a small shade (up- or down-light) or a bare candle-style cup.
fn wall_sconce(rng: &mut Rng, b: &mut Builder) {
    let ph = rng.range(0.12, 0.25);
    let pw = rng.range(0.08, 0.14);
    if rng.chance(0.5) {
        b.add(p::cylinder(
            [0.0, 0.5 * ph, 0.0],
            [0.0, 0.5 * ph, 0.025],
            0.5 * ph.max(pw),
            SEG,
        ));
    } else {
        b.add(p::rounded_box(
            [0.0, 0.5 * ph, 0.0125],
            [pw, ph, 0.025],
            0.008,
            1,
        ));
    }
    let reach = rng.range(0.1, 0.3);
    let rise = rng.range(0.05, 0.2);
    let arm = bezier2(
        [0.0, 0.5 * ph, 0.02],
        [0.0, 0.5 * ph, 0.8 * reach],
        [0.0, 0.5 * ph + rise, reach],
        10,
    );
    b.add(p::tube(&arm, 0.008, 8));
    let top = [0.0, 0.5 * ph + rise, reach];
    let style = pick_shade(rng, [1.0, 1.5, 1.0, 0.5, 1.0, 0.5]);
    let sh = rng.range(0.1, 0.2);
    let rb = rng.range(0.06, 0.12);
    if rng.chance(0.6) {
        // Up-light: shade opening upwards above the arm.
        add_shade(
            b,
            style,
            add(top, [0.0, 0.02 + sh, 0.0]),
            [0.0, -1.0, 0.0],
            sh,
            rb,
            rb * 0.6,
            0.004,
            SEG,
        );
    } else {
        add_shade(
            b,
            style,
            add(top, [0.0, -0.02 - sh, 0.0]),
            UP,
            sh,
            rb,
            rb * 0.6,
            0.004,
            SEG,
        );
    }
}

/// Hurricane / storm lantern: a round base (fuel tank), a glass globe in a wire guard
/// frame, a vented cap and a wire bail handle; 0.25–0.4 m tall.
fn lantern(rng: &mut Rng, b: &mut Builder) {
    let r = rng.range(0.07, 0.11);
    let h = rng.range(0.25, 0.4);
    let base_h = 0.2 * h;
    b.add(p::lathe(
        [0.0; 3],
        UP,
        &[
            [r, 0.0],
            [r * 1.05, 0.5 * base_h],
            [r * 0.9, base_h],
            [0.0, base_h],
        ],
        SEG,
    ));
    let gh = 0.55 * h;
    let prof: Vec<[f32; 2]> = (0..=8)
        .map(|k| {
            let t = k as f32 / 8.0;
            [r * (0.55 + 0.35 * (PI * t).sin()), base_h + gh * t]
        })
        .collect();
    b.add(shell_of_revolution([0.0; 3], UP, &prof, 0.004, SEG));
    // Guard wires.
    for k in 0..4 {
        let a = TAU * k as f32 / 4.0 + 0.3;
        let (s, c) = a.sin_cos();
        let path: Vec<V3> = prof
            .iter()
            .map(|q| [c * (q[0] + 0.01), q[1], s * (q[0] + 0.01)])
            .collect();
        b.add(p::tube(&path, 0.003, 6));
    }
    let yc = base_h + gh;
    b.add(p::frustum(
        [0.0, yc, 0.0],
        [0.0, yc + 0.15 * h, 0.0],
        r * 0.8,
        r * 0.35,
        SEG,
    ));
    b.add(p::cylinder(
        [0.0, yc + 0.15 * h, 0.0],
        [0.0, yc + 0.19 * h, 0.0],
        r * 0.2,
        SEG_S,
    ));
    // Bail handle.
    let hr = r * 0.95;
    let bail = bezier2([-hr, yc, 0.0], [0.0, yc + 0.7 * h, 0.0], [hr, yc, 0.0], 12);
    b.add(p::tube(&bail, 0.0035, 6));
}

/// Spotlight (stage or floor spot): a cylindrical can 0.2–0.4 m long tilted in a U
/// yoke on a short stand with a round base, sometimes with barn doors.
fn spotlight(rng: &mut Rng, b: &mut Builder) {
    let base_r = rng.range(0.1, 0.16);
    b.add(p::cylinder([0.0; 3], [0.0, 0.03, 0.0], base_r, SEG));
    let stand = rng.range(0.05, 0.5);
    b.add(p::cylinder(
        [0.0, 0.03, 0.0],
        [0.0, 0.03 + stand, 0.0],
        0.012,
        SEG_S,
    ));
    let cr = rng.range(0.06, 0.11);
    let cl = rng.range(0.2, 0.4);
    let yy = 0.03 + stand + cr + 0.04;
    // Yoke.
    let yw = cr + 0.02;
    b.add(p::tube(
        &[
            [-yw, yy, 0.0],
            [-yw, 0.03 + stand, 0.0],
            [yw, 0.03 + stand, 0.0],
            [yw, yy, 0.0],
        ],
        0.008,
        8,
    ));
    let tilt = rng.range(0.2, 0.8);
    let dir = [0.0, tilt.sin(), tilt.cos()];
    let c = [0.0, yy, 0.0];
    let back = add_scaled(c, dir, -0.4 * cl);
    let front = add_scaled(c, dir, 0.6 * cl);
    b.add(p::cylinder(back, front, cr, SEG));
    b.add(p::torus(front, dir, cr * 1.02, 0.01, SEG));
    if rng.chance(0.5) {
        // Barn doors: four flaps around the front.
        let u = [1.0, 0.0, 0.0];
        let v = normalize(cross(dir, u));
        for (a, e) in [(u, v), (scale(u, -1.0), v), (v, u), (scale(v, -1.0), u)] {
            let o = add_scaled(front, a, cr);
            let out = normalize(add(dir, scale(a, 0.5)));
            b.add(plate_flap(o, e, out, cr));
        }
    }
}

/// A thin square flap at `o`, spanning `±r` along `e` and `r` along `out`.
fn plate_flap(o: V3, e: V3, out: V3, r: f32) -> Mesh {
    let c = add_scaled(o, out, 0.5 * r);
    let n = normalize(cross(e, out));
    p::oriented_box(c, [r, 0.5 * r, 0.003], [e, out, n])
}

#[cfg(test)]
mod tests {
    use super::super::extra::testing::*;
    use super::*;

    #[test]
    fn seeds_are_valid_deterministic_and_fit_the_cube() {
        check_class_seeds("lamp");
    }

    #[test]
    fn every_subtype_has_lamp_proportions() {
        check_subtypes(&SUBTYPES, generate_kind, |kind, _m, lo, hi, what| {
            let h = ext(lo, hi, 1);
            let w = ext(lo, hi, 0).max(ext(lo, hi, 2));
            let tallest = if SUBTYPES[kind] == "street_lamp" {
                9.5
            } else {
                3.0
            };
            assert!((0.15..=tallest).contains(&h), "{what}: height {h}");
            // (A street lamp's arm reaches out over the road.)
            assert!(
                w < if tallest > 3.0 { 3.5 } else { 2.5 },
                "{what}: width {w}"
            );
            if SUBTYPES[kind] != "pendant" && SUBTYPES[kind] != "chandelier" {
                // Standing lamps rest on the floor (the clamp of a desk lamp reaches
                // below the table top).
                assert!(lo[1] > -0.15 && lo[1] <= 0.001, "{what}: bottom {}", lo[1]);
            }
            match SUBTYPES[kind] {
                "floor" | "arc" | "torchiere" => assert!(h > 1.0, "{what}: floor lamp only {h} m"),
                "table" => assert!(h < 1.2 && w < 0.8, "{what}: table lamp {h} × {w}"),
                _ => {}
            }
        });
        check_all_subtypes_drawn(&WEIGHTS);
    }

    #[test]
    fn shades_sit_above_table_lamp_bases() {
        // The widest part of a table lamp is its shade, in the upper half.
        for seed in 0..20u64 {
            let m = generate_kind(0, &mut Rng::new(seed));
            let (lo, hi) = m.bounds().unwrap();
            let mid = 0.5 * (lo[1] + hi[1]);
            let widest = m
                .positions
                .iter()
                .max_by(|a, b| (a[0] * a[0] + a[2] * a[2]).total_cmp(&(b[0] * b[0] + b[2] * b[2])))
                .unwrap();
            assert!(
                widest[1] > mid - 0.05 * (hi[1] - lo[1]),
                "seed {seed}: widest at {}",
                widest[1]
            );
        }
    }
}
