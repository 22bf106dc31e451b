//! Tables (metres, y up, front facing +z).
//!
//! Sub-types: four-leg tables with aprons and optional lower shelves, pedestal tables
//! (one turned column on a disc, cross or tripod foot), trestle tables, splayed
//! three/four-leg round tables, desks with drawer blocks and modesty panels, slab-sided
//! ("waterfall") tables, and hairpin-leg tables. Tops are rectangular, square, round,
//! oval or rounded-rectangular; heights span coffee, side, dining, counter and bar tables.

use std::f32::consts::PI;

use super::choose_weighted;
use super::primitives::vec3::*;
use super::primitives::*;
use crate::mesh::Mesh;
use crate::rng::Rng;

/// Shape of a table top in plan.
#[derive(Debug, Clone, Copy, PartialEq)]
enum TopShape {
    Rect,
    RoundedRect(f32),
    Round,
    Oval,
}

/// A table top: plan size (x width, z depth), top surface height, thickness.
#[derive(Debug, Clone, Copy)]
struct Top {
    shape: TopShape,
    w: f32,
    d: f32,
    y: f32,
    t: f32,
}

impl Top {
    /// Half extents of the largest rectangle inside the top (for leg placement).
    fn inner_half(&self) -> (f32, f32) {
        match self.shape {
            TopShape::Rect | TopShape::RoundedRect(_) => (0.5 * self.w, 0.5 * self.d),
            TopShape::Round | TopShape::Oval => (
                0.5 * self.w * std::f32::consts::FRAC_1_SQRT_2,
                0.5 * self.d * std::f32::consts::FRAC_1_SQRT_2,
            ),
        }
    }
}

/// Table height classes.
fn table_height(rng: &mut Rng) -> f32 {
    match choose_weighted(rng, &[0.2, 0.12, 0.5, 0.1, 0.08]) {
        0 => rng.range(0.35, 0.48), // coffee
        1 => rng.range(0.5, 0.62),  // side
        2 => rng.range(0.71, 0.78), // dining / desk
        3 => rng.range(0.88, 0.95), // counter
        _ => rng.range(1.0, 1.1),   // bar
    }
}

/// Plan size for a height: coffee tables are long and low, bar tables small.
fn plan_size(rng: &mut Rng, height: f32, shape: TopShape) -> (f32, f32) {
    let (w, d) = if height < 0.5 {
        (rng.range(0.8, 1.4), rng.range(0.45, 0.8))
    } else if height < 0.65 {
        (rng.range(0.4, 0.65), rng.range(0.4, 0.6))
    } else if height < 0.85 {
        (rng.range(0.8, 2.2), rng.range(0.7, 1.05))
    } else {
        (rng.range(0.6, 1.4), rng.range(0.5, 0.8))
    };
    match shape {
        TopShape::Round => {
            let r = if height < 0.65 {
                rng.range(0.45, 0.85)
            } else {
                rng.range(0.7, 1.3)
            };
            (r, r)
        }
        TopShape::Oval => (w.max(d * 1.3), d),
        _ => {
            if rng.chance(0.2) {
                (w.min(1.1), w.min(1.1)) // square
            } else {
                (w, d)
            }
        }
    }
}

/// Adds the top slab.
fn add_top(b: &mut Builder, top: Top) {
    let (y0, y1) = (top.y - top.t, top.y);
    match top.shape {
        TopShape::Rect => {
            b.add(cuboid_centered(
                [0.0, y1 - 0.5 * top.t, 0.0],
                [top.w, top.t, top.d],
            ));
        }
        TopShape::RoundedRect(r) => {
            b.add(extrude(
                &rounded_rect(top.w, top.d, r, 6),
                Plane::XZ,
                y0,
                y1,
            ));
        }
        TopShape::Round => {
            b.add(cylinder([0.0, y0, 0.0], [0.0, y1, 0.0], 0.5 * top.w, 48));
        }
        TopShape::Oval => {
            b.add(extrude(
                &ellipse_2d(0.0, 0.0, 0.5 * top.w, 0.5 * top.d, 48),
                Plane::XZ,
                y0,
                y1,
            ));
        }
    }
}

fn random_top_shape(rng: &mut Rng, allow_round: bool) -> TopShape {
    let w = if allow_round {
        [0.45, 0.2, 0.22, 0.13]
    } else {
        [0.65, 0.35, 0.0, 0.0]
    };
    match choose_weighted(rng, &w) {
        0 => TopShape::Rect,
        1 => TopShape::RoundedRect(rng.range(0.03, 0.2)),
        2 => TopShape::Round,
        _ => TopShape::Oval,
    }
}

/// Names of the structurally distinct sub-types, in [`generate_kind`] order.
pub const SUBTYPES: [&str; 7] = [
    "four_leg",
    "pedestal",
    "trestle",
    "splayed_round",
    "desk",
    "waterfall",
    "hairpin",
];

/// Relative frequency of each sub-type in [`generate`].
pub(crate) const WEIGHTS: [f32; 7] = [0.3, 0.16, 0.1, 0.1, 0.14, 0.1, 0.1];

/// Generates one table, its sub-type drawn from `rng` (see [`SUBTYPES`]).
pub fn generate(rng: &mut Rng) -> Mesh {
    let kind = choose_weighted(rng, &WEIGHTS);
    generate_kind(kind, rng)
}

/// Generates one table of sub-type `kind` (index into [`SUBTYPES`]; larger values are
/// taken modulo the count).
pub fn generate_kind(kind: usize, rng: &mut Rng) -> Mesh {
    match kind % SUBTYPES.len() {
        0 => four_leg_table(rng),
        1 => pedestal_table(rng),
        2 => trestle_table(rng),
        3 => splayed_round_table(rng),
        4 => desk(rng),
        5 => slab_table(rng),
        _ => hairpin_table(rng),
    }
}

/// Four legs, apron, optional lower shelf and stretchers.
fn four_leg_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let h = table_height(rng);
    let shape = random_top_shape(rng, true);
    let (w, d) = plan_size(rng, h, shape);
    let top = Top {
        shape,
        w,
        d,
        y: h,
        t: rng.range(0.02, 0.06),
    };
    add_top(&mut b, top);
    let (hx, hz) = top.inner_half();
    let inset = rng.range(0.02, 0.1).min(0.3 * hx.min(hz));
    let style = *rng.pick(&LegStyle::ALL);
    let lw = rng.range(0.035, 0.08);
    let lwb = if matches!(style, LegStyle::TaperedRound | LegStyle::TaperedSquare) {
        lw * rng.range(0.4, 0.75)
    } else {
        lw
    };
    let (lx, lz) = (hx - inset - 0.5 * lw, hz - inset - 0.5 * lw);
    let under = h - top.t + 0.003;
    let splay = if rng.chance(0.2) {
        rng.range(0.02, 0.08)
    } else {
        0.0
    };
    let corners = [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
    let mut feet = Vec::new();
    let mut tops = Vec::new();
    for (sx, sz) in corners {
        let t = [sx * lx, under, sz * lz];
        let f = [sx * (lx + splay), 0.0, sz * (lz + splay)];
        b.add(leg(style, t, f, lw, lwb));
        tops.push(t);
        feet.push(f);
    }
    if rng.chance(0.7) {
        let ah = rng.range(0.05, 0.12).min(0.3 * h);
        let at = 0.022;
        let y = under - 0.5 * ah;
        b.add(cuboid_centered([0.0, y, lz], [2.0 * lx, ah, at]));
        b.add(cuboid_centered([0.0, y, -lz], [2.0 * lx, ah, at]));
        b.add(cuboid_centered([lx, y, 0.0], [at, ah, 2.0 * lz]));
        b.add(cuboid_centered([-lx, y, 0.0], [at, ah, 2.0 * lz]));
        if rng.chance(0.2) && h > 0.6 {
            // A drawer front in the apron.
            let dw = (2.0 * lx * 0.4).min(0.5);
            b.add(cuboid_centered([0.0, y, lz + 0.012], [dw, ah * 0.8, 0.01]));
            b.add(knob([0.0, y, lz + 0.017], 0.025));
        }
    }
    match choose_weighted(rng, &[0.55, 0.25, 0.2]) {
        0 => {}
        1 => {
            // Lower shelf between the legs.
            let sy = rng.range(0.08, 0.25).min(0.4 * h);
            let f = sy / h;
            let p0 = lerp(feet[0], tops[0], f);
            let p2 = lerp(feet[2], tops[2], f);
            b.add(cuboid_centered(
                [0.0, sy, 0.0],
                [
                    (p2[0] - p0[0]).abs() + lw * 0.6,
                    0.018,
                    (p2[2] - p0[2]).abs() + lw * 0.6,
                ],
            ));
        }
        _ => {
            // Stretchers: H or box.
            let f = rng.range(0.12, 0.3);
            let r = 0.25 * lw;
            let p: Vec<V3> = (0..4).map(|k| lerp(feet[k], tops[k], f)).collect();
            if rng.chance(0.5) {
                for k in 0..4 {
                    b.add(beam(
                        p[k],
                        p[(k + 1) % 4],
                        2.0 * r,
                        2.5 * r,
                        [0.0, 1.0, 0.0],
                    ));
                }
            } else {
                b.add(cylinder(p[0], p[3], r, 8));
                b.add(cylinder(p[1], p[2], r, 8));
                b.add(cylinder(lerp(p[0], p[3], 0.5), lerp(p[1], p[2], 0.5), r, 8));
            }
        }
    }
    b.finish()
}

/// One central column on a disc, cross or tripod foot; round, oval or square top.
fn pedestal_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let h = match choose_weighted(rng, &[0.2, 0.5, 0.3]) {
        0 => rng.range(0.45, 0.62),
        1 => rng.range(0.71, 0.78),
        _ => rng.range(0.95, 1.1),
    };
    let shape = match choose_weighted(rng, &[0.55, 0.2, 0.25]) {
        0 => TopShape::Round,
        1 => TopShape::Oval,
        _ => TopShape::RoundedRect(rng.range(0.01, 0.08)),
    };
    let (mut w, mut d) = plan_size(rng, h, shape);
    if h > 0.9 || shape != TopShape::Oval {
        w = w.min(1.0);
        d = d.min(1.0);
    }
    if matches!(shape, TopShape::RoundedRect(_)) {
        d = w;
    }
    let top = Top {
        shape,
        w,
        d,
        y: h,
        t: rng.range(0.025, 0.05),
    };
    add_top(&mut b, top);
    let under = h - top.t;
    let col_r = rng.range(0.03, 0.08);
    // Column: straight, flared or turned, via a lathe profile.
    let profile: Vec<[f32; 2]> = match choose_weighted(rng, &[0.4, 0.3, 0.3]) {
        0 => vec![[col_r, 0.0], [col_r, under]],
        1 => vec![
            [col_r * 1.8, 0.0],
            [col_r, 0.35 * under],
            [col_r * 0.9, 0.8 * under],
            [col_r * 1.4, under],
        ],
        _ => vec![
            [col_r * 1.2, 0.0],
            [col_r * 1.5, 0.1 * under],
            [col_r * 0.8, 0.22 * under],
            [col_r * 1.3, 0.4 * under],
            [col_r * 0.9, 0.6 * under],
            [col_r, 0.85 * under],
            [col_r * 1.3, under],
        ],
    };
    b.add(lathe([0.0, 0.02, 0.0], [0.0, 1.0, 0.0], &profile, 20));
    // Support plate under the top.
    b.add(cylinder(
        [0.0, under - 0.03, 0.0],
        [0.0, under, 0.0],
        (col_r * 3.0).min(0.3 * w),
        20,
    ));
    let reach = (0.5 * w.min(d)) * rng.range(0.5, 0.8);
    match choose_weighted(rng, &[0.4, 0.3, 0.3]) {
        0 => {
            let dome = rng.range(0.02, 0.08);
            b.add(lathe(
                [0.0; 3],
                [0.0, 1.0, 0.0],
                &[
                    [0.0, 0.0],
                    [reach, 0.0],
                    [reach, 0.015],
                    [col_r * 1.5, dome + 0.02],
                    [0.0, dome + 0.02],
                ],
                40,
            ));
        }
        k => {
            let n = if k == 1 { 4 } else { 3 };
            let foot_h = rng.range(0.04, 0.08);
            let curved = rng.chance(0.5);
            for i in 0..n {
                let a = 2.0 * PI * i as f32 / n as f32 + 0.25 * PI * (n == 4) as u8 as f32;
                let (s, c) = a.sin_cos();
                if curved {
                    let path: Vec<V3> = (0..=6)
                        .map(|j| {
                            let u = j as f32 / 6.0;
                            [
                                reach * u * s,
                                0.02 + foot_h * 2.0 * (1.0 - u).powi(2),
                                reach * u * c,
                            ]
                        })
                        .collect();
                    b.add(tube_radii(
                        &path,
                        &[0.035, 0.03, 0.028, 0.025, 0.022, 0.02, 0.02],
                        10,
                    ));
                } else {
                    b.add(beam(
                        [0.0, 0.5 * foot_h, 0.0],
                        [reach * s, 0.5 * foot_h, reach * c],
                        0.06,
                        foot_h,
                        [0.0, 1.0, 0.0],
                    ));
                }
                b.add(cylinder(
                    [reach * s, 0.0, reach * c],
                    [reach * s, 0.025, reach * c],
                    0.03,
                    10,
                ));
            }
        }
    }
    b.finish()
}

/// Two trestle ends (A-frames or slab feet with posts) joined by a stretcher.
fn trestle_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let h = if rng.chance(0.8) {
        rng.range(0.72, 0.78)
    } else {
        rng.range(0.4, 0.48)
    };
    let shape = if rng.chance(0.75) {
        TopShape::Rect
    } else {
        TopShape::RoundedRect(rng.range(0.02, 0.1))
    };
    let w = rng.range(1.2, 2.4);
    let d = rng.range(0.7, 1.0);
    let top = Top {
        shape,
        w,
        d,
        y: h,
        t: rng.range(0.03, 0.07),
    };
    add_top(&mut b, top);
    let under = h - top.t;
    let x = 0.5 * w - rng.range(0.12, 0.3);
    let foot_d = d * rng.range(0.7, 0.9);
    let post_w = rng.range(0.05, 0.1);
    if rng.chance(0.5) {
        // A-frame: two splayed boards meeting under the top.
        for sz in [-1.0f32, 1.0] {
            let leg_part = slanted_prism(
                [x, 0.0, sz * 0.5 * foot_d],
                [x, under, sz * 0.08],
                0.04,
                post_w,
            );
            b.add_mirrored_x(leg_part);
        }
        b.add_mirrored_x(cuboid_centered(
            [x, under - 0.03, 0.0],
            [0.05, 0.06, d * 0.8],
        ));
        b.add_mirrored_x(cuboid_centered(
            [x, 0.3 * under, 0.0],
            [0.04, 0.05, 0.6 * foot_d],
        ));
    } else {
        // Foot and cap boards with one or two posts.
        let fh = rng.range(0.05, 0.1);
        b.add_mirrored_x(cuboid_centered([x, 0.5 * fh, 0.0], [0.08, fh, foot_d]));
        b.add_mirrored_x(cuboid_centered(
            [x, under - 0.03, 0.0],
            [0.07, 0.06, d * 0.8],
        ));
        if rng.chance(0.5) {
            b.add_mirrored_x(cuboid_centered(
                [x, 0.5 * under, 0.0],
                [0.05, under, post_w * 2.0],
            ));
        } else {
            for sz in [-1.0f32, 1.0] {
                b.add_mirrored_x(cuboid_centered(
                    [x, 0.5 * under, sz * 0.25 * foot_d],
                    [0.05, under, post_w],
                ));
            }
        }
    }
    let sy = rng.range(0.25, 0.5) * under;
    b.add(cuboid_centered(
        [0.0, sy, 0.0],
        [2.0 * x, rng.range(0.05, 0.1), 0.04],
    ));
    b.finish()
}

/// Round (or square) top on three or four splayed round legs joined by a ring.
fn splayed_round_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let h = table_height(rng);
    let shape = if rng.chance(0.75) {
        TopShape::Round
    } else {
        TopShape::RoundedRect(rng.range(0.02, 0.1))
    };
    let r = if h < 0.65 {
        rng.range(0.22, 0.4)
    } else {
        rng.range(0.35, 0.6)
    };
    let top = Top {
        shape,
        w: 2.0 * r,
        d: 2.0 * r,
        y: h,
        t: rng.range(0.02, 0.05),
    };
    add_top(&mut b, top);
    let n = if rng.chance(0.5) { 3 } else { 4 };
    let top_r = r * rng.range(0.35, 0.6);
    let foot_r = top_r + h * rng.range(0.1, 0.25);
    let lw = rng.range(0.03, 0.05);
    let under = h - top.t;
    let style = *rng.pick(&[
        LegStyle::TaperedRound,
        LegStyle::Round,
        LegStyle::TaperedSquare,
    ]);
    for i in 0..n {
        let a = 2.0 * PI * i as f32 / n as f32 + 0.25 * PI;
        let (s, c) = a.sin_cos();
        let t = [top_r * s, under + 0.003, top_r * c];
        let f = [foot_r * s, 0.0, foot_r * c];
        b.add(leg(style, t, f, lw, lw * 0.6));
    }
    b.add(cylinder(
        [0.0, under - 0.04, 0.0],
        [0.0, under, 0.0],
        top_r + 0.5 * lw,
        24,
    ));
    if rng.chance(0.5) {
        let f = rng.range(0.2, 0.4);
        let rr = top_r + (foot_r - top_r) * (1.0 - f);
        b.add(torus([0.0, under * f, 0.0], [0.0, 1.0, 0.0], rr, 0.01, 32));
    } else if rng.chance(0.5) {
        let f = rng.range(0.2, 0.4);
        let sy = under * f;
        let rr = top_r + (foot_r - top_r) * (1.0 - f);
        b.add(cylinder(
            [0.0, sy - 0.01, 0.0],
            [0.0, sy + 0.01, 0.0],
            rr + 0.01,
            24,
        ));
    }
    b.finish()
}

/// Desk: top, one or two drawer pedestals (or legs on the other side), modesty panel.
fn desk(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let h = rng.range(0.72, 0.77);
    let w = rng.range(1.0, 1.8);
    let d = rng.range(0.55, 0.85);
    let top = Top {
        shape: TopShape::Rect,
        w,
        d,
        y: h,
        t: rng.range(0.025, 0.05),
    };
    add_top(&mut b, top);
    let under = h - top.t;
    let ped_w = rng.range(0.35, 0.48).min(0.4 * w);
    let ped_d = d - rng.range(0.02, 0.08);
    let both = rng.chance(0.35);
    let plinth = rng.range(0.0, 0.08);
    let rows = rng.int(2, 4) as usize;
    let knobs = rng.chance(0.5);
    let gap = 0.008;
    let add_pedestal = |b: &mut Builder, cx: f32| {
        b.add(cuboid_centered(
            [cx, plinth + 0.5 * (under - plinth), -0.5 * (d - ped_d)],
            [ped_w, under - plinth, ped_d],
        ));
        if plinth > 0.01 {
            b.add(cuboid_centered(
                [cx, 0.5 * plinth, -0.5 * (d - ped_d)],
                [ped_w - 0.04, plinth, ped_d - 0.04],
            ));
        }
        let zf = 0.5 * d - (d - ped_d);
        let rh = (under - plinth - 0.03) / rows as f32;
        for r in 0..rows {
            let y0 = plinth + 0.015 + r as f32 * rh;
            let c = [cx, y0 + 0.5 * rh, zf];
            b.add(cuboid_centered(
                add(c, [0.0, 0.0, 0.008]),
                [ped_w - 0.03, rh - gap, 0.016],
            ));
            if knobs {
                b.add(knob(add(c, [0.0, 0.2 * rh, 0.016]), 0.025));
            } else {
                b.add(bar_handle(
                    add(c, [0.0, 0.25 * rh, 0.016]),
                    0.3 * ped_w,
                    true,
                    0.025,
                ));
            }
        }
    };
    let cx = 0.5 * w - 0.5 * ped_w - 0.01;
    add_pedestal(&mut b, cx);
    if both {
        add_pedestal(&mut b, -cx);
    } else if rng.chance(0.5) {
        // Side panel.
        b.add(cuboid_centered(
            [-0.5 * w + 0.03, 0.5 * under, 0.0],
            [0.03, under, d - 0.04],
        ));
    } else {
        let style = *rng.pick(&LegStyle::ALL);
        let lw = rng.range(0.04, 0.06);
        for sz in [-1.0f32, 1.0] {
            let p = [-0.5 * w + 0.05, 0.0, sz * (0.5 * d - 0.05)];
            b.add(leg(style, [p[0], under + 0.003, p[2]], p, lw, lw * 0.7));
        }
    }
    if rng.chance(0.6) {
        // Modesty panel at the back.
        let ph = rng.range(0.25, 0.45);
        b.add(cuboid_centered(
            [0.0, under - 0.5 * ph, -0.5 * d + 0.04],
            [w - 0.1, ph, 0.02],
        ));
    }
    if rng.chance(0.35) {
        // Centre drawer under the top.
        let dw = (w - if both { 2.0 } else { 1.0 } * ped_w) * 0.6;
        let ccx = if both { 0.0 } else { -0.5 * ped_w };
        b.add(cuboid_centered(
            [ccx, under - 0.05, 0.0],
            [dw, 0.09, d - 0.1],
        ));
        b.add(bar_handle(
            [ccx, under - 0.05, 0.5 * d - 0.05],
            0.15,
            true,
            0.02,
        ));
    }
    if rng.chance(0.25) {
        // Hutch / shelf riser at the back.
        let rh = rng.range(0.15, 0.4);
        b.add(
            cuboid_centered([0.0, h + 0.5 * rh, -0.5 * d + 0.1], [w - 0.02, 0.02, 0.2])
                .translated([0.0, 0.5 * rh - 0.01, 0.0]),
        );
        b.add_mirrored_x(cuboid_centered(
            [0.5 * w - 0.02, h + 0.5 * rh, -0.5 * d + 0.1],
            [0.02, rh, 0.2],
        ));
    }
    b.finish()
}

/// "Waterfall" table: two solid side slabs (optionally a shelf or a back panel).
fn slab_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let h = if rng.chance(0.5) {
        rng.range(0.35, 0.5)
    } else {
        rng.range(0.7, 0.77)
    };
    let w = if h < 0.6 {
        rng.range(0.8, 1.4)
    } else {
        rng.range(1.2, 2.0)
    };
    let d = if h < 0.6 {
        rng.range(0.45, 0.75)
    } else {
        rng.range(0.6, 0.9)
    };
    let t = rng.range(0.03, 0.08);
    let top = Top {
        shape: TopShape::Rect,
        w,
        d,
        y: h,
        t,
    };
    add_top(&mut b, top);
    let inset = if rng.chance(0.5) {
        0.0
    } else {
        rng.range(0.05, 0.15)
    };
    let x = 0.5 * w - inset - 0.5 * t;
    let sd = d * if inset > 0.0 {
        rng.range(0.7, 1.0)
    } else {
        1.0
    };
    let cutout = rng.chance(0.35);
    if cutout {
        // Slab with an arch cut-out (extruded outline).
        let hd = 0.5 * sd;
        let ah = (h - t) * rng.range(0.4, 0.7);
        let aw = hd * rng.range(0.4, 0.75);
        let mut poly = vec![[-hd, 0.0], [-aw, 0.0]];
        for k in 0..=8 {
            let a = PI * k as f32 / 8.0;
            poly.push([-aw * a.cos(), ah * a.sin()]);
        }
        poly.push([aw, 0.0]);
        poly.push([hd, 0.0]);
        poly.push([hd, h - t + 0.003]);
        poly.push([-hd, h - t + 0.003]);
        // polygon coords (z, y) → YZ plane wants (y, z).
        let poly: Vec<[f32; 2]> = poly.iter().map(|p| [p[1], p[0]]).collect();
        b.add_mirrored_x(extrude(&poly, Plane::YZ, x - 0.5 * t, x + 0.5 * t));
    } else {
        b.add_mirrored_x(cuboid_centered(
            [x, 0.5 * (h - t) + 0.001, 0.0],
            [t, h - t + 0.003, sd],
        ));
    }
    match choose_weighted(rng, &[0.4, 0.35, 0.25]) {
        0 => {}
        1 => {
            let sy = rng.range(0.1, 0.3) * h;
            b.add(cuboid_centered([0.0, sy, 0.0], [2.0 * x, 0.025, sd * 0.9]));
        }
        _ => {
            let ph = (h - t) * rng.range(0.3, 0.7);
            b.add(cuboid_centered(
                [0.0, h - t - 0.5 * ph, -0.3 * sd],
                [2.0 * x, ph, 0.025],
            ));
        }
    }
    b.finish()
}

/// Thin top on hairpin (bent-rod V) legs, or on thin metal frame legs.
fn hairpin_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let h = table_height(rng);
    let shape = random_top_shape(rng, true);
    let (w, d) = plan_size(rng, h, shape);
    let top = Top {
        shape,
        w,
        d,
        y: h,
        t: rng.range(0.018, 0.04),
    };
    add_top(&mut b, top);
    let (hx, hz) = top.inner_half();
    let under = h - top.t;
    let r = rng.range(0.005, 0.009);
    let spread = rng.range(0.05, 0.12);
    let inset = rng.range(0.04, 0.1).min(0.5 * hx.min(hz));
    let frame = rng.chance(0.35);
    for (sx, sz) in [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        let (x, z) = (sx * (hx - inset), sz * (hz - inset));
        if frame {
            // Square metal leg with a small foot.
            b.add(cuboid_centered([x, 0.5 * under, z], [0.025, under, 0.025]));
        } else {
            // Two rods of the hairpin, meeting at the foot.
            let foot = [x, 1.6 * r, z];
            b.add(tube(&[[x - sx * spread, under + 0.002, z], foot], r, 8));
            b.add(tube(&[foot, [x, under + 0.002, z - sz * spread]], r, 8));
            b.add(sphere(foot, 1.6 * r, 8));
        }
        b.add(cuboid_centered([x, under - 0.003, z], [0.06, 0.006, 0.06]));
    }
    if frame {
        // Perimeter frame under the top.
        let (fx, fz) = (hx - inset, hz - inset);
        for sz in [-1.0f32, 1.0] {
            b.add(cuboid_centered(
                [0.0, under - 0.02, sz * fz],
                [2.0 * fx, 0.03, 0.02],
            ));
        }
        for sx in [-1.0f32, 1.0] {
            b.add(cuboid_centered(
                [sx * fx, under - 0.02, 0.0],
                [0.02, 0.03, 2.0 * fz],
            ));
        }
    }
    b.finish()
}
