//! Tables (metres, y up, front facing +z).
//!
//! Sub-types: four-leg tables with aprons and optional lower shelves, pedestal tables
//! (one turned column on a disc, cross or tripod foot), trestle tables, splayed
//! three/four-leg round tables, desks with drawer blocks and modesty panels, slab-sided
//! ("waterfall") tables, hairpin-leg tables, long four- or six-leg dining tables, low
//! coffee tables, narrow console tables, small side (end) tables with a drawer box,
//! drafting tables with a tilted board on A-frame ends, folding card tables, chunky
//! kitchen work tables with apron drawers, and pool (billiards) tables with rails,
//! cushions, six pockets and massive legs. Tops are rectangular, square, round, oval or
//! rounded-rectangular; heights span coffee, side, dining, counter and bar tables.

use std::f32::consts::PI;

use super::extra::pick_weighted;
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
    match pick_weighted(rng, &[0.2, 0.12, 0.5, 0.1, 0.08]) {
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
    match pick_weighted(rng, &w) {
        0 => TopShape::Rect,
        1 => TopShape::RoundedRect(rng.range(0.03, 0.2)),
        2 => TopShape::Round,
        _ => TopShape::Oval,
    }
}

/// Names of the structurally distinct sub-types, in [`generate_kind`] order.
pub const SUBTYPES: [&str; 15] = [
    "four_leg",
    "pedestal",
    "trestle",
    "splayed_round",
    "desk",
    "waterfall",
    "hairpin",
    "dining",
    "coffee",
    "console",
    "side_table",
    "drafting",
    "card",
    "kitchen",
    "pool",
];

/// Relative frequency of each sub-type in [`generate`].
pub(crate) const WEIGHTS: [f32; 15] = [
    0.14, 0.09, 0.06, 0.06, 0.08, 0.06, 0.06, 0.08, 0.08, 0.06, 0.06, 0.04, 0.04, 0.05, 0.04,
];

/// Generates one table, its sub-type drawn from `rng` (see [`SUBTYPES`]).
pub fn generate(rng: &mut Rng) -> Mesh {
    let kind = pick_weighted(rng, &WEIGHTS);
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
        6 => hairpin_table(rng),
        7 => dining_table(rng),
        8 => coffee_table(rng),
        9 => console_table(rng),
        10 => side_table(rng),
        11 => drafting_table(rng),
        12 => card_table(rng),
        13 => kitchen_table(rng),
        _ => pool_table(rng),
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
    match pick_weighted(rng, &[0.55, 0.25, 0.2]) {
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
    let h = match pick_weighted(rng, &[0.2, 0.5, 0.3]) {
        0 => rng.range(0.45, 0.62),
        1 => rng.range(0.71, 0.78),
        _ => rng.range(0.95, 1.1),
    };
    let shape = match pick_weighted(rng, &[0.55, 0.2, 0.25]) {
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
    let profile: Vec<[f32; 2]> = match pick_weighted(rng, &[0.4, 0.3, 0.3]) {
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
    match pick_weighted(rng, &[0.4, 0.3, 0.3]) {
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
    match pick_weighted(rng, &[0.4, 0.35, 0.25]) {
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

/// Four legs with centres at `(±lx, ±lz)` from `under` down to the floor, feet splayed
/// outwards by `splay`; returns the tops and the feet in the order (−x −z), (+x −z),
/// (+x +z), (−x +z).
#[allow(clippy::too_many_arguments)]
fn corner_legs(
    b: &mut Builder,
    style: LegStyle,
    lx: f32,
    lz: f32,
    under: f32,
    lw: f32,
    lwb: f32,
    splay: f32,
) -> ([V3; 4], [V3; 4]) {
    let mut tops = [[0.0; 3]; 4];
    let mut feet = [[0.0; 3]; 4];
    for (k, (sx, sz)) in [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .into_iter()
        .enumerate()
    {
        tops[k] = [sx * lx, under, sz * lz];
        feet[k] = [sx * (lx + splay), 0.0, sz * (lz + splay)];
        b.add(leg(style, tops[k], feet[k], lw, lwb));
    }
    (tops, feet)
}

/// Apron boards `ah` deep and `at` thick on the leg centre lines `±lx`, `±lz`, hanging
/// from `under`.
fn apron(b: &mut Builder, lx: f32, lz: f32, under: f32, ah: f32, at: f32) {
    let y = under - 0.5 * ah;
    b.add(cuboid_centered([0.0, y, lz], [2.0 * lx, ah, at]));
    b.add(cuboid_centered([0.0, y, -lz], [2.0 * lx, ah, at]));
    b.add(cuboid_centered([lx, y, 0.0], [at, ah, 2.0 * lz]));
    b.add(cuboid_centered([-lx, y, 0.0], [at, ah, 2.0 * lz]));
}

/// Bottom width of a leg of top width `lw`: narrower for the tapered styles.
fn foot_width(rng: &mut Rng, style: LegStyle, lw: f32, lo: f32, hi: f32) -> f32 {
    if matches!(style, LegStyle::TaperedRound | LegStyle::TaperedSquare) {
        lw * rng.range(lo, hi)
    } else {
        lw
    }
}

/// A knob or a horizontal bar pull centred on a front face at `c` (facing +z) of a
/// drawer `w` wide.
fn pull(b: &mut Builder, knob_pull: bool, c: V3, w: f32) {
    if knob_pull {
        b.add(knob(c, 0.028));
    } else {
        b.add(bar_handle(c, (0.4 * w).clamp(0.08, 0.2), true, 0.022));
    }
}

/// Dining table: a long rectangular top 1.4–2.4 m × 0.8–1.0 m (25–50 mm thick, square
/// or slightly rounded corners, sometimes breadboard ends), 0.73–0.76 m high, on an
/// apron 0.07–0.12 m deep and four legs 60–90 mm thick, or, from 1.8 m long, mostly
/// six (a middle pair); some with low side stretchers and a long middle rail.
fn dining_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let h = rng.range(0.73, 0.76);
    let w = rng.range(1.4, 2.4);
    let d = rng.range(0.8, 1.0);
    let shape = if rng.chance(0.7) {
        TopShape::Rect
    } else {
        TopShape::RoundedRect(rng.range(0.02, 0.1))
    };
    let t = rng.range(0.025, 0.05);
    add_top(
        &mut b,
        Top {
            shape,
            w,
            d,
            y: h,
            t,
        },
    );
    let style = *rng.pick(&LegStyle::ALL);
    let lw = rng.range(0.06, 0.09);
    let lwb = foot_width(rng, style, lw, 0.55, 0.8);
    let inset = rng.range(0.03, 0.08);
    let (lx, lz) = (0.5 * w - inset - 0.5 * lw, 0.5 * d - inset - 0.5 * lw);
    let under = h - t + 0.003;
    corner_legs(&mut b, style, lx, lz, under, lw, lwb, 0.0);
    if w > 1.8 && rng.chance(0.65) {
        for sz in [-1.0f32, 1.0] {
            b.add(leg(
                style,
                [0.0, under, sz * lz],
                [0.0, 0.0, sz * lz],
                lw,
                lwb,
            ));
        }
    }
    apron(&mut b, lx, lz, under, rng.range(0.07, 0.12), 0.022);
    if rng.chance(0.35) {
        let y = rng.range(0.1, 0.2);
        let bw = 0.45 * lw;
        for sx in [-1.0f32, 1.0] {
            b.add(cuboid_centered([sx * lx, y, 0.0], [bw, 0.05, 2.0 * lz]));
        }
        b.add(cuboid_centered([0.0, y, 0.0], [2.0 * lx, 0.05, bw]));
    }
    if shape == TopShape::Rect && rng.chance(0.3) {
        // Breadboard ends, a little proud of the top.
        for sx in [-1.0f32, 1.0] {
            b.add(cuboid_centered(
                [sx * (0.5 * w - 0.03), h - 0.5 * t, 0.0],
                [0.06, t + 0.004, d + 0.006],
            ));
        }
    }
    b.finish()
}

/// Coffee table: low (0.35–0.48 m), 0.9–1.4 m × 0.5–0.8 m (rectangular, rounded or
/// oval; some square 0.7–1.0 m or round 0.7–1.0 m), a 20–70 mm top on four short legs
/// (35–70 mm, any style, some with a thin apron) or chunky block legs (80–130 mm);
/// 55 % with a lower shelf 0.06–0.15 m above the floor.
fn coffee_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let h = rng.range(0.35, 0.48);
    let shape = match pick_weighted(rng, &[0.45, 0.25, 0.15, 0.15]) {
        0 => TopShape::Rect,
        1 => TopShape::RoundedRect(rng.range(0.03, 0.15)),
        2 => TopShape::Oval,
        _ => TopShape::Round,
    };
    let (w, d) = match shape {
        TopShape::Round => {
            let r = rng.range(0.7, 1.0);
            (r, r)
        }
        TopShape::Oval => {
            let d = rng.range(0.5, 0.8);
            (rng.range(0.9, 1.4).max(1.3 * d), d)
        }
        _ if rng.chance(0.15) => {
            let s = rng.range(0.7, 1.0);
            (s, s)
        }
        _ => (rng.range(0.9, 1.4), rng.range(0.5, 0.8)),
    };
    let t = rng.range(0.02, 0.07);
    let top = Top {
        shape,
        w,
        d,
        y: h,
        t,
    };
    add_top(&mut b, top);
    let (hx, hz) = top.inner_half();
    let block = rng.chance(0.3);
    let (style, lw, inset) = if block {
        (
            LegStyle::Square,
            rng.range(0.08, 0.13),
            rng.range(0.0, 0.03),
        )
    } else {
        (
            *rng.pick(&LegStyle::ALL),
            rng.range(0.035, 0.07),
            rng.range(0.02, 0.08),
        )
    };
    let inset = inset.min(0.3 * hx.min(hz));
    let lwb = foot_width(rng, style, lw, 0.5, 0.8);
    let (lx, lz) = (hx - inset - 0.5 * lw, hz - inset - 0.5 * lw);
    let under = h - t + 0.003;
    corner_legs(&mut b, style, lx, lz, under, lw, lwb, 0.0);
    if !block && rng.chance(0.4) {
        apron(
            &mut b,
            lx,
            lz,
            under,
            rng.range(0.04, 0.08).min(0.3 * h),
            0.02,
        );
    }
    if rng.chance(0.55) {
        let sy = rng.range(0.06, 0.15);
        let st = rng.range(0.015, 0.025);
        b.add(cuboid_centered(
            [0.0, sy, 0.0],
            [2.0 * lx + 0.8 * lwb, st, 2.0 * lz + 0.8 * lwb],
        ));
    }
    b.finish()
}

/// Console (sofa / hall) table: long 0.9–1.6 m, narrow 0.3–0.45 m deep, tall 0.75–0.85
/// m; a 20–40 mm top on thin legs (25–40 mm, straight or tapered, sometimes slightly
/// splayed) under a slim apron 0.05–0.1 m deep that often carries one to three drawer
/// fronts; half with a lower shelf 0.12–0.3 m above the floor, some with an H stretcher.
fn console_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let h = rng.range(0.75, 0.85);
    let w = rng.range(0.9, 1.6);
    let d = rng.range(0.3, 0.45);
    let shape = if rng.chance(0.7) {
        TopShape::Rect
    } else {
        TopShape::RoundedRect(rng.range(0.01, 0.05))
    };
    let t = rng.range(0.02, 0.04);
    add_top(
        &mut b,
        Top {
            shape,
            w,
            d,
            y: h,
            t,
        },
    );
    let style = *rng.pick(&[
        LegStyle::TaperedSquare,
        LegStyle::Square,
        LegStyle::Round,
        LegStyle::TaperedRound,
    ]);
    let lw = rng.range(0.025, 0.04);
    let lwb = foot_width(rng, style, lw, 0.5, 0.8);
    let inset = rng.range(0.01, 0.04);
    let splay = if rng.chance(0.3) {
        rng.range(0.005, 0.03)
    } else {
        0.0
    };
    let (lx, lz) = (0.5 * w - inset - 0.5 * lw, 0.5 * d - inset - 0.5 * lw);
    let under = h - t + 0.003;
    let (tops, feet) = corner_legs(&mut b, style, lx, lz, under, lw, lwb, splay);
    let ah = rng.range(0.05, 0.1);
    let at = 0.018;
    apron(&mut b, lx, lz, under, ah, at);
    let drawers = pick_weighted(rng, &[0.35, 0.3, 0.25, 0.1]);
    if drawers > 0 {
        let zone = 2.0 * lx - lw;
        let dw = zone / drawers as f32 - 0.02;
        let knobs = rng.chance(0.6);
        let y = under - 0.5 * ah;
        let zf = lz + 0.5 * at + 0.006;
        for k in 0..drawers {
            let cx = -0.5 * zone + zone * (k as f32 + 0.5) / drawers as f32;
            b.add(cuboid_centered([cx, y, zf], [dw, ah - 0.015, 0.012]));
            pull(&mut b, knobs, [cx, y, zf + 0.006], dw);
        }
    }
    if rng.chance(0.5) {
        let f = rng.range(0.12, 0.3) / under;
        let p0 = lerp(feet[0], tops[0], f);
        let p2 = lerp(feet[2], tops[2], f);
        b.add(cuboid_centered(
            [0.0, p0[1], 0.0],
            [p2[0] - p0[0] + 0.6 * lw, 0.018, p2[2] - p0[2] + 0.6 * lw],
        ));
    } else if rng.chance(0.4) {
        let f = rng.range(0.12, 0.25);
        let p: Vec<V3> = (0..4).map(|k| lerp(feet[k], tops[k], f)).collect();
        let r = 0.3 * lw;
        b.add(cylinder(p[0], p[3], r, 8));
        b.add(cylinder(p[1], p[2], r, 8));
        b.add(cylinder(lerp(p[0], p[3], 0.5), lerp(p[1], p[2], 0.5), r, 8));
    }
    b.finish()
}

/// Side (end) table: a small near-square top 0.4–0.6 m (some round), 0.5–0.65 m high,
/// 18–40 mm thick, on four legs (30–50 mm, some splayed); half with a drawer box
/// 0.1–0.16 m deep under the top (drawer front and knob), otherwise often an apron;
/// 45 % with a lower shelf 0.08–0.2 m above the floor.
fn side_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let h = rng.range(0.5, 0.65);
    let shape = match pick_weighted(rng, &[0.55, 0.3, 0.15]) {
        0 => TopShape::Rect,
        1 => TopShape::RoundedRect(rng.range(0.01, 0.06)),
        _ => TopShape::Round,
    };
    let s = rng.range(0.4, 0.6);
    let d = if shape == TopShape::Round {
        s
    } else {
        s * rng.range(0.85, 1.0)
    };
    let t = rng.range(0.018, 0.04);
    let top = Top {
        shape,
        w: s,
        d,
        y: h,
        t,
    };
    add_top(&mut b, top);
    let (hx, hz) = top.inner_half();
    let style = *rng.pick(&LegStyle::ALL);
    let lw = rng.range(0.03, 0.05);
    let lwb = foot_width(rng, style, lw, 0.5, 0.8);
    let inset = rng.range(0.0, 0.03);
    let drawer = rng.chance(0.5);
    let splay = if !drawer && rng.chance(0.3) {
        rng.range(0.01, 0.04)
    } else {
        0.0
    };
    let (lx, lz) = (hx - inset - 0.5 * lw, hz - inset - 0.5 * lw);
    let under = h - t + 0.003;
    let (tops, feet) = corner_legs(&mut b, style, lx, lz, under, lw, lwb, splay);
    if drawer {
        let dh = rng.range(0.1, 0.16);
        b.add(cuboid_centered(
            [0.0, under - 0.5 * dh, 0.0],
            [2.0 * lx, dh, 2.0 * lz],
        ));
        let fw = 2.0 * lx - lw - 0.01;
        let zf = lz + 0.006;
        let y = under - 0.5 * dh;
        b.add(cuboid_centered([0.0, y, zf], [fw, dh - 0.015, 0.012]));
        b.add(knob([0.0, y, zf + 0.006], 0.03));
    } else if rng.chance(0.6) {
        apron(&mut b, lx, lz, under, rng.range(0.04, 0.07), 0.018);
    }
    if rng.chance(0.45) {
        let f = rng.range(0.08, 0.2) / under;
        let p0 = lerp(feet[0], tops[0], f);
        let p2 = lerp(feet[2], tops[2], f);
        b.add(cuboid_centered(
            [0.0, p0[1], 0.0],
            [p2[0] - p0[0] + 0.7 * lw, 0.018, p2[2] - p0[2] + 0.7 * lw],
        ));
    }
    b.finish()
}

/// Drafting table: a drawing board 0.9–1.5 m × 0.6–0.9 m (20–35 mm) tilted 10–35°
/// towards the user, its centre 0.9–1.0 m above the floor, with a pencil ledge along
/// the low front edge, on a pivot at the top of two A-frame trestle ends 0.55–0.8 m
/// deep (splayed wooden legs on a floor foot, or a bent steel tube on a floor bar)
/// joined by a stretcher 0.25–0.4 m up; 60 % with a foot rail at the front.
fn drafting_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let w = rng.range(0.9, 1.5);
    let d = rng.range(0.6, 0.9);
    let t = rng.range(0.02, 0.035);
    let tilt = rng.range(0.17, 0.61);
    let hc = rng.range(0.9, 1.0);
    let xs = 0.5 * w - rng.range(0.1, 0.2);
    let fd = rng.range(0.55, 0.8);
    let pivot_y = hc - 0.5 * t - rng.range(0.04, 0.06);
    let metal = rng.chance(0.35);
    let r = rng.range(0.014, 0.02);
    // Front leg z at height y (the foot rail follows it).
    let (zfoot, ztop) = (0.5 * fd - 0.03, 0.03);
    let front_z = |y: f32| zfoot + (ztop - zfoot) * (y / pivot_y).clamp(0.0, 1.0);
    for s in [-1.0f32, 1.0] {
        let x = s * xs;
        if metal {
            b.add(tube(
                &[[x, r, zfoot], [x, pivot_y, 0.0], [x, r, -zfoot]],
                r,
                10,
            ));
            b.add(cylinder(
                [x, r, -0.5 * fd - 0.02],
                [x, r, 0.5 * fd + 0.02],
                r * 1.1,
                10,
            ));
            b.add(cylinder(
                [x - 0.03, pivot_y - 0.022, 0.0],
                [x + 0.03, pivot_y - 0.022, 0.0],
                0.022,
                14,
            ));
        } else {
            for sz in [-1.0f32, 1.0] {
                b.add(slanted_prism(
                    [x, 0.0, sz * zfoot],
                    [x, pivot_y, sz * ztop],
                    0.04,
                    0.06,
                ));
            }
            b.add(cuboid_centered([x, 0.03, 0.0], [0.05, 0.06, fd]));
            let by = 0.45 * pivot_y;
            b.add(cuboid_centered(
                [x, by, 0.0],
                [0.035, 0.05, 2.0 * front_z(by)],
            ));
            b.add(cuboid_centered([x, pivot_y - 0.03, 0.0], [0.06, 0.06, 0.1]));
        }
        // Tilt knob outside the pivot.
        b.add(cylinder(
            [x + s * 0.02, pivot_y - 0.022, 0.0],
            [x + s * 0.06, pivot_y - 0.022, 0.0],
            0.018,
            12,
        ));
    }
    let sy = rng.range(0.25, 0.4);
    if metal {
        b.add(cylinder([-xs, sy, 0.0], [xs, sy, 0.0], r, 10));
    } else {
        b.add(cuboid_centered([0.0, sy, 0.0], [2.0 * xs, 0.05, 0.03]));
    }
    if rng.chance(0.6) {
        let fy = rng.range(0.15, 0.22);
        let z = if metal {
            zfoot * (1.0 - fy / pivot_y)
        } else {
            front_z(fy)
        };
        b.add(cylinder([-xs, fy, z], [xs, fy, z], 0.014, 10));
    }
    // The board with its ledge and support cleats, tilted about x (front down).
    let mut board = Builder::new();
    board.add(cuboid_centered([0.0; 3], [w, t, d]));
    board.add(cuboid_centered(
        [0.0, 0.008, 0.5 * d + 0.012],
        [0.92 * w, t + 0.035, 0.024],
    ));
    for s in [-1.0f32, 1.0] {
        board.add(cuboid_centered(
            [s * xs, -0.5 * t - 0.04, 0.0],
            [0.04, 0.08, 0.6 * d],
        ));
    }
    b.add(board.finish().rotated_x(tilt).translated([0.0, hc, 0.0]));
    b.finish()
}

/// Folding card table: a square top 0.8–0.9 m, 0.7–0.74 m high and thin (15–25 mm),
/// often with a padded inset panel; a shallow frame 40–60 mm deep under it; four thin
/// folding legs inset at the corners (round tubes Ø 20–25 mm or flat 30 × 15 mm bars),
/// each with a diagonal folding brace up to the frame.
fn card_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let s = rng.range(0.8, 0.9);
    let h = rng.range(0.7, 0.74);
    let t = rng.range(0.015, 0.025);
    let shape = if rng.chance(0.6) {
        TopShape::Rect
    } else {
        TopShape::RoundedRect(rng.range(0.01, 0.05))
    };
    add_top(
        &mut b,
        Top {
            shape,
            w: s,
            d: s,
            y: h,
            t,
        },
    );
    if rng.chance(0.65) {
        let m = rng.range(0.03, 0.06);
        b.add(cuboid_centered(
            [0.0, h + 0.002, 0.0],
            [s - 2.0 * m, 0.006, s - 2.0 * m],
        ));
    }
    let under = h - t + 0.002;
    let fh = rng.range(0.04, 0.06);
    let ft = 0.015;
    let fx = 0.5 * s - rng.range(0.01, 0.02) - 0.5 * ft;
    apron(&mut b, fx, fx, under, fh, ft);
    let tubes = rng.chance(0.6);
    let lr = rng.range(0.01, 0.0125);
    let l = fx - 0.5 * ft - 0.025;
    let brace_y = h * rng.range(0.5, 0.6);
    let reach = rng.range(0.15, 0.22);
    for (sx, sz) in [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        let (x, z) = (sx * l, sz * l);
        if tubes {
            b.add(cylinder([x, 0.0, z], [x, under, z], lr, 10));
            b.add(cylinder([x, 0.0, z], [x, 0.02, z], lr * 1.35, 10));
        } else {
            b.add(cuboid_centered([x, 0.5 * under, z], [0.03, under, 0.015]));
        }
        b.add(cylinder(
            [x, brace_y, z],
            [
                x - sx * reach,
                under - 0.5 * fh,
                sz * (fx - 0.5 * ft - 0.006),
            ],
            0.6 * lr,
            8,
        ));
    }
    b.finish()
}

/// Kitchen work table: 0.75–0.9 m high, 1.0–1.8 m × 0.6–0.95 m, a thick (35–60 mm)
/// butcher-block top on chunky square-section legs 70–100 mm (straight, tapered or
/// turned) and a deep apron 0.12–0.18 m carrying one to three drawer fronts with knobs
/// or bar pulls (on both long sides for some); 55 % with a slatted or solid potboard
/// shelf 0.1–0.2 m above the floor.
fn kitchen_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let h = rng.range(0.75, 0.9);
    let w = rng.range(1.0, 1.8);
    let d = rng.range(0.6, 0.95).min(0.85 * w);
    let t = rng.range(0.035, 0.06);
    let shape = if rng.chance(0.8) {
        TopShape::Rect
    } else {
        TopShape::RoundedRect(rng.range(0.01, 0.03))
    };
    add_top(
        &mut b,
        Top {
            shape,
            w,
            d,
            y: h,
            t,
        },
    );
    let style = *rng.pick(&[
        LegStyle::Square,
        LegStyle::Square,
        LegStyle::TaperedSquare,
        LegStyle::Turned,
    ]);
    let lw = rng.range(0.07, 0.1);
    let lwb = foot_width(rng, style, lw, 0.7, 0.85);
    let inset = rng.range(0.02, 0.06);
    let (lx, lz) = (0.5 * w - inset - 0.5 * lw, 0.5 * d - inset - 0.5 * lw);
    let under = h - t + 0.003;
    corner_legs(&mut b, style, lx, lz, under, lw, lwb, 0.0);
    let ah = rng.range(0.12, 0.18);
    let at = 0.025;
    apron(&mut b, lx, lz, under, ah, at);
    let n = if w > 1.4 {
        rng.int(2, 3)
    } else {
        rng.int(1, 2)
    } as usize;
    let zone = 2.0 * lx - lw;
    let dw = zone / n as f32 - 0.03;
    let knobs = rng.chance(0.5);
    let y = under - 0.5 * ah;
    let both = rng.chance(0.35);
    for side in [1.0f32, -1.0] {
        if side < 0.0 && !both {
            break;
        }
        for k in 0..n {
            let cx = -0.5 * zone + zone * (k as f32 + 0.5) / n as f32;
            let front = cuboid_centered([cx, y, lz + 0.5 * at + 0.008], [dw, ah - 0.03, 0.016]);
            let mut part = Builder::new();
            part.add(front);
            pull(&mut part, knobs, [cx, y, lz + 0.5 * at + 0.016], dw);
            let m = part.finish();
            b.add(if side > 0.0 { m } else { m.mirrored_z() });
        }
    }
    if rng.chance(0.55) {
        let sy = rng.range(0.1, 0.2);
        if rng.chance(0.5) {
            // Slats along x on two rails.
            for sx in [-1.0f32, 1.0] {
                b.add(cuboid_centered(
                    [sx * lx, sy - 0.03, 0.0],
                    [0.5 * lw, 0.04, 2.0 * lz],
                ));
            }
            let m = rng.int(5, 9) as usize;
            let pitch = 2.0 * lz / m as f32;
            for k in 0..m {
                let z = -lz + pitch * (k as f32 + 0.5);
                b.add(cuboid_centered(
                    [0.0, sy, z],
                    [2.0 * lx + 0.5 * lw, 0.02, pitch * 0.65],
                ));
            }
        } else {
            b.add(cuboid_centered(
                [0.0, sy, 0.0],
                [2.0 * lx + 0.8 * lw, 0.025, 2.0 * lz + 0.8 * lw],
            ));
        }
    }
    b.finish()
}

/// Pool (billiards) table: 2.3–2.8 m × 1.3–1.6 m overall (about 1.8 : 1), 0.76–0.8 m
/// to the top of the rails; a cloth bed sunk 40–55 mm inside rails 0.11–0.16 m wide
/// that drop 0.1–0.16 m over a skirt 0.18–0.3 m deep; cushion strips along the rails
/// broken by six pockets (four corners, two in the middle of the long sides) as round
/// leather cups or square cast blocks (Ø / side 0.13–0.17 m, 8–15 mm proud of the
/// rails) with drop pockets hanging 0.25 m below the rail top; massive legs: four or six
/// square posts 0.12–0.2 m on foot blocks, turned columns Ø 0.14–0.2 m, or two slab
/// pedestal ends with a floor beam joined by a heavy stretcher.
fn pool_table(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let w = rng.range(2.3, 2.8);
    let d = (w * rng.range(0.53, 0.58)).clamp(1.3, 1.6);
    let h = rng.range(0.76, 0.8);
    let rw = rng.range(0.11, 0.16);
    let rh = rng.range(0.04, 0.055);
    let bed = h - rh;
    let rail_drop = rng.range(0.1, 0.16);
    let body_h = rng.range(0.18, 0.3);
    let body_top = bed - 0.02;
    let body_bot = body_top - body_h;
    let bi = rng.range(0.0, 0.04);
    let (hw, hd) = (0.5 * w, 0.5 * d);
    b.add(cuboid(
        [-hw + bi, body_bot, -hd + bi],
        [hw - bi, body_top + 0.005, hd - bi],
    ));
    b.add(cuboid(
        [-hw + rw - 0.02, body_top, -hd + rw - 0.02],
        [hw - rw + 0.02, bed, hd - rw + 0.02],
    ));
    // Rails.
    let ry0 = bed - rail_drop;
    for s in [-1.0f32, 1.0] {
        b.add(cuboid([-hw, ry0, s * hd], [hw, h, s * (hd - rw)]));
        b.add(cuboid([s * hw, ry0, -hd + rw], [s * (hw - rw), h, hd - rw]));
    }
    // Cushions between the pockets.
    let cw = rng.range(0.035, 0.05);
    let pg = rng.range(0.1, 0.13);
    let (ix, iz) = (hw - rw, hd - rw);
    let (cy0, cy1) = (bed - 0.005, h - 0.012);
    for s in [-1.0f32, 1.0] {
        let z = s * (iz - 0.5 * cw);
        b.add(cuboid(
            [-(ix - pg), cy0, z - 0.5 * cw],
            [-0.5 * pg, cy1, z + 0.5 * cw],
        ));
        b.add(cuboid(
            [0.5 * pg, cy0, z - 0.5 * cw],
            [ix - pg, cy1, z + 0.5 * cw],
        ));
        let x = s * (ix - 0.5 * cw);
        b.add(cuboid(
            [x - 0.5 * cw, cy0, -(iz - pg)],
            [x + 0.5 * cw, cy1, iz - pg],
        ));
    }
    // Pockets: caps a little proud of the rails at the outer corners and the middle
    // of the long sides, with the cups hanging below the rails.
    let pr = rng.range(0.065, 0.085);
    let round = rng.chance(0.5);
    let mut pockets = Vec::new();
    for sx in [-1.0f32, 1.0] {
        for sz in [-1.0f32, 1.0] {
            pockets.push([sx * (hw - 0.45 * pr), sz * (hd - 0.45 * pr)]);
        }
    }
    for sz in [-1.0f32, 1.0] {
        pockets.push([0.0, sz * (hd - 0.35 * pr)]);
    }
    let cap = h + rng.range(0.008, 0.015);
    for p in pockets {
        if round {
            b.add(lathe(
                [p[0], 0.0, p[1]],
                [0.0, 1.0, 0.0],
                &[
                    [0.0, h - 0.26],
                    [0.7 * pr, h - 0.24],
                    [0.95 * pr, h - 0.16],
                    [0.9 * pr, h - 0.04],
                    [1.05 * pr, h - 0.03],
                    [1.05 * pr, cap],
                    [0.0, cap],
                ],
                16,
            ));
        } else {
            b.add(cuboid(
                [p[0] - pr, h - 0.05, p[1] - pr],
                [p[0] + pr, cap, p[1] + pr],
            ));
            b.add(cuboid_centered(
                [p[0], h - 0.15, p[1]],
                [1.5 * pr, 0.2, 1.5 * pr],
            ));
        }
    }
    // Legs.
    let under = body_bot + 0.01;
    let six = w > 2.55 && rng.chance(0.5);
    match pick_weighted(rng, &[0.35, 0.35, 0.3]) {
        0 => {
            let lw = rng.range(0.12, 0.2);
            let style = if rng.chance(0.5) {
                LegStyle::Square
            } else {
                LegStyle::TaperedSquare
            };
            let li = rng.range(0.0, 0.08);
            let (lx, lz) = (hw - bi - 0.5 * lw - li, hd - bi - 0.5 * lw - li);
            let mut xs = vec![-lx, lx];
            if six {
                xs.push(0.0);
            }
            for &x in &xs {
                for z in [-lz, lz] {
                    b.add(leg(style, [x, under, z], [x, 0.0, z], lw, 0.8 * lw));
                    b.add(cuboid_centered([x, 0.03, z], [1.2 * lw, 0.06, 1.2 * lw]));
                }
            }
        }
        1 => {
            let lr = 0.5 * rng.range(0.14, 0.2);
            let l = under;
            let profile = [
                [lr * 1.25, 0.0],
                [lr * 1.25, 0.06],
                [lr * 0.8, 0.1],
                [lr * 1.35, 0.3 * l],
                [lr * 0.75, 0.6 * l],
                [lr * 0.9, 0.85 * l],
                [lr * 1.1, 0.9 * l],
                [lr * 1.1, l],
            ];
            let (lx, lz) = (hw - bi - 1.4 * lr, hd - bi - 1.4 * lr);
            let mut xs = vec![-lx, lx];
            if six {
                xs.push(0.0);
            }
            for &x in &xs {
                for z in [-lz, lz] {
                    b.add(lathe([x, 0.0, z], [0.0, 1.0, 0.0], &profile, 16));
                }
            }
        }
        _ => {
            let xe = hw - rng.range(0.3, 0.5);
            let th = rng.range(0.12, 0.18);
            let (top_d, foot_d) = (d * rng.range(0.45, 0.6), d * rng.range(0.7, 0.8));
            let poly = [
                [0.07, -0.5 * foot_d],
                [0.07, 0.5 * foot_d],
                [under, 0.5 * top_d],
                [under, -0.5 * top_d],
            ];
            for s in [-1.0f32, 1.0] {
                b.add(extrude(
                    &poly,
                    Plane::YZ,
                    s * xe - 0.5 * th,
                    s * xe + 0.5 * th,
                ));
                b.add(cuboid_centered(
                    [s * xe, 0.04, 0.0],
                    [th + 0.06, 0.08, foot_d + 0.1],
                ));
            }
            let sy = rng.range(0.15, 0.25);
            b.add(cuboid_centered([0.0, sy, 0.0], [2.0 * xe, 0.12, 0.1]));
        }
    }
    b.finish()
}
