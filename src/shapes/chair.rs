//! Chairs and stools (metres, y up, seat front facing +z; [`SUBTYPES`]).
//!
//! Sub-types: four-leg side / arm chairs with several back styles (solid, arched, vertical
//! slats, ladder rails, Windsor-like spindles, upholstered frame), stools (round or
//! square, three or four splayed legs, low / counter / bar height, foot rings, or a
//! pedestal), office chairs (gas column on a five-star base with casters), cantilever
//! and sled tube-frame chairs, tulip pedestal chairs with a shell back, upholstered club
//! armchairs, rocking chairs, wingback chairs, folding chairs, children's high chairs
//! with a tray, Adirondack lawn chairs, ladder-back chairs (tall rear posts carrying
//! horizontal slats) and Windsor chairs (a solid saddle seat, splayed legs and a back of
//! thin spindles under a bow or a comb rail).

use std::f32::consts::PI;

use super::extra::pick_weighted;
use super::primitives::vec3::*;
use super::primitives::*;
use crate::mesh::Mesh;
use crate::rng::Rng;

/// Seat geometry shared by the chair sub-types.
#[derive(Debug, Clone, Copy)]
struct Seat {
    /// Width (x) and depth (z).
    w: f32,
    d: f32,
    /// Height of the seat's top surface.
    top: f32,
    /// Thickness.
    t: f32,
}

/// Names of the structurally distinct sub-types, in [`generate_kind`] order.
pub const SUBTYPES: [&str; 14] = [
    "side_chair",
    "arm_chair",
    "stool",
    "office_chair",
    "cantilever",
    "tulip",
    "club_chair",
    "rocking_chair",
    "wing_chair",
    "folding_chair",
    "high_chair",
    "lawn_chair",
    "ladder_back",
    "windsor",
];

/// Relative frequency of each sub-type in [`generate`].
pub(crate) const WEIGHTS: [f32; 14] = [
    0.16, 0.1, 0.1, 0.09, 0.08, 0.07, 0.07, 0.07, 0.07, 0.07, 0.06, 0.06, 0.07, 0.07,
];

/// Generates one chair or stool, its sub-type drawn from `rng` (see [`SUBTYPES`]).
pub fn generate(rng: &mut Rng) -> Mesh {
    let kind = pick_weighted(rng, &WEIGHTS);
    generate_kind(kind, rng)
}

/// Generates one chair of sub-type `kind` (index into [`SUBTYPES`]; larger values are
/// taken modulo the count).
pub fn generate_kind(kind: usize, rng: &mut Rng) -> Mesh {
    match kind % SUBTYPES.len() {
        0 => four_leg_chair(rng, false),
        1 => four_leg_chair(rng, true),
        2 => stool(rng),
        3 => office_chair(rng),
        4 => tube_frame_chair(rng),
        5 => tulip_chair(rng),
        6 => club_chair(rng),
        7 => rocking_chair(rng),
        8 => wing_chair(rng),
        9 => folding_chair(rng),
        10 => high_chair(rng),
        11 => lawn_chair(rng),
        12 => ladder_back_chair(rng),
        _ => windsor_chair(rng),
    }
}

/// Seat slab: plain box, rounded box, or a box with a cushion on top.
fn seat_slab(rng: &mut Rng, b: &mut Builder, s: Seat) {
    let c = [0.0, s.top - 0.5 * s.t, 0.0];
    match pick_weighted(rng, &[0.45, 0.35, 0.2]) {
        0 => {
            b.add(cuboid_centered(c, [s.w, s.t, s.d]));
        }
        1 => {
            b.add(rounded_box(c, [s.w, s.t, s.d], 0.35 * s.t.min(0.04), 2));
        }
        _ => {
            let ct = rng.range(0.03, 0.07);
            let base_t = (s.t - ct * 0.6).max(0.015);
            b.add(cuboid_centered(
                [0.0, s.top - s.t + 0.5 * base_t, 0.0],
                [s.w, base_t, s.d],
            ));
            b.add(rounded_box(
                [0.0, s.top - s.t + base_t + 0.5 * ct - 0.005, 0.01],
                [s.w * 0.96, ct, s.d * 0.94],
                0.45 * ct,
                2,
            ));
        }
    }
}

/// The back in a local frame: x across, y up from the seat top (0..height), thickness
/// along z centred on z = 0.
fn back_local(rng: &mut Rng, w: f32, height: f32) -> Builder {
    let mut b = Builder::new();
    let t = rng.range(0.018, 0.035);
    let stile = rng.range(0.025, 0.045);
    let round_stiles = rng.chance(0.35);
    let gap = rng.range(0.0, 0.12); // gap between seat and the back's lower rail
    let add_stiles = |b: &mut Builder| {
        for sx in [-1.0f32, 1.0] {
            let x = sx * (0.5 * w - 0.5 * stile);
            if round_stiles {
                b.add(cylinder([x, -0.02, 0.0], [x, height, 0.0], 0.5 * stile, 10));
            } else {
                b.add(cuboid_centered(
                    [x, 0.5 * height - 0.01, 0.0],
                    [stile, height + 0.02, stile],
                ));
            }
        }
    };
    match pick_weighted(rng, &[0.2, 0.15, 0.2, 0.17, 0.14, 0.14]) {
        0 => {
            // Solid panel, plain or rounded.
            let ph = height - gap;
            if rng.chance(0.5) {
                b.add(rounded_box(
                    [0.0, gap + 0.5 * ph, 0.0],
                    [w, ph, t * 1.3],
                    0.4 * t,
                    2,
                ));
            } else {
                b.add(cuboid_centered([0.0, gap + 0.5 * ph, 0.0], [w, ph, t]));
            }
            if gap > 0.03 {
                add_stiles(&mut b);
            }
        }
        1 => {
            // Arched / shaped top panel (extruded outline).
            let ph = height - gap;
            let arch = rng.range(0.03, 0.12) * if rng.chance(0.75) { 1.0 } else { -1.0 };
            let mut poly = vec![[0.5 * w, gap], [0.5 * w, gap + ph - arch.max(0.0)]];
            let n = 10;
            for k in 1..n {
                let u = k as f32 / n as f32;
                let x = 0.5 * w - u * w;
                let y = gap + ph - arch.max(0.0) + arch * (PI * u).sin();
                poly.push([x, y]);
            }
            poly.push([-0.5 * w, gap + ph - arch.max(0.0)]);
            poly.push([-0.5 * w, gap]);
            b.add(extrude(&poly, Plane::XY, -0.5 * t, 0.5 * t));
            if gap > 0.03 {
                add_stiles(&mut b);
            }
        }
        2 => {
            // Vertical slats between a top rail and a bottom rail.
            add_stiles(&mut b);
            let rail_h = rng.range(0.04, 0.1);
            b.add(cuboid_centered(
                [0.0, height - 0.5 * rail_h, 0.0],
                [w, rail_h, t],
            ));
            let low = gap.max(0.04);
            b.add(cuboid_centered([0.0, low, 0.0], [w - stile, 0.03, t * 0.9]));
            let n = rng.int(2, 7) as usize;
            let inner = w - 2.0 * stile;
            let sw = (inner / n as f32) * rng.range(0.3, 0.6);
            for k in 0..n {
                let x = -0.5 * inner + inner * (k as f32 + 0.5) / n as f32;
                b.add(cuboid_centered(
                    [x, 0.5 * (low + height - rail_h), 0.0],
                    [sw, height - rail_h - low + 0.01, t * 0.7],
                ));
            }
        }
        3 => {
            // Ladder: horizontal rails.
            add_stiles(&mut b);
            let n = rng.int(2, 5) as usize;
            let rh = rng.range(0.03, 0.07);
            let y0 = gap.max(0.08) + 0.5 * rh;
            for k in 0..n {
                let y = if n == 1 {
                    height - 0.5 * rh
                } else {
                    y0 + (height - 0.5 * rh - y0) * k as f32 / (n - 1) as f32
                };
                b.add(cuboid_centered([0.0, y, 0.0], [w - stile, rh, t * 0.8]));
            }
        }
        4 => {
            // Spindles under a top rail (straight or bowed).
            add_stiles(&mut b);
            let rail_h = rng.range(0.04, 0.08);
            let bow = rng.range(-0.06, 0.0);
            if bow < -0.02 {
                let path: Vec<V3> = (0..=8)
                    .map(|k| {
                        let u = k as f32 / 8.0;
                        let x = -0.5 * w + w * u;
                        [x, height - 0.5 * rail_h, bow * (PI * u).sin()]
                    })
                    .collect();
                b.add(tube(&path, 0.5 * rail_h, 10));
            } else {
                b.add(cuboid_centered(
                    [0.0, height - 0.5 * rail_h, 0.0],
                    [w, rail_h, t],
                ));
            }
            let n = rng.int(3, 9) as usize;
            let r = rng.range(0.007, 0.013);
            let inner = w - 2.0 * stile;
            for k in 0..n {
                let u = (k as f32 + 0.5) / n as f32;
                let x = -0.5 * inner + inner * u;
                let z = if bow < -0.02 {
                    bow * (PI * (x / w + 0.5)).sin()
                } else {
                    0.0
                };
                b.add(cylinder(
                    [x, -0.01, 0.0],
                    [x, height - 0.3 * rail_h, z],
                    r,
                    8,
                ));
            }
        }
        _ => {
            // Upholstered: frame with a padded panel.
            add_stiles(&mut b);
            let ph = height - gap - 0.02;
            b.add(rounded_box(
                [0.0, gap + 0.5 * ph + 0.01, 0.01],
                [w - 0.4 * stile, ph, rng.range(0.05, 0.09)],
                0.02,
                2,
            ));
        }
    }
    b
}

/// Places a local back (from [`back_local`]) on the seat's rear edge, tilted back.
fn place_back(back: Builder, seat: Seat, tilt: f32, inset: f32) -> Mesh {
    back.finish()
        .rotated_x(-tilt)
        .translated([0.0, seat.top, -0.5 * seat.d + inset])
}

/// Legs under a rectangular seat; returns the leg feet and tops for stretchers.
fn four_legs(
    rng: &mut Rng,
    b: &mut Builder,
    seat: Seat,
    inset: f32,
    splay: f32,
    height_under: f32,
) -> ([V3; 4], [V3; 4], f32) {
    let style = *rng.pick(&LegStyle::ALL);
    let wt = rng.range(0.03, 0.05);
    let wb = if matches!(style, LegStyle::TaperedRound | LegStyle::TaperedSquare) {
        wt * rng.range(0.45, 0.8)
    } else {
        wt
    };
    let hx = 0.5 * seat.w - inset - 0.5 * wt;
    let hz = 0.5 * seat.d - inset - 0.5 * wt;
    let mut tops = [[0.0; 3]; 4];
    let mut feet = [[0.0; 3]; 4];
    for (k, (sx, sz)) in [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .enumerate()
    {
        tops[k] = [sx * hx, height_under, sz * hz];
        feet[k] = [sx * (hx + splay), 0.0, sz * (hz + splay)];
        b.add(leg(style, tops[k], feet[k], wt, wb));
    }
    (tops, feet, wt)
}

/// Stretchers between legs at fraction `f` of the height (box, H or none).
fn stretchers(rng: &mut Rng, b: &mut Builder, tops: [V3; 4], feet: [V3; 4], wt: f32) {
    let kind = pick_weighted(rng, &[0.45, 0.3, 0.25]);
    if kind == 0 {
        return;
    }
    let f = rng.range(0.2, 0.4);
    let p: Vec<V3> = (0..4).map(|k| lerp(feet[k], tops[k], f)).collect();
    let r = 0.5 * wt * rng.range(0.4, 0.6);
    let round = rng.chance(0.5);
    let bar = |b: &mut Builder, a: V3, c: V3| {
        if round {
            b.add(cylinder(a, c, r, 8));
        } else {
            b.add(beam(a, c, 2.0 * r, 2.0 * r, [0.0, 1.0, 0.0]));
        }
    };
    if kind == 1 {
        // Box stretchers on all four sides, front/back a little higher.
        for k in 0..4 {
            let (a, c) = (p[k], p[(k + 1) % 4]);
            let lift = if k % 2 == 0 { 0.03 } else { 0.0 };
            bar(b, add(a, [0.0, lift, 0.0]), add(c, [0.0, lift, 0.0]));
        }
    } else {
        // H: two side stretchers and a cross bar.
        bar(b, p[0], p[3]);
        bar(b, p[1], p[2]);
        bar(b, lerp(p[0], p[3], 0.5), lerp(p[1], p[2], 0.5));
    }
}

/// Side or arm chair on four legs; `arms` adds armrests.
fn four_leg_chair(rng: &mut Rng, arms: bool) -> Mesh {
    let mut b = Builder::new();
    let bar_height = rng.chance(0.12);
    let seat = Seat {
        w: rng.range(0.40, 0.52) + if arms { 0.06 } else { 0.0 },
        d: rng.range(0.40, 0.50),
        top: if bar_height {
            rng.range(0.62, 0.80)
        } else {
            rng.range(0.40, 0.49)
        },
        t: rng.range(0.025, 0.07),
    };
    seat_slab(rng, &mut b, seat);
    let splay = if rng.chance(0.3) {
        rng.range(0.01, 0.05)
    } else {
        0.0
    };
    let inset = rng.range(0.0, 0.03);
    let (tops, feet, wt) = four_legs(rng, &mut b, seat, inset, splay, seat.top - seat.t + 0.005);
    if bar_height {
        // Foot rest on bar chairs.
        let f = rng.range(0.28, 0.38);
        let p: Vec<V3> = (0..4).map(|k| lerp(feet[k], tops[k], f)).collect();
        for k in 0..4 {
            b.add(cylinder(p[k], p[(k + 1) % 4], 0.012, 8));
        }
    } else {
        stretchers(rng, &mut b, tops, feet, wt);
    }
    // Apron under the seat.
    if rng.chance(0.55) {
        let ah = rng.range(0.04, 0.09);
        let y = seat.top - seat.t - 0.5 * ah;
        let at = 0.02;
        let (hw, hd) = (
            0.5 * seat.w - inset - 0.5 * wt,
            0.5 * seat.d - inset - 0.5 * wt,
        );
        b.add(cuboid_centered([0.0, y, hd], [2.0 * hw, ah, at]));
        b.add(cuboid_centered([0.0, y, -hd], [2.0 * hw, ah, at]));
        b.add(cuboid_centered([hw, y, 0.0], [at, ah, 2.0 * hd]));
        b.add(cuboid_centered([-hw, y, 0.0], [at, ah, 2.0 * hd]));
    }
    let height = if bar_height {
        rng.range(0.3, 0.45)
    } else {
        rng.range(0.35, 0.58)
    };
    let tilt = rng.range(0.0, 0.28);
    let back_w = seat.w * rng.range(0.85, 1.0);
    let back = back_local(rng, back_w, height);
    b.add(place_back(back, seat, tilt, rng.range(0.01, 0.03)));
    if arms {
        armrests(rng, &mut b, seat, tilt);
    }
    if !bar_height && splay == 0.0 && rng.chance(0.15) {
        return rocking(rng, b, feet);
    }
    b.finish()
}

/// Turns a four-leg chair into a rocking chair: lifts it and adds two curved runners
/// through the feet.
fn rocking(rng: &mut Rng, chair: Builder, feet: [V3; 4]) -> Mesh {
    let lift = rng.range(0.04, 0.07);
    let r = rng.range(0.012, 0.02);
    let mut b = Builder::new();
    b.add(chair.finish().translated([0.0, lift, 0.0]));
    // feet: [(-x,-z), (+x,-z), (+x,+z), (-x,+z)]; runners along z through each side.
    let hz = feet[2][2];
    let k = (lift - r) / (hz * hz).max(1e-4);
    let (z_back, z_front) = (-hz - rng.range(0.12, 0.25), hz + rng.range(0.05, 0.15));
    let x = feet[2][0];
    let path: Vec<V3> = (0..=16)
        .map(|i| {
            let z = z_back + (z_front - z_back) * i as f32 / 16.0;
            [x, r + k * z * z, z]
        })
        .collect();
    b.add_mirrored_x(tube(&path, r, 10));
    b.finish()
}

/// Armrests on a chair: straight boards on posts, or bent tubes.
fn armrests(rng: &mut Rng, b: &mut Builder, seat: Seat, tilt: f32) {
    let h = rng.range(0.18, 0.27);
    let y = seat.top + h;
    let x = 0.5 * seat.w - rng.range(0.0, 0.03);
    let z_back = -0.5 * seat.d + 0.02 + h * tilt.tan();
    let z_front = 0.5 * seat.d - rng.range(0.0, 0.06);
    match pick_weighted(rng, &[0.45, 0.3, 0.25]) {
        0 => {
            let aw = rng.range(0.04, 0.08);
            let at = rng.range(0.02, 0.035);
            let over = rng.range(0.0, 0.05);
            let post = rng.range(0.025, 0.04);
            let arm = cuboid_centered(
                [x, y, 0.5 * (z_back + z_front + over)],
                [aw, at, z_front + over - z_back],
            );
            let p = cuboid_centered(
                [x, 0.5 * (seat.top - seat.t + y), z_front - 0.5 * post],
                [post, y - seat.top + seat.t, post],
            );
            b.add_mirrored_x(arm);
            b.add_mirrored_x(p);
        }
        1 => {
            // Bent round tube: from the back, forward, then down to the seat.
            let r = rng.range(0.012, 0.02);
            let rr = rng.range(0.03, 0.08);
            let mut path = vec![[x, y, z_back]];
            let n = 5;
            for k in 0..=n {
                let a = 0.5 * PI * k as f32 / n as f32;
                path.push([x, y - rr + rr * a.cos(), z_front - rr + rr * a.sin()]);
            }
            path.push([x, seat.top - seat.t * 0.5, z_front]);
            b.add_mirrored_x(tube(&path, r, 10));
        }
        _ => {
            // Solid side panel arm.
            let pt = rng.range(0.03, 0.06);
            let poly = [
                [z_front, seat.top - seat.t],
                [z_front, y],
                [z_back, y],
                [z_back, seat.top - seat.t],
            ];
            let rounded = rng.chance(0.5);
            let panel = extrude(
                &poly.map(|p| [p[1], p[0]]),
                Plane::YZ,
                x - 0.5 * pt,
                x + 0.5 * pt,
            );
            b.add_mirrored_x(panel);
            if rounded {
                b.add_mirrored_x(cylinder(
                    [x, y, z_back],
                    [x, y, z_front + 0.02],
                    0.6 * pt,
                    10,
                ));
            }
        }
    }
}

/// Backless stool: round or square seat; 3 or 4 splayed legs, or a pedestal.
fn stool(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let height = match pick_weighted(rng, &[0.35, 0.3, 0.35]) {
        0 => rng.range(0.40, 0.50),
        1 => rng.range(0.58, 0.68),
        _ => rng.range(0.70, 0.82),
    };
    let round = rng.chance(0.65);
    let t = rng.range(0.025, 0.07);
    let r = rng.range(0.16, 0.23);
    if round {
        if rng.chance(0.5) {
            b.add(cylinder([0.0, height - t, 0.0], [0.0, height, 0.0], r, 32));
        } else {
            // Dished / rounded edge via a lathe profile.
            let profile = [
                [0.0, height - t],
                [r * 0.92, height - t],
                [r, height - 0.4 * t],
                [r * 0.96, height],
                [0.0, height - 0.1 * t],
            ];
            b.add(lathe([0.0; 3], [0.0, 1.0, 0.0], &profile, 32));
        }
    } else {
        b.add(rounded_box(
            [0.0, height - 0.5 * t, 0.0],
            [2.0 * r, t, 2.0 * r * rng.range(0.8, 1.0)],
            0.3 * t,
            2,
        ));
    }
    let under = height - t + 0.005;
    if rng.chance(0.2) {
        // Pedestal with a disc base and a foot ring.
        let rb = rng.range(0.18, 0.25);
        b.add(lathe(
            [0.0; 3],
            [0.0, 1.0, 0.0],
            &[
                [0.0, 0.0],
                [rb, 0.0],
                [rb, 0.015],
                [0.05, 0.05],
                [0.0, 0.055],
            ],
            32,
        ));
        b.add(cylinder(
            [0.0, 0.03, 0.0],
            [0.0, under, 0.0],
            rng.range(0.022, 0.04),
            16,
        ));
        if height > 0.55 {
            let fy = rng.range(0.25, 0.35);
            b.add(torus(
                [0.0, fy, 0.0],
                [0.0, 1.0, 0.0],
                rng.range(0.14, 0.2),
                0.01,
                32,
            ));
            for k in 0..3 {
                let a = 2.0 * PI * k as f32 / 3.0;
                b.add(cylinder(
                    [0.0, fy, 0.0],
                    [0.16 * a.cos(), fy, 0.16 * a.sin()],
                    0.008,
                    6,
                ));
            }
        }
        return b.finish();
    }
    let n = if rng.chance(0.45) { 3 } else { 4 };
    let style = *rng.pick(&[
        LegStyle::Round,
        LegStyle::TaperedRound,
        LegStyle::Square,
        LegStyle::Turned,
    ]);
    let wt = rng.range(0.025, 0.045);
    let top_r = r * rng.range(0.55, 0.8);
    let foot_r = top_r + height * rng.range(0.08, 0.22);
    let a0 = if n == 4 { 0.25 * PI } else { 0.0 };
    let mut tops = Vec::new();
    let mut feet = Vec::new();
    for k in 0..n {
        let a = a0 + 2.0 * PI * k as f32 / n as f32;
        let (s, c) = a.sin_cos();
        let top = [top_r * s, under, top_r * c];
        let foot = [foot_r * s, 0.0, foot_r * c];
        b.add(leg(style, top, foot, wt, wt * 0.7));
        tops.push(top);
        feet.push(foot);
    }
    // Foot ring or rungs.
    let f = rng.range(0.25, 0.4);
    if rng.chance(0.5) && height > 0.55 {
        let rr = top_r + (foot_r - top_r) * (1.0 - f);
        b.add(torus([0.0, under * f, 0.0], [0.0, 1.0, 0.0], rr, 0.011, 36));
    } else if rng.chance(0.7) {
        for k in 0..n {
            let lift = if k % 2 == 0 { 0.0 } else { 0.04 };
            let a = add(lerp(feet[k], tops[k], f), [0.0, lift, 0.0]);
            let c = add(
                lerp(feet[(k + 1) % n], tops[(k + 1) % n], f),
                [0.0, lift, 0.0],
            );
            b.add(cylinder(a, c, 0.011, 8));
        }
    }
    b.finish()
}

/// Office chair: five-star base with casters, gas column, seat, back on a spine.
fn office_chair(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let arms_n = if rng.chance(0.2) { 4 } else { 5 };
    let reach = rng.range(0.27, 0.34);
    let hub_y = rng.range(0.09, 0.13);
    let caster_r = rng.range(0.025, 0.035);
    let seat = Seat {
        w: rng.range(0.44, 0.54),
        d: rng.range(0.42, 0.50),
        top: rng.range(0.44, 0.54),
        t: rng.range(0.06, 0.11),
    };
    let rounded_arms = rng.chance(0.5);
    for k in 0..arms_n {
        let a = 2.0 * PI * k as f32 / arms_n as f32 + PI / arms_n as f32;
        let (s, c) = a.sin_cos();
        let end = [reach * s, 2.0 * caster_r + 0.02, reach * c];
        let start = [0.0, hub_y, 0.0];
        if rounded_arms {
            b.add(capsule(start, end, 0.02, 8));
        } else {
            b.add(beam(start, end, 0.045, 0.035, [0.0, 1.0, 0.0]));
        }
        // Caster: wheel (sideways cylinder) under a fork.
        let wc = [reach * s, caster_r, reach * c];
        let side = [c * 0.02, 0.0, -s * 0.02];
        b.add(cylinder(sub(wc, side), add(wc, side), caster_r, 10));
        b.add(cylinder([wc[0], caster_r, wc[2]], end, 0.01, 6));
    }
    b.add(cylinder(
        [0.0, hub_y - 0.03, 0.0],
        [0.0, hub_y + 0.03, 0.0],
        0.04,
        16,
    ));
    let col_r = rng.range(0.018, 0.028);
    b.add(cylinder(
        [0.0, hub_y, 0.0],
        [0.0, seat.top - seat.t, 0.0],
        col_r,
        12,
    ));
    b.add(cylinder(
        [0.0, hub_y, 0.0],
        [0.0, hub_y + 0.15, 0.0],
        col_r * 1.6,
        12,
    ));
    // Mechanism under the seat.
    b.add(cuboid_centered(
        [0.0, seat.top - seat.t - 0.025, 0.0],
        [0.18, 0.05, 0.22],
    ));
    b.add(rounded_box(
        [0.0, seat.top - 0.5 * seat.t, 0.0],
        [seat.w, seat.t, seat.d],
        rng.range(0.02, 0.045).min(0.45 * seat.t),
        3,
    ));
    // Back.
    let tilt = rng.range(0.05, 0.3);
    let back_h = rng.range(0.35, 0.65);
    let back_w = seat.w * rng.range(0.8, 1.0);
    let back_t = rng.range(0.05, 0.09);
    let gap = rng.range(0.04, 0.12);
    let mut back = Builder::new();
    back.add(rounded_box(
        [0.0, gap + 0.5 * back_h, 0.0],
        [back_w, back_h, back_t],
        0.4 * back_t,
        3,
    ));
    if rng.chance(0.3) {
        // Headrest.
        let hh = rng.range(0.1, 0.16);
        let hy = gap + back_h + rng.range(0.04, 0.08);
        back.add(rounded_box(
            [0.0, hy + 0.5 * hh, 0.01],
            [back_w * 0.55, hh, back_t],
            0.4 * back_t,
            3,
        ));
        back.add(cuboid_centered(
            [0.0, hy - 0.02, -0.5 * back_t],
            [0.04, 0.1, 0.02],
        ));
    }
    let back_mesh = back.finish().rotated_x(-tilt).translated([
        0.0,
        seat.top,
        -0.5 * seat.d - 0.5 * back_t + 0.02,
    ]);
    b.add(back_mesh);
    // Spine from under the seat to the back.
    let spine_top = [
        0.0,
        seat.top + gap + 0.1,
        -0.5 * seat.d - 0.05 - (gap + 0.1) * tilt.tan(),
    ];
    b.add(tube(
        &[
            [0.0, seat.top - seat.t - 0.03, -0.05],
            [0.0, seat.top - seat.t - 0.03, -0.5 * seat.d - 0.04],
            spine_top,
        ],
        0.02,
        8,
    ));
    if rng.chance(0.6) {
        // T-shaped armrests.
        let ah = rng.range(0.18, 0.26);
        let x = 0.5 * seat.w + rng.range(-0.02, 0.03);
        let pad = rounded_box(
            [x, seat.top + ah, -0.02],
            [0.07, 0.03, rng.range(0.22, 0.3)],
            0.012,
            2,
        );
        let post = beam(
            [x, seat.top - seat.t * 0.5, -0.06],
            [x, seat.top + ah, -0.03],
            0.035,
            0.05,
            [0.0, 0.0, 1.0],
        );
        let bracket = cuboid_centered(
            [0.5 * (x + 0.1), seat.top - seat.t - 0.01, -0.06],
            [x - 0.1, 0.02, 0.05],
        );
        b.add_mirrored_x(pad);
        b.add_mirrored_x(post);
        b.add_mirrored_x(bracket);
    }
    b.finish()
}

/// Cantilever or sled chair from bent steel tube with board / padded seat and back.
fn tube_frame_chair(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let seat = Seat {
        w: rng.range(0.42, 0.50),
        d: rng.range(0.40, 0.48),
        top: rng.range(0.42, 0.48),
        t: rng.range(0.02, 0.06),
    };
    let r = rng.range(0.01, 0.015);
    let bend = rng.range(0.03, 0.07);
    let x = 0.5 * seat.w + r;
    let y_s = seat.top - seat.t - r;
    let tilt = rng.range(0.05, 0.25);
    let back_h = rng.range(0.3, 0.45);
    let zb = -0.5 * seat.d;
    let back_top = [x, seat.top + back_h, zb - back_h * tilt.tan()];
    let cantilever = rng.chance(0.55);
    let path: Vec<V3> = if cantilever {
        // Rear floor → front floor → up to the seat front → back along the seat → up.
        let zf = 0.5 * seat.d + rng.range(-0.02, 0.06);
        let floor_back = zb + rng.range(-0.05, 0.05);
        let mut p = vec![[x, r, floor_back]];
        p.extend(arc_corner(
            [x, r, zf],
            [0.0, 0.0, 1.0],
            [0.0, 1.0, 0.0],
            bend,
        ));
        p.extend(arc_corner(
            [x, y_s, zf],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, -1.0],
            bend,
        ));
        p.extend(arc_corner(
            [x, y_s, zb],
            [0.0, 0.0, -1.0],
            normalize(sub(back_top, [x, y_s, zb])),
            bend,
        ));
        p.push(back_top);
        p
    } else {
        // Sled: runner on the floor with uprights at front and back.
        let zf = 0.5 * seat.d - 0.03;
        let zr = zb + 0.03;
        let mut p = vec![[x, y_s, zf - 0.1]];
        p.extend(arc_corner(
            [x, y_s, zf],
            [0.0, 0.0, 1.0],
            [0.0, -1.0, 0.0],
            bend,
        ));
        p.extend(arc_corner(
            [x, r, zf],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, -1.0],
            bend,
        ));
        p.extend(arc_corner(
            [x, r, zr - 0.04],
            [0.0, 0.0, -1.0],
            normalize(sub(back_top, [x, r, zr - 0.04])),
            bend,
        ));
        p.push(back_top);
        p
    };
    b.add_mirrored_x(tube(&path, r, 10));
    // Cross tubes: at the top of the back and (cantilever) on the floor at the rear.
    b.add(cylinder(
        [-x, back_top[1], back_top[2]],
        [x, back_top[1], back_top[2]],
        r,
        10,
    ));
    if cantilever {
        b.add(cylinder([-x, r, path[0][2]], [x, r, path[0][2]], r, 10));
    }
    let cushion = rng.chance(0.5);
    let st = if cushion {
        rng.range(0.04, 0.07)
    } else {
        0.015
    };
    b.add(rounded_box(
        [0.0, seat.top - 0.5 * st, 0.0],
        [seat.w, st, seat.d],
        0.45 * st,
        2,
    ));
    let bh = back_h * rng.range(0.45, 0.8);
    let back = rounded_box(
        [0.0, back_h - 0.5 * bh, 0.0],
        [seat.w, bh, st],
        0.45 * st,
        2,
    )
    .rotated_x(-tilt)
    .translated([0.0, seat.top, zb]);
    b.add(back);
    if rng.chance(0.35) {
        // Tube armrests from the back uprights.
        let ay = seat.top + rng.range(0.18, 0.24);
        let zbk = zb - (ay - seat.top) * tilt.tan();
        let zf = 0.5 * seat.d - 0.04;
        let mut p = vec![[x, ay, zbk]];
        p.extend(arc_corner(
            [x, ay, zf],
            [0.0, 0.0, 1.0],
            [0.0, -1.0, 0.0],
            bend,
        ));
        p.push([x, y_s, zf]);
        b.add_mirrored_x(tube(&p, r, 10));
    }
    b.finish()
}

/// Points of a rounded corner at `corner` between incoming direction `din` and outgoing
/// direction `dout`, with fillet distance `d` (a quadratic Bézier, 5 points).
fn arc_corner(corner: V3, din: V3, dout: V3, d: f32) -> Vec<V3> {
    let a = add_scaled(corner, din, -d);
    let c = add_scaled(corner, dout, d);
    (0..=4)
        .map(|k| {
            let t = k as f32 / 4.0;
            let ab = lerp(a, corner, t);
            let bc = lerp(corner, c, t);
            lerp(ab, bc, t)
        })
        .collect()
}

/// Tulip chair: round disc base, flared stem, round seat and a curved shell back.
fn tulip_chair(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let seat_r = rng.range(0.22, 0.28);
    let top = rng.range(0.42, 0.48);
    let t = rng.range(0.04, 0.08);
    let base_r = rng.range(0.22, 0.3);
    b.add(lathe(
        [0.0; 3],
        [0.0, 1.0, 0.0],
        &[
            [0.0, 0.0],
            [base_r, 0.0],
            [base_r * 0.98, 0.02],
            [0.06, 0.06],
            [0.04, 0.1],
            [0.0, 0.1],
        ],
        32,
    ));
    let stem_r = rng.range(0.025, 0.05);
    b.add(lathe(
        [0.0; 3],
        [0.0, 1.0, 0.0],
        &[
            [stem_r * 1.4, 0.05],
            [stem_r, 0.2],
            [stem_r, top - t - 0.08],
            [seat_r * 0.5, top - t + 0.005],
            [0.0, top - t + 0.005],
        ],
        20,
    ));
    b.add(lathe(
        [0.0; 3],
        [0.0, 1.0, 0.0],
        &[
            [0.0, top - t],
            [seat_r, top - t],
            [seat_r * 1.02, top - 0.3 * t],
            [seat_r * 0.97, top],
            [0.0, top],
        ],
        36,
    ));
    // Shell back: a curved wall around the rear half of the seat.
    let span = rng.range(0.55, 0.85) * PI;
    let bh = rng.range(0.3, 0.45);
    let wall_t = rng.range(0.015, 0.03);
    let tilt = rng.range(0.0, 0.2);
    let wall = curved_wall(
        [0.0; 3],
        seat_r * 0.95,
        wall_t,
        PI - 0.5 * span,
        PI + 0.5 * span,
        -0.5 * t,
        bh,
        12,
    );
    b.add(
        wall.rotated_about([0.0, 0.0, -seat_r], [1.0, 0.0, 0.0], -tilt)
            .translated([0.0, top, 0.0]),
    );
    if rng.chance(0.3) {
        // Low shell armrests: a wider, lower wall.
        let arm_h = rng.range(0.14, 0.2);
        let wall = curved_wall(
            [0.0; 3],
            seat_r * 0.95,
            wall_t,
            0.35 * PI,
            1.65 * PI,
            -0.5 * t,
            arm_h,
            24,
        );
        b.add(wall.translated([0.0, top, 0.0]));
    }
    b.finish()
}

/// Upholstered club armchair: block base, thick seat and back cushions, wide arms.
fn club_chair(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let w = rng.range(0.7, 0.95);
    let d = rng.range(0.7, 0.9);
    let arm_w = rng.range(0.1, 0.2);
    let base_y = rng.range(0.06, 0.18);
    let base_h = rng.range(0.15, 0.25);
    let seat_top = base_y + base_h + rng.range(0.08, 0.15);
    let arm_top = seat_top + rng.range(0.12, 0.25);
    let back_top = seat_top + rng.range(0.3, 0.5);
    let back_t = rng.range(0.12, 0.22);
    let r = rng.range(0.02, 0.06);
    b.add(rounded_box(
        [0.0, base_y + 0.5 * base_h, 0.0],
        [w, base_h, d],
        r.min(0.5 * base_h),
        2,
    ));
    // Seat cushion.
    let inner_w = w - 2.0 * arm_w;
    let ch = seat_top - base_y - base_h;
    b.add(rounded_box(
        [0.0, base_y + base_h + 0.5 * ch - 0.005, 0.5 * back_t + 0.01],
        [inner_w, ch + 0.01, d - back_t],
        0.4 * ch,
        2,
    ));
    // Back.
    let tilt = rng.range(0.0, 0.2);
    let bh = back_top - base_y - base_h;
    let back = rounded_box([0.0, 0.5 * bh, 0.0], [w - 0.02, bh, back_t], r, 2)
        .rotated_x(-tilt)
        .translated([0.0, base_y + base_h, -0.5 * d + 0.5 * back_t]);
    b.add(back);
    if rng.chance(0.5) {
        let cush = rounded_box(
            [0.0, 0.5 * bh * 0.8, 0.0],
            [inner_w * 0.95, bh * 0.8, 0.1],
            0.04,
            2,
        )
        .rotated_x(-tilt)
        .translated([0.0, seat_top - 0.02, -0.5 * d + back_t + 0.04]);
        b.add(cush);
    }
    // Arms: box or rolled.
    let ah = arm_top - base_y - base_h;
    let x = 0.5 * w - 0.5 * arm_w;
    let rolled = rng.chance(0.4);
    b.add_mirrored_x(rounded_box(
        [x, base_y + base_h + 0.5 * ah - 0.01, 0.0],
        [arm_w, ah + 0.02, d],
        (0.5 * arm_w).min(r * 2.0),
        2,
    ));
    if rolled {
        b.add_mirrored_x(cylinder(
            [x + 0.02, arm_top, -0.5 * d + 0.05],
            [x + 0.02, arm_top, 0.5 * d],
            0.5 * arm_w + 0.02,
            16,
        ));
    }
    // Feet.
    let foot = rng.range(0.02, 0.035);
    let (hx, hz) = (0.5 * w - 0.06, 0.5 * d - 0.06);
    let style = *rng.pick(&[
        LegStyle::TaperedRound,
        LegStyle::Square,
        LegStyle::TaperedSquare,
        LegStyle::Round,
    ]);
    for (sx, sz) in [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        b.add(leg(
            style,
            [sx * hx, base_y + 0.01, sz * hz],
            [sx * hx, 0.0, sz * hz],
            2.0 * foot,
            foot,
        ));
    }
    b.finish()
}
/// Rocking chair: a four-leg chair with a tall, reclined back (0.5–0.7 m above the
/// seat), usually arms, on two curved runners.
fn rocking_chair(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let seat = Seat {
        w: rng.range(0.45, 0.58),
        d: rng.range(0.42, 0.5),
        top: rng.range(0.38, 0.45),
        t: rng.range(0.025, 0.05),
    };
    seat_slab(rng, &mut b, seat);
    let inset = rng.range(0.0, 0.02);
    let (tops, feet, wt) = four_legs(rng, &mut b, seat, inset, 0.0, seat.top - seat.t + 0.005);
    stretchers(rng, &mut b, tops, feet, wt);
    let height = rng.range(0.5, 0.7);
    let tilt = rng.range(0.15, 0.3);
    let back_w = seat.w * rng.range(0.85, 1.0);
    let back = back_local(rng, back_w, height);
    b.add(place_back(back, seat, tilt, 0.02));
    if rng.chance(0.75) {
        armrests(rng, &mut b, seat, tilt);
    }
    rocking(rng, b, feet)
}

/// Wingback armchair: an upholstered chair 1.0–1.2 m tall whose high back carries two
/// forward "wings" from the arms up to its top, on short legs.
fn wing_chair(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let w = rng.range(0.75, 0.9);
    let d = rng.range(0.75, 0.9);
    let leg_h = rng.range(0.12, 0.22);
    let base_h = rng.range(0.15, 0.22);
    let seat_top = leg_h + base_h + rng.range(0.08, 0.12);
    let arm_top = seat_top + rng.range(0.18, 0.25);
    let back_top = rng.range(1.0, 1.2);
    let back_t = rng.range(0.12, 0.18);
    let arm_w = rng.range(0.08, 0.13);
    b.add(rounded_box(
        [0.0, leg_h + 0.5 * base_h, 0.0],
        [w, base_h, d],
        0.03,
        2,
    ));
    let ch = seat_top - leg_h - base_h;
    b.add(rounded_box(
        [0.0, leg_h + base_h + 0.5 * ch - 0.005, 0.5 * back_t],
        [w - 2.0 * arm_w, ch + 0.01, d - back_t],
        0.4 * ch,
        2,
    ));
    let bh = back_top - leg_h - base_h;
    let tilt = rng.range(0.05, 0.15);
    let zb = -0.5 * d + 0.5 * back_t;
    b.add(
        rounded_box([0.0, 0.5 * bh, 0.0], [w - 0.04, bh, back_t], 0.04, 2)
            .rotated_x(-tilt)
            .translated([0.0, leg_h + base_h, zb]),
    );
    // Arms (rolled fronts) and the wings above them.
    let x = 0.5 * w - 0.5 * arm_w;
    let ah = arm_top - leg_h - base_h;
    b.add_mirrored_x(rounded_box(
        [x, leg_h + base_h + 0.5 * ah, 0.02],
        [arm_w, ah, d - 0.04],
        0.04,
        2,
    ));
    let wing_d = rng.range(0.25, 0.38);
    let wh = back_top - arm_top;
    let flare = rng.range(0.05, 0.2);
    let wing = rounded_box([0.0, 0.5 * wh, 0.5 * wing_d], [0.08, wh, wing_d], 0.035, 2)
        .rotated_y(-flare)
        .translated([0.5 * w - 0.05, arm_top - 0.03, -0.5 * d + back_t * 0.5]);
    b.add_mirrored_x(wing);
    // Short legs (often cabriole-like tapered).
    let (hx, hz) = (0.5 * w - 0.06, 0.5 * d - 0.06);
    let style = *rng.pick(&[
        LegStyle::TaperedRound,
        LegStyle::Turned,
        LegStyle::TaperedSquare,
    ]);
    for (sx, sz) in [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        b.add(leg(
            style,
            [sx * hx, leg_h + 0.01, sz * hz],
            [sx * hx, 0.0, sz * hz],
            0.05,
            0.03,
        ));
    }
    b.finish()
}

/// Folding chair (metal or wooden): the front legs run on up as the back uprights, the
/// rear legs cross them to the seat front; seat ≈ 0.44 m high, back panel at the top,
/// overall ≈ 0.8 m.
fn folding_chair(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let w = rng.range(0.38, 0.46);
    let seat_y = rng.range(0.42, 0.47);
    let top = rng.range(0.78, 0.86);
    let r = rng.range(0.01, 0.016);
    let x = 0.5 * w;
    let zf = rng.range(0.22, 0.28);
    let zb = -rng.range(0.12, 0.18);
    let zr = -rng.range(0.28, 0.34);
    for s in [-1.0f32, 1.0] {
        // Front leg + back upright, rear leg.
        b.add(cylinder([s * x, 0.0, zf], [s * x, top, zb], r, 8));
        b.add(cylinder(
            [s * (x - 2.5 * r), 0.0, zr],
            [s * (x - 2.5 * r), seat_y, 0.12],
            r,
            8,
        ));
    }
    let t = 0.02;
    let zc = 0.5 * (0.12 + zb) + 0.03;
    b.add(rounded_box(
        [0.0, seat_y, zc],
        [w - 4.0 * r, t, 0.36],
        0.008,
        1,
    ));
    // Back panel, following the uprights' slope.
    let slope = (zf - zb) / top;
    let by = top - rng.range(0.06, 0.1);
    let bz = zf - slope * by;
    b.add(
        rounded_box([0.0, 0.0, 0.0], [w, rng.range(0.1, 0.16), 0.015], 0.005, 1)
            .rotated_x(-slope.atan())
            .translated([0.0, by, bz - 0.01]),
    );
    // Cross bars between the legs.
    b.add(cylinder(
        [-x, 0.12, zf - slope * 0.12],
        [x, 0.12, zf - slope * 0.12],
        0.7 * r,
        6,
    ));
    b.add(cylinder(
        [-x + 2.5 * r, 0.1, zr + 0.05],
        [x - 2.5 * r, 0.1, zr + 0.05],
        0.7 * r,
        6,
    ));
    b.finish()
}

/// Child's high chair: a small seat 0.55–0.7 m up on four strongly splayed legs, a tall
/// back, arms carrying a tray in front and a foot rest.
fn high_chair(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let seat = Seat {
        w: rng.range(0.3, 0.38),
        d: rng.range(0.28, 0.34),
        top: rng.range(0.55, 0.7),
        t: rng.range(0.02, 0.035),
    };
    seat_slab(rng, &mut b, seat);
    let splay = rng.range(0.08, 0.13);
    let (tops, feet, _) = four_legs(rng, &mut b, seat, 0.01, splay, seat.top - seat.t + 0.005);
    // Foot rest between the front legs, a rung between the back legs.
    let f = rng.range(0.3, 0.4);
    let a = lerp(feet[3], tops[3], f);
    let c = lerp(feet[2], tops[2], f);
    b.add(beam(
        add(a, [0.0, 0.0, 0.03]),
        add(c, [0.0, 0.0, 0.03]),
        0.08,
        0.02,
        [0.0, 1.0, 0.0],
    ));
    b.add(cylinder(
        lerp(feet[0], tops[0], 0.3),
        lerp(feet[1], tops[1], 0.3),
        0.012,
        8,
    ));
    let height = rng.range(0.3, 0.42);
    let tilt = rng.range(0.05, 0.15);
    let back = back_local(rng, seat.w, height);
    b.add(place_back(back, seat, tilt, 0.01));
    // Arms and the tray.
    let ay = seat.top + rng.range(0.16, 0.22);
    let x = 0.5 * seat.w;
    for s in [-1.0f32, 1.0] {
        b.add(cuboid(
            [s * x - 0.02, ay - 0.02, -0.5 * seat.d],
            [s * x + 0.02, ay, 0.5 * seat.d + 0.05],
        ));
        b.add(cuboid(
            [s * x - 0.015, seat.top, 0.5 * seat.d - 0.02],
            [s * x + 0.015, ay, 0.5 * seat.d + 0.01],
        ));
    }
    let tw = seat.w + rng.range(0.1, 0.2);
    let td = rng.range(0.22, 0.3);
    b.add(rounded_box(
        [0.0, ay + 0.02, 0.5 * seat.d + 0.5 * td - 0.02],
        [tw, 0.03, td],
        0.012,
        1,
    ));
    b.finish()
}

/// Adirondack lawn chair: a low seat of slats sloping down to the back (front ≈ 0.38 m,
/// rear ≈ 0.28 m), a tall reclined back of fanned vertical slats with a rounded top,
/// and wide flat arms (0.12–0.16 m) on the front legs.
fn lawn_chair(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let w = rng.range(0.6, 0.72);
    let d = rng.range(0.7, 0.82);
    let yf = rng.range(0.36, 0.4);
    let yr = rng.range(0.25, 0.3);
    let zf = 0.5 * d;
    let zr = -0.5 * d + 0.1;
    let x = 0.5 * w;
    for s in [-1.0f32, 1.0] {
        // Side stringer from the front foot line down to the rear ground contact.
        b.add(beam(
            [s * x, yf - 0.05, zf],
            [s * x, 0.06, zr - 0.1],
            0.025,
            0.1,
            [0.0, 1.0, 0.0],
        ));
        // Front leg.
        b.add(cuboid(
            [s * x - 0.035, 0.0, zf - 0.12],
            [s * x + 0.035, 0.6, zf - 0.05],
        ));
    }
    // Seat slats across, sloping down to the back.
    let n = rng.int(5, 7);
    for k in 0..n {
        let t = k as f32 / (n - 1) as f32;
        let z = zf - 0.05 - t * (zf - zr - 0.1);
        let y = yf + (yr - yf) * t;
        b.add(cuboid(
            [-x + 0.01, y, z - 0.035],
            [x - 0.01, y + 0.02, z + 0.035],
        ));
    }
    // Fanned back slats, reclined 25–35°.
    let rec = rng.range(0.45, 0.6);
    let bh = rng.range(0.65, 0.8);
    let base = [0.0, yr, zr - 0.02];
    let m = rng.int(5, 7);
    let spread = w * 0.8;
    for k in 0..m {
        let t = k as f32 / (m - 1) as f32 * 2.0 - 1.0;
        let hk = bh * (1.0 - 0.12 * t * t);
        let top = [
            t * 0.5 * spread,
            yr + hk * rec.cos(),
            zr - 0.02 - hk * rec.sin(),
        ];
        let foot = [t * 0.25 * spread, base[1], base[2]];
        b.add(beam(foot, top, 0.07, 0.018, [0.0, 0.0, 1.0]));
    }
    // Two back cross rails.
    for f in [0.35f32, 0.75] {
        let y = yr + f * bh * rec.cos();
        let z = zr - 0.04 - f * bh * rec.sin();
        let hw = 0.25 * spread + f * 0.25 * spread;
        b.add(cuboid(
            [-hw, y - 0.03, z - 0.012],
            [hw, y + 0.03, z + 0.012],
        ));
    }
    // Wide flat arms from the back to past the front legs.
    let aw = rng.range(0.12, 0.16);
    let ay = 0.6;
    for s in [-1.0f32, 1.0] {
        let xc = s * (x + 0.5 * aw - 0.05);
        b.add(cuboid(
            [xc - 0.5 * aw, ay, zr - 0.1],
            [xc + 0.5 * aw, ay + 0.02, zf + 0.05],
        ));
    }
    b.finish()
}

/// A trapezoid in plan (x, z): front half width `hf` at `zf`, back half width `hb` at
/// `zb`, as a horizontal section at height `y` (4 points, consistent start and sense).
fn trapezoid_section(hf: f32, hb: f32, zf: f32, zb: f32, y: f32) -> Vec<V3> {
    vec![[-hb, y, zb], [hb, y, zb], [hf, y, zf], [-hf, y, zf]]
}

/// Ladder-back chair: two tall rear posts (0.93–1.12 m overall, 0.5–0.64 m above the
/// seat, raked back 4–10° above it, Ø 32–44 mm, with turned or ball finials) carrying
/// 3–5 horizontal slats from 0.1–0.18 m above the seat to the top (0.045–0.07 m tall
/// where they fit in 35–60 % of that height, even or graduated 20 % per slat upwards,
/// curved 1–5 cm in plan, the top one sometimes arched); a trapezoidal seat 0.43–0.48
/// m high (front 0.44–0.52 m wide, the back 80–90 % of it, 0.38–0.45 m deep), woven
/// rush (a pad 30–45 mm thick wrapping the seat rails) or a flat board on aprons;
/// turned or round front legs; double rungs at the front and the sides, one or two at
/// the back; a third of them with arms 0.2–0.25 m above the seat on the front posts
/// carried up.
fn ladder_back_chair(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let top_y = rng.range(0.43, 0.48);
    let hf = 0.5 * rng.range(0.44, 0.52);
    let hb = hf * rng.range(0.8, 0.9);
    let d = rng.range(0.38, 0.45);
    let (zf, zb) = (0.5 * d, -0.5 * d);
    let height = top_y + rng.range(0.5, 0.64);
    let rake = rng.range(0.07, 0.17);
    let pr = 0.5 * rng.range(0.032, 0.044);
    let lw = rng.range(0.034, 0.044);
    let rush = rng.chance(0.6);
    let pad_t = if rush {
        rng.range(0.03, 0.045)
    } else {
        rng.range(0.02, 0.03)
    };
    let arms = rng.chance(0.33);
    // Leg and post centres.
    let (xf, zlf) = (hf - 0.5 * lw, zf - 0.5 * lw);
    let (xr, zr) = (hb - pr, zb + pr);
    let back_splay = rng.range(0.0, 0.025);
    // Rear post z at height y: straight (slightly splayed) below the seat, raked above.
    let post_z = move |y: f32| -> f32 {
        if y <= top_y {
            zr - back_splay * (1.0 - y / top_y)
        } else {
            zr - (y - top_y) * rake.tan()
        }
    };
    let post_top = height - 0.04;
    for s in [-1.0f32, 1.0] {
        let path = [
            [s * xr, 0.0, post_z(0.0)],
            [s * xr, top_y, post_z(top_y)],
            [s * xr, post_top, post_z(post_top)],
        ];
        b.add(tube_radii(&path, &[pr * 0.9, pr, pr * 0.88], 12));
    }
    // Finials.
    let ball = rng.chance(0.4);
    for s in [-1.0f32, 1.0] {
        let c = [s * xr, post_top, post_z(post_top)];
        if ball {
            b.add(cylinder(
                add(c, [0.0, -0.01, 0.0]),
                add(c, [0.0, 0.012, 0.0]),
                pr * 0.7,
                10,
            ));
            b.add(sphere(add(c, [0.0, 0.025, 0.0]), pr * 1.15, 12));
        } else {
            let r = pr * 0.88;
            b.add(lathe(
                [c[0], 0.0, c[2]],
                [0.0, 1.0, 0.0],
                &[
                    [r, post_top - 0.005],
                    [r * 1.2, post_top + 0.006],
                    [r * 0.65, post_top + 0.014],
                    [r * 1.05, post_top + 0.026],
                    [r * 0.9, post_top + 0.034],
                    [0.0, post_top + 0.04],
                ],
                12,
            ));
        }
    }
    // Front legs (carried up as arm posts on arm chairs).
    let style = *rng.pick(&[
        LegStyle::Turned,
        LegStyle::Turned,
        LegStyle::Round,
        LegStyle::TaperedRound,
    ]);
    let arm_y = top_y + rng.range(0.2, 0.25);
    for s in [-1.0f32, 1.0] {
        b.add(leg(
            style,
            [s * xf, top_y - pad_t + 0.005, zlf],
            [s * xf, 0.0, zlf],
            lw,
            lw * 0.8,
        ));
        if arms {
            b.add(tube_radii(
                &[[s * xf, top_y - 0.02, zlf], [s * xf, arm_y, zlf]],
                &[0.45 * lw, 0.35 * lw],
                10,
            ));
        }
    }
    // Seat.
    if rush {
        // Rush pad wrapping the rails: rounded over its top edges.
        let y0 = top_y - pad_t;
        let e = 0.012;
        b.add(loft(&[
            trapezoid_section(hf + 0.004, hb + 0.004, zf + 0.004, zb - 0.004, y0),
            trapezoid_section(hf + 0.006, hb + 0.006, zf + 0.006, zb - 0.006, top_y - e),
            trapezoid_section(hf - e, hb - e, zf - e, zb + e, top_y),
        ]));
    } else {
        let o = rng.range(0.005, 0.02);
        b.add(loft(&[
            trapezoid_section(hf + o, hb + o * 0.5, zf + o, zb - 0.005, top_y - pad_t),
            trapezoid_section(hf + o, hb + o * 0.5, zf + o, zb - 0.005, top_y),
        ]));
        // Aprons under the board.
        let ah = rng.range(0.04, 0.06);
        let y = top_y - pad_t - 0.5 * ah + 0.002;
        let ya = [0.0, y, 0.0];
        b.add(beam(
            add(ya, [-xf, 0.0, zlf]),
            add(ya, [xf, 0.0, zlf]),
            0.018,
            ah,
            [0.0, 1.0, 0.0],
        ));
        b.add(beam(
            add(ya, [-xr, 0.0, zr]),
            add(ya, [xr, 0.0, zr]),
            0.018,
            ah,
            [0.0, 1.0, 0.0],
        ));
        for s in [-1.0f32, 1.0] {
            b.add(beam(
                [s * xf, y, zlf],
                [s * xr, y, post_z(y)],
                0.018,
                ah,
                [0.0, 1.0, 0.0],
            ));
        }
    }
    // Rungs: double at the front and the sides, one or two at the back.
    let rr = rng.range(0.009, 0.012);
    let y1 = rng.range(0.1, 0.16);
    let y2 = y1 + rng.range(0.1, 0.14);
    for (k, y) in [y1, y2].into_iter().enumerate() {
        let yf = y + 0.03;
        b.add(cylinder([-xf, yf, zlf], [xf, yf, zlf], rr, 8));
        for s in [-1.0f32, 1.0] {
            b.add(cylinder([s * xf, y, zlf], [s * xr, y, post_z(y)], rr, 8));
        }
        if k == 0 || rng.chance(0.5) {
            b.add(cylinder([-xr, yf, post_z(yf)], [xr, yf, post_z(yf)], rr, 8));
        }
    }
    // Slats between the rear posts.
    let n = rng.int(3, 5) as usize;
    let lo = top_y + rng.range(0.1, 0.18);
    let hi = post_top - rng.range(0.01, 0.04);
    let graduated = rng.chance(0.5);
    let factor = |k: usize| if graduated { 1.0 + 0.2 * k as f32 } else { 1.0 };
    let sum: f32 = (0..n).map(factor).sum();
    // Slats fill 35–60 % of the slatted height.
    let sh0 = rng
        .range(0.045, 0.07)
        .min(rng.range(0.35, 0.6) * (hi - lo) / sum);
    let heights: Vec<f32> = (0..n).map(|k| sh0 * factor(k)).collect();
    let total: f32 = heights.iter().sum();
    let gap = ((hi - lo - total) / (n as f32 - 1.0)).max(0.02);
    let st = rng.range(0.012, 0.018);
    let radius = rng.range(0.5, 1.2);
    let alpha = (xr / radius).min(0.95).asin();
    let arched = rng.chance(0.4);
    let mut y = lo;
    for (k, &sh) in heights.iter().enumerate() {
        let yc = y + 0.5 * sh;
        let zp = post_z(yc);
        if arched && k + 1 == n {
            let arch = rng.range(0.02, 0.05);
            let mut poly = vec![[-xr, y], [xr, y]];
            for j in 0..=10 {
                let u = j as f32 / 10.0;
                poly.push([xr - 2.0 * xr * u, y + sh + arch * (PI * u).sin()]);
            }
            b.add(extrude(&poly, Plane::XY, zp - 0.5 * st, zp + 0.5 * st));
        } else {
            let cz = zp + radius * alpha.cos();
            b.add(curved_wall(
                [0.0, 0.0, cz],
                radius,
                st,
                PI - alpha,
                PI + alpha,
                y,
                y + sh,
                10,
            ));
        }
        y += sh + gap;
    }
    if arms {
        let aw = rng.range(0.045, 0.06);
        for s in [-1.0f32, 1.0] {
            b.add(beam(
                [s * xr, arm_y, post_z(arm_y)],
                [s * xf, arm_y, zlf + 0.05],
                aw,
                0.022,
                [0.0, 1.0, 0.0],
            ));
        }
    }
    b.finish()
}

/// Horizontal section of a Windsor seat at height `y`: a superellipse of half width `a`
/// and half depth `c` (exponent `e`), widened towards the back by `k`, shrunk by `inset`.
fn windsor_outline(a: f32, c: f32, e: f32, k: f32, inset: f32, y: f32) -> Vec<V3> {
    let n = 32;
    let (a, c) = ((a - inset).max(0.05), (c - inset).max(0.05));
    (0..n)
        .map(|i| {
            let t = std::f32::consts::TAU * i as f32 / n as f32;
            let (st, ct) = t.sin_cos();
            let x = a * ct.signum() * ct.abs().powf(2.0 / e);
            let z = c * st.signum() * st.abs().powf(2.0 / e);
            [x * (1.0 - k * z / c), y, z]
        })
        .collect()
}

/// Windsor chair: a solid saddle seat 0.04–0.055 m thick with chamfered edges, its top
/// 0.43–0.47 m high, 0.42–0.5 m wide and 0.38–0.46 m deep (shield-shaped, wider at the
/// back); four turned or tapered legs (Ø 40–50 mm) socketed into its underside and
/// splayed 0.05–0.1 m outwards, joined by an H (or box) stretcher; a back of thin
/// tapering spindles (Ø 11–17 mm) raked 6–14°: 5–9 under a hooped bow 0.42–0.6 m above
/// the seat (bow-back), or 7–11 fanning out to a comb rail curved in plan 0.45–0.62 m
/// above it (comb-back); 40 % with an arm bow 0.2–0.26 m above the seat, wrapped around
/// the back on two arm stumps.
fn windsor_chair(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let top = rng.range(0.43, 0.47);
    let t = rng.range(0.04, 0.055);
    let a = 0.5 * rng.range(0.42, 0.5);
    let c = 0.5 * rng.range(0.38, 0.46);
    let e = rng.range(2.3, 3.2);
    let k = rng.range(0.0, 0.12);
    b.add(loft(&[
        windsor_outline(a, c, e, k, 0.03, top - t),
        windsor_outline(a, c, e, k, 0.0, top - 0.4 * t),
        windsor_outline(a, c, e, k, 0.01, top),
    ]));
    // Legs into the underside.
    let style = *rng.pick(&[LegStyle::Turned, LegStyle::Turned, LegStyle::TaperedRound]);
    let lw = rng.range(0.04, 0.05);
    let splay = rng.range(0.05, 0.1);
    let rake = rng.range(0.03, 0.07);
    let (lx, lzf, lzb) = (a * rng.range(0.5, 0.62), c * 0.5, -c * 0.45);
    let under = top - t + 0.012;
    let mut tops = [[0.0f32; 3]; 4];
    let mut feet = [[0.0f32; 3]; 4];
    for (i, (sx, front)) in [(-1.0f32, false), (1.0, false), (1.0, true), (-1.0, true)]
        .into_iter()
        .enumerate()
    {
        let (z, dz) = if front {
            (lzf, rake)
        } else {
            (lzb, -rake - 0.02)
        };
        tops[i] = [sx * lx, under, z];
        feet[i] = [sx * (lx + splay), 0.0, z + dz];
        b.add(leg(style, tops[i], feet[i], lw, lw * 0.65));
    }
    let sr = rng.range(0.011, 0.014);
    let f = rng.range(0.33, 0.45);
    let p: Vec<V3> = (0..4).map(|i| lerp(feet[i], tops[i], f)).collect();
    if rng.chance(0.75) {
        // H stretcher.
        b.add(frustum(p[0], lerp(p[0], p[3], 0.5), sr, sr * 1.2, 8));
        b.add(frustum(lerp(p[0], p[3], 0.5), p[3], sr * 1.2, sr, 8));
        b.add(frustum(p[1], lerp(p[1], p[2], 0.5), sr, sr * 1.2, 8));
        b.add(frustum(lerp(p[1], p[2], 0.5), p[2], sr * 1.2, sr, 8));
        b.add(cylinder(
            lerp(p[0], p[3], 0.5),
            lerp(p[1], p[2], 0.5),
            sr,
            8,
        ));
    } else {
        for i in 0..4 {
            let lift = if i % 2 == 0 { 0.025 } else { 0.0 };
            b.add(cylinder(
                add(p[i], [0.0, lift, 0.0]),
                add(p[(i + 1) % 4], [0.0, lift, 0.0]),
                sr,
                8,
            ));
        }
    }
    // The spindle line along the back of the seat.
    let (ra, rc) = (a * 0.85, c * 0.72);
    let zline = move |x: f32| -> f32 {
        let u = (x / ra).clamp(-0.98, 0.98);
        -rc * (1.0 - u * u).sqrt()
    };
    let back_rake = rng.range(0.1, 0.24);
    let tan = back_rake.tan();
    let spr = rng.range(0.0055, 0.0085);
    let base_y = top - 0.015;
    let bow_back = rng.chance(0.55);
    if bow_back {
        let ab = a * rng.range(0.68, 0.8);
        let hb = rng.range(0.42, 0.6);
        let balloon = rng.range(0.0, 0.25);
        let bow = move |th: f32| -> V3 {
            let x = ab * th.sin() * (1.0 + balloon * th.cos());
            let y = top + hb * th.cos();
            [x, y, zline(x) - (y - top) * tan]
        };
        let steps = 24;
        let mut path = vec![add(bow(-0.5 * PI), [0.0, -0.025, 0.0])];
        for i in 0..=steps {
            path.push(bow(-0.5 * PI + PI * i as f32 / steps as f32));
        }
        path.push(add(bow(0.5 * PI), [0.0, -0.025, 0.0]));
        b.add(tube(&path, rng.range(0.013, 0.018), 10));
        let n = rng.int(5, 9) as usize;
        let thm = rng.range(0.62, 0.78) * 0.5 * PI;
        for i in 0..n {
            let th = -thm + 2.0 * thm * i as f32 / (n - 1) as f32;
            let tp = add(bow(th), [0.0, 0.01, 0.0]);
            let bx = tp[0] * 0.85;
            b.add(frustum(
                [bx, base_y, zline(bx)],
                tp,
                spr * 1.2,
                spr * 0.85,
                8,
            ));
        }
    } else {
        let hc = rng.range(0.45, 0.62);
        let n = rng.int(7, 11) as usize;
        let base_half = a * rng.range(0.5, 0.65);
        let fan = rng.range(1.1, 1.45);
        let rr = rng.range(0.4, 0.8);
        let zmid = zline(0.0) - hc * tan;
        let zc = zmid + rr;
        let comb_z = move |x: f32| zc - (rr * rr - x * x).max(0.0).sqrt();
        let ch = rng.range(0.06, 0.1);
        let yc = top + hc;
        for i in 0..n {
            let u = -1.0 + 2.0 * i as f32 / (n - 1) as f32;
            let bx = u * base_half;
            let tx = bx * fan;
            b.add(frustum(
                [bx, base_y, zline(bx)],
                [tx, yc + 0.3 * ch, comb_z(tx)],
                spr * 1.2,
                spr * 0.85,
                8,
            ));
        }
        let half = base_half * fan + rng.range(0.04, 0.09);
        let beta = (half / rr).min(0.95).asin();
        b.add(curved_wall(
            [0.0, 0.0, zc],
            rr,
            rng.range(0.022, 0.03),
            PI - beta,
            PI + beta,
            yc,
            yc + ch,
            14,
        ));
    }
    if rng.chance(0.4) {
        // Arm bow wrapped around the back, on two arm stumps.
        let ya = top + rng.range(0.2, 0.26);
        let rx = a * rng.range(0.95, 1.05);
        let rz = -zline(0.0) + (ya - top) * tan + 0.005;
        let zfront = c * rng.range(0.3, 0.5);
        let mut path = vec![[-rx, ya, zfront + 0.04]];
        let steps = 16;
        for i in 0..=steps {
            let psi = -0.5 * PI + PI * i as f32 / steps as f32;
            path.push([rx * psi.sin(), ya, -rz * psi.cos()]);
        }
        path.push([rx, ya, zfront + 0.04]);
        b.add(tube(&path, rng.range(0.012, 0.016), 10));
        for s in [-1.0f32, 1.0] {
            b.add(leg(
                LegStyle::TaperedRound,
                [s * rx, ya + 0.005, zfront],
                [s * a * 0.8, top - 0.012, zfront - 0.02],
                0.026,
                0.034,
            ));
        }
    }
    b.finish()
}
