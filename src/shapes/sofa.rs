//! Sofas (metres, y up, seat front facing +z).
//!
//! Sub-types: standard sofas with 1–4 seat cushions (armchair-width to long sofas),
//! loveseats, L-shaped sectionals with a chaise or a corner return, Chesterfield-style
//! sofas with rolled arms and a back at arm height, armless futons / daybeds,
//! mid-century sofas on tall tapered legs with a thin frame, boxy deep-seated sofa beds
//! (a trundle mattress pulled out from under the base, or opened with the mattress
//! unfolded forward on its frame), and small settees on tall legs with thin arms and a
//! camel back. Arms are none, box, rounded, sloped or rolled; backs are solid or
//! cushioned; the base stands on legs, bun feet or a plinth; throw pillows appear at
//! random.

use std::f32::consts::PI;

use super::extra::pick_weighted;
use super::primitives::*;
use crate::mesh::Mesh;
use crate::rng::Rng;

/// Arm styles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Arm {
    None,
    Box,
    Rounded,
    Sloped,
    Rolled,
}

/// Support under the base.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Support {
    Legs(LegStyle),
    Bun,
    Plinth,
}

/// Common parameters of one sofa.
#[derive(Debug, Clone, Copy)]
struct Params {
    /// Seat cushion count along x.
    seats: usize,
    /// Width of one seat.
    seat_w: f32,
    /// Total depth (z).
    depth: f32,
    /// Height of the base bottom (leg height) and base thickness.
    leg_h: f32,
    base_h: f32,
    /// Seat cushion thickness.
    cushion_h: f32,
    /// Back thickness and height above the seat cushions.
    back_t: f32,
    back_rise: f32,
    /// Back tilt (radians).
    tilt: f32,
    /// Arm style, width and height above the seat cushions.
    arm: Arm,
    arm_w: f32,
    arm_rise: f32,
    /// Back cushions rather than a solid back.
    back_cushions: bool,
    /// Corner rounding of the upholstery.
    round: f32,
    support: Support,
}

impl Params {
    /// Height of the seat cushions' top.
    fn seat_top(&self) -> f32 {
        self.leg_h + self.base_h + self.cushion_h
    }
    /// Height of the arms' top.
    fn arm_top(&self) -> f32 {
        self.seat_top() + self.arm_rise
    }
    /// Height of the back's top.
    fn back_top(&self) -> f32 {
        self.seat_top() + self.back_rise
    }
}

fn random_params(rng: &mut Rng, seats: usize) -> Params {
    let leg_h = rng.range(0.04, 0.2);
    let base_h = rng.range(0.12, 0.25);
    let cushion_h = rng.range(0.08, 0.18);
    let arm = match pick_weighted(rng, &[0.1, 0.35, 0.25, 0.15, 0.15]) {
        0 => Arm::None,
        1 => Arm::Box,
        2 => Arm::Rounded,
        3 => Arm::Sloped,
        _ => Arm::Rolled,
    };
    let support = match pick_weighted(rng, &[0.55, 0.2, 0.25]) {
        0 => Support::Legs(*rng.pick(&[
            LegStyle::TaperedRound,
            LegStyle::TaperedSquare,
            LegStyle::Square,
            LegStyle::Round,
            LegStyle::Turned,
        ])),
        1 => Support::Bun,
        _ => Support::Plinth,
    };
    Params {
        seats,
        seat_w: rng.range(0.5, 0.72),
        depth: rng.range(0.78, 1.0),
        leg_h: if support == Support::Plinth {
            rng.range(0.02, 0.06)
        } else {
            leg_h
        },
        base_h,
        cushion_h,
        back_t: rng.range(0.14, 0.28),
        back_rise: rng.range(0.3, 0.5),
        tilt: rng.range(0.0, 0.22),
        arm,
        arm_w: rng.range(0.1, 0.26),
        arm_rise: rng.range(0.1, 0.25),
        back_cushions: rng.chance(0.6),
        round: rng.range(0.01, 0.06),
        support,
    }
}

/// Names of the structurally distinct sub-types, in [`generate_kind`] order.
pub const SUBTYPES: [&str; 8] = [
    "couch",
    "loveseat",
    "sectional",
    "chesterfield",
    "daybed",
    "mid_century",
    "sofa_bed",
    "settee",
];

/// Relative frequency of each sub-type in [`generate`].
pub(crate) const WEIGHTS: [f32; 8] = [0.3, 0.15, 0.15, 0.1, 0.1, 0.1, 0.1, 0.1];

/// Generates one sofa, its sub-type drawn from `rng` (see [`SUBTYPES`]).
pub fn generate(rng: &mut Rng) -> Mesh {
    let kind = pick_weighted(rng, &WEIGHTS);
    generate_kind(kind, rng)
}

/// Generates one sofa of sub-type `kind` (index into [`SUBTYPES`]; larger values are
/// taken modulo the count).
pub fn generate_kind(kind: usize, rng: &mut Rng) -> Mesh {
    match kind % SUBTYPES.len() {
        0 => {
            let seats = *rng.pick(&[1, 2, 3, 3, 4]);
            let p = random_params(rng, seats);
            straight(rng, p)
        }
        1 => {
            let mut p = random_params(rng, 2);
            p.seat_w = rng.range(0.55, 0.7);
            straight(rng, p)
        }
        2 => sectional(rng),
        3 => {
            let seats = rng.int(2, 3) as usize;
            let mut p = random_params(rng, seats);
            p.arm = Arm::Rolled;
            p.back_rise = p.arm_rise + rng.range(0.0, 0.05);
            p.back_cushions = false;
            p.support = Support::Bun;
            p.leg_h = rng.range(0.05, 0.1);
            straight(rng, p)
        }
        4 => {
            let seats = rng.int(2, 3) as usize;
            let mut p = random_params(rng, seats);
            p.arm = Arm::None;
            p.leg_h = rng.range(0.1, 0.25);
            p.back_rise = rng.range(0.25, 0.4);
            p.back_t = rng.range(0.08, 0.15);
            straight(rng, p)
        }
        5 => {
            let seats = rng.int(2, 3) as usize;
            let mut p = random_params(rng, seats);
            p.support = Support::Legs(LegStyle::TaperedRound);
            p.leg_h = rng.range(0.15, 0.25);
            p.base_h = rng.range(0.06, 0.1);
            p.arm_w = rng.range(0.06, 0.12);
            p.arm = *rng.pick(&[Arm::Box, Arm::Sloped, Arm::None]);
            p.round = 0.01;
            straight(rng, p)
        }
        6 => sofa_bed(rng),
        _ => settee(rng),
    }
}

/// Legs / feet / plinth under a base spanning `[x0, x1] × [z0, z1]`.
fn supports(rng: &mut Rng, b: &mut Builder, p: &Params, x0: f32, x1: f32, z0: f32, z1: f32) {
    let inset = 0.05;
    let mut xs = vec![x0 + inset, x1 - inset];
    if x1 - x0 > 1.9 {
        xs.push(0.5 * (x0 + x1));
    }
    match p.support {
        Support::Plinth => {
            b.add(cuboid(
                [x0 + 0.03, 0.0, z0 + 0.03],
                [x1 - 0.03, p.leg_h + 0.01, z1 - 0.03],
            ));
        }
        Support::Bun => {
            for &x in &xs {
                for z in [z0 + inset, z1 - inset] {
                    let r = 0.5 * p.leg_h + 0.01;
                    b.add(ellipsoid(
                        [x, 0.5 * p.leg_h + 0.005, z],
                        [0.05, r, 0.05],
                        12,
                    ));
                }
            }
        }
        Support::Legs(style) => {
            let w = rng.range(0.035, 0.06);
            let splay = if matches!(style, LegStyle::TaperedRound | LegStyle::TaperedSquare) {
                rng.range(0.0, 0.04)
            } else {
                0.0
            };
            for &x in &xs {
                for z in [z0 + inset, z1 - inset] {
                    let sx = if x < 0.5 * (x0 + x1) - 0.01 {
                        -1.0
                    } else if x > 0.5 * (x0 + x1) + 0.01 {
                        1.0
                    } else {
                        0.0
                    };
                    let sz = if z < 0.5 * (z0 + z1) { -1.0 } else { 1.0 };
                    b.add(leg(
                        style,
                        [x, p.leg_h + 0.01, z],
                        [x + sx * splay, 0.0, z + sz * splay],
                        w,
                        w * 0.6,
                    ));
                }
            }
        }
    }
}

/// One arm block at `x` (centre) spanning depth `[z0, z1]`; `outer` is +1 for the right
/// arm, −1 for the left.
fn arm(b: &mut Builder, p: &Params, x: f32, z0: f32, z1: f32, outer: f32) {
    let y0 = p.leg_h;
    let h = p.arm_top() - y0;
    let d = z1 - z0;
    let zc = 0.5 * (z0 + z1);
    match p.arm {
        Arm::None => {}
        Arm::Box => {
            b.add(rounded_box(
                [x, y0 + 0.5 * h, zc],
                [p.arm_w, h, d],
                p.round,
                2,
            ));
        }
        Arm::Rounded => {
            let r = (0.5 * p.arm_w).min(0.5 * h);
            b.add(rounded_box(
                [x, y0 + 0.5 * h, zc],
                [p.arm_w, h, d],
                r * 0.95,
                3,
            ));
        }
        Arm::Sloped => {
            // Side profile falling towards the front, extruded across the arm width.
            let front_h = p.arm_top() - sloped_arm_drop(p);
            let poly = [
                [y0, z1],
                [front_h, z1],
                [p.arm_top(), z1 - 0.35 * d],
                [p.arm_top(), z0],
                [y0, z0],
            ];
            b.add(extrude(
                &poly,
                Plane::YZ,
                x - 0.5 * p.arm_w,
                x + 0.5 * p.arm_w,
            ));
        }
        Arm::Rolled => {
            let r = 0.5 * p.arm_w + 0.03;
            let body_h = h - r;
            b.add(rounded_box(
                [x, y0 + 0.5 * body_h, zc],
                [p.arm_w, body_h, d],
                p.round,
                2,
            ));
            let cx = x + outer * 0.02;
            b.add(cylinder(
                [cx, p.arm_top() - r, z0 + 0.02],
                [cx, p.arm_top() - r, z1],
                r,
                16,
            ));
            // Scroll at the front.
            b.add(cylinder(
                [x, p.arm_top() - r, z1 - 0.01],
                [x, p.arm_top() - r, z1 + 0.025],
                r * 1.08,
                16,
            ));
        }
    }
}

/// How much lower a sloped arm is at the front.
fn sloped_arm_drop(p: &Params) -> f32 {
    0.35 * (p.arm_top() - p.leg_h - p.base_h)
}

/// The upholstered section spanning `[x0, x1]`: base, seat cushions, back.
fn section(rng: &mut Rng, b: &mut Builder, p: &Params, x0: f32, x1: f32, seats: usize) {
    let z0 = -0.5 * p.depth;
    let z1 = 0.5 * p.depth;
    let w = x1 - x0;
    let xc = 0.5 * (x0 + x1);
    b.add(rounded_box(
        [xc, p.leg_h + 0.5 * p.base_h, 0.0],
        [w, p.base_h, p.depth],
        p.round.min(0.4 * p.base_h),
        2,
    ));
    // Seat cushions.
    let seat_y = p.leg_h + p.base_h;
    let cw = w / seats as f32;
    let cd = p.depth - p.back_t + rng.range(-0.01, 0.03);
    let bulge = rng.range(0.0, 0.02);
    for s in 0..seats {
        let cx = x0 + cw * (s as f32 + 0.5);
        b.add(rounded_box(
            [cx, seat_y + 0.5 * p.cushion_h - 0.01, z1 - 0.5 * cd + bulge],
            [cw - 0.008, p.cushion_h + 0.02, cd],
            (0.4 * p.cushion_h).min(p.round + 0.02),
            2,
        ));
    }
    // Back: a frame (tilted) and optional cushions.
    let bh = p.back_top() - seat_y;
    let back = rounded_box(
        [xc, 0.5 * bh, 0.0],
        [w, bh, p.back_t],
        p.round.min(0.4 * p.back_t),
        2,
    )
    .rotated_about([xc, 0.0, 0.0], [1.0, 0.0, 0.0], -p.tilt)
    .translated([0.0, seat_y, z0 + 0.5 * p.back_t]);
    if p.back_cushions {
        let frame = rounded_box(
            [xc, 0.5 * bh * 0.75, 0.0],
            [w, bh * 0.75, p.back_t * 0.6],
            p.round.min(0.2 * p.back_t),
            2,
        )
        .rotated_about([xc, 0.0, 0.0], [1.0, 0.0, 0.0], -p.tilt)
        .translated([0.0, seat_y, z0 + 0.3 * p.back_t]);
        b.add(frame);
        let ch = bh * rng.range(0.8, 0.98);
        let ct = p.back_t * rng.range(0.6, 0.9);
        let n = if rng.chance(0.75) {
            seats
        } else {
            seats.div_ceil(2).max(1)
        };
        let bw = w / n as f32;
        for s in 0..n {
            let cx = x0 + bw * (s as f32 + 0.5);
            let c = rounded_box([cx, 0.5 * ch, 0.0], [bw - 0.01, ch, ct], 0.4 * ct, 2)
                .rotated_about([cx, 0.0, 0.0], [1.0, 0.0, 0.0], -p.tilt - 0.06)
                .translated([
                    0.0,
                    seat_y + p.cushion_h - 0.02,
                    z0 + 0.6 * p.back_t + 0.5 * ct,
                ]);
            b.add(c);
        }
    } else {
        b.add(back);
    }
}

/// Throw pillows leaning on the back at the ends of a seat run.
fn pillows(rng: &mut Rng, b: &mut Builder, p: &Params, x0: f32, x1: f32) {
    if p.seats < 2 || !rng.chance(0.3) {
        return;
    }
    let s = rng.range(0.3, 0.45);
    let y = p.leg_h + p.base_h + p.cushion_h + 0.5 * s - 0.02;
    let z = -0.5 * p.depth + p.back_t + 0.12;
    for x in [x0 + 0.5 * s + 0.03, x1 - 0.5 * s - 0.03] {
        let pl = rounded_box([0.0, 0.0, 0.0], [s, s, 0.12], 0.05, 2)
            .rotated_x(-0.3)
            .rotated_y(if x < 0.0 { 0.25 } else { -0.25 })
            .translated([x, y, z]);
        b.add(pl);
    }
}

/// A straight sofa with `p.seats` seats and its arms.
fn straight(rng: &mut Rng, p: Params) -> Mesh {
    let mut b = Builder::new();
    let inner = p.seats as f32 * p.seat_w;
    let arm_w = if p.arm == Arm::None { 0.0 } else { p.arm_w };
    let x0 = -0.5 * inner;
    let x1 = 0.5 * inner;
    section(rng, &mut b, &p, x0, x1, p.seats);
    if p.arm != Arm::None {
        arm(
            &mut b,
            &p,
            x1 + 0.5 * arm_w,
            -0.5 * p.depth,
            0.5 * p.depth,
            1.0,
        );
        arm(
            &mut b,
            &p,
            x0 - 0.5 * arm_w,
            -0.5 * p.depth,
            0.5 * p.depth,
            -1.0,
        );
    }
    pillows(rng, &mut b, &p, x0, x1);
    supports(
        rng,
        &mut b,
        &p,
        x0 - arm_w,
        x1 + arm_w,
        -0.5 * p.depth,
        0.5 * p.depth,
    );
    b.finish()
}

/// L-shaped sectional: a straight run plus a chaise (forward extension) or a corner
/// return on one side.
fn sectional(rng: &mut Rng) -> Mesh {
    let seats = rng.int(2, 3) as usize;
    let mut p = random_params(rng, seats);
    if p.arm == Arm::Rolled {
        p.arm = Arm::Box;
    }
    let mut b = Builder::new();
    let inner = p.seats as f32 * p.seat_w;
    let arm_w = if p.arm == Arm::None { 0.0 } else { p.arm_w };
    let x0 = -0.5 * inner;
    let x1 = 0.5 * inner;
    let side = if rng.chance(0.5) { 1.0f32 } else { -1.0 };
    let ext_len = rng.range(0.6, 1.4);
    let chaise_w = p.seat_w * rng.range(1.0, 1.3);
    let chaise = rng.chance(0.5);
    section(rng, &mut b, &p, x0, x1, p.seats);
    // The extension occupies x in [xe0, xe1] at the chosen end, z from the front of the
    // main run to ext_len further forward.
    let (xe0, xe1) = if side > 0.0 {
        (x1, x1 + chaise_w)
    } else {
        (x0 - chaise_w, x0)
    };
    let zf = 0.5 * p.depth;
    let seat_y = p.leg_h + p.base_h;
    // Corner piece behind the extension (continues the back).
    section(rng, &mut b, &p, xe0, xe1, 1);
    // Extension forward.
    b.add(rounded_box(
        [
            0.5 * (xe0 + xe1),
            p.leg_h + 0.5 * p.base_h,
            zf + 0.5 * ext_len,
        ],
        [xe1 - xe0, p.base_h, ext_len],
        p.round.min(0.4 * p.base_h),
        2,
    ));
    b.add(rounded_box(
        [
            0.5 * (xe0 + xe1),
            seat_y + 0.5 * p.cushion_h - 0.01,
            zf + 0.5 * ext_len - 0.01,
        ],
        [xe1 - xe0 - 0.008, p.cushion_h + 0.02, ext_len + 0.02],
        (0.4 * p.cushion_h).min(p.round + 0.02),
        2,
    ));
    if !chaise {
        // Corner return: a back along the outer side of the extension.
        let bh = p.back_top() - seat_y;
        let xb = if side > 0.0 {
            xe1 - 0.5 * p.back_t
        } else {
            xe0 + 0.5 * p.back_t
        };
        b.add(rounded_box(
            [xb, seat_y + 0.5 * bh, zf + 0.5 * ext_len - 0.5 * p.back_t],
            [p.back_t, bh, ext_len + p.depth - p.back_t],
            p.round,
            2,
        ));
    }
    // Arms: at the far end of the main run, and at the outer end of the extension.
    if p.arm != Arm::None {
        let far = if side > 0.0 {
            x0 - 0.5 * arm_w
        } else {
            x1 + 0.5 * arm_w
        };
        arm(&mut b, &p, far, -0.5 * p.depth, zf, -side);
        let xo = if side > 0.0 {
            xe1 + 0.5 * arm_w
        } else {
            xe0 - 0.5 * arm_w
        };
        arm(&mut b, &p, xo, -0.5 * p.depth, zf + ext_len, side);
    }
    let (bx0, bx1) = if side > 0.0 {
        (x0 - arm_w, x1)
    } else {
        (x0, x1 + arm_w)
    };
    supports(rng, &mut b, &p, bx0, bx1, -0.5 * p.depth, zf);
    let (ex0, ex1) = if side > 0.0 {
        (xe0, xe1 + arm_w)
    } else {
        (xe0 - arm_w, xe1)
    };
    supports(rng, &mut b, &p, ex0, ex1, -0.5 * p.depth, zf + ext_len);
    b.finish()
}

/// Sofa bed: a boxy two- or three-seat sofa (seats 0.6–0.75 m) with a deep seat
/// (0.95–1.1 m overall depth), square or slightly rounded box arms 0.15–0.25 m wide, a
/// deep base 0.2–0.28 m that houses the mechanism, on a low plinth, bun feet or short
/// legs (0.04–0.1 m). Shown as a trundle sofa bed (35 %): a second mattress 0.08–0.12
/// m thick on a low box on casters, pulled 0.35–0.9 m out from under the base; or
/// opened (65 %): seat cushions off and a mattress 0.1–0.16 m thick unfolded 0.9–1.4 m
/// beyond the front on a steel frame with U-shaped folding legs, sometimes with two
/// pillows at its head.
fn sofa_bed(rng: &mut Rng) -> Mesh {
    let seats = rng.int(2, 3) as usize;
    let mut p = random_params(rng, seats);
    p.seat_w = rng.range(0.6, 0.75);
    p.depth = rng.range(0.95, 1.1);
    p.arm = if rng.chance(0.7) {
        Arm::Box
    } else {
        Arm::Rounded
    };
    p.arm_w = rng.range(0.15, 0.25);
    p.arm_rise = rng.range(0.12, 0.2);
    p.base_h = rng.range(0.2, 0.28);
    p.round = rng.range(0.01, 0.03);
    p.tilt = rng.range(0.0, 0.12);
    p.back_rise = rng.range(0.35, 0.5);
    if p.support != Support::Plinth {
        p.leg_h = rng.range(0.04, 0.1);
    }
    if rng.chance(0.35) {
        // Trundle: a second mattress on a low box pulled out from under the base.
        let mut b = Builder::new();
        b.add(straight(rng, p));
        let hx = 0.5 * p.seats as f32 * p.seat_w - 0.03;
        let zf = 0.5 * p.depth;
        let pull = rng.range(0.35, 0.9);
        let mt = rng.range(0.08, 0.12);
        let yt = p.leg_h + p.base_h - mt - 0.01;
        b.add(cuboid([-hx, 0.03, zf - 0.2], [hx, yt, zf + pull]));
        b.add(rounded_box(
            [0.0, yt + 0.5 * mt - 0.005, zf + 0.5 * pull - 0.05],
            [2.0 * hx - 0.04, mt, pull + 0.04],
            0.3 * mt,
            2,
        ));
        b.add(bar_handle(
            [0.0, 0.5 * (0.03 + yt), zf + pull],
            0.3,
            true,
            0.025,
        ));
        for sx in [-1.0f32, 1.0] {
            b.add(cylinder(
                [sx * (hx - 0.05), 0.0, zf + pull - 0.05],
                [sx * (hx - 0.05), 0.03, zf + pull - 0.05],
                0.025,
                10,
            ));
        }
        b.finish()
    } else {
        open_sofa_bed(rng, p)
    }
}

/// The opened sofa bed of [`sofa_bed`]: base, back, arms and the unfolded mattress.
fn open_sofa_bed(rng: &mut Rng, p: Params) -> Mesh {
    let mut b = Builder::new();
    let inner = p.seats as f32 * p.seat_w;
    let (x0, x1) = (-0.5 * inner, 0.5 * inner);
    let (z0, z1) = (-0.5 * p.depth, 0.5 * p.depth);
    let seat_y = p.leg_h + p.base_h;
    b.add(rounded_box(
        [0.0, p.leg_h + 0.5 * p.base_h, 0.0],
        [inner, p.base_h, p.depth],
        p.round.min(0.4 * p.base_h),
        2,
    ));
    let bh = p.back_top() - seat_y;
    b.add(
        rounded_box(
            [0.0, 0.5 * bh, 0.0],
            [inner, bh, p.back_t],
            p.round.min(0.4 * p.back_t),
            2,
        )
        .rotated_x(-p.tilt)
        .translated([0.0, seat_y, z0 + 0.5 * p.back_t]),
    );
    arm(&mut b, &p, x1 + 0.5 * p.arm_w, z0, z1, 1.0);
    arm(&mut b, &p, x0 - 0.5 * p.arm_w, z0, z1, -1.0);
    supports(rng, &mut b, &p, x0 - p.arm_w, x1 + p.arm_w, z0, z1);
    // Mattress on its frame, from the back to beyond the front.
    let ext = rng.range(0.9, 1.4);
    let mt = rng.range(0.1, 0.16);
    let my0 = seat_y - 0.04;
    let (mz0, mz1) = (z0 + p.back_t + 0.02, z1 + ext);
    let mx = 0.5 * inner - 0.03;
    b.add(rounded_box(
        [0.0, my0 + 0.5 * mt, 0.5 * (mz0 + mz1)],
        [2.0 * mx, mt, mz1 - mz0],
        (0.4 * mt).min(0.04),
        2,
    ));
    let fr = 0.012;
    let fy = my0 - fr;
    b.add(tube_loop(
        &[
            [-mx, fy, z1 - 0.1],
            [mx, fy, z1 - 0.1],
            [mx, fy, mz1 - 0.02],
            [-mx, fy, mz1 - 0.02],
        ],
        fr,
        8,
    ));
    let lx = mx - 0.05;
    for z in [z1 + 0.45 * ext, mz1 - 0.06] {
        b.add(tube(
            &[[-lx, fy, z], [-lx, fr, z], [lx, fr, z], [lx, fy, z]],
            fr,
            8,
        ));
    }
    if rng.chance(0.5) {
        let pw = (0.45 * inner).min(0.65);
        for s in [-1.0f32, 1.0] {
            b.add(rounded_box(
                [s * 0.25 * inner, my0 + mt + 0.05, mz0 + 0.25],
                [pw, 0.12, 0.4],
                0.05,
                2,
            ));
        }
    }
    b.finish()
}

/// Settee: a small two-seat sofa 1.2–1.5 m wide and 0.6–0.78 m deep on tall legs
/// (0.22–0.37 m: turned or tapered, the rear ones raked back 2–6 cm), a slim seat (a
/// frame 0.06–0.1 m under one bench cushion or two cushions 0.05–0.09 m, its top
/// 0.42–0.48 m high), often a show-wood apron with a shaped lower edge, thin arms
/// (0.05–0.1 m: upholstered panels, some scrolled, or open wooden arms on front posts)
/// 0.15–0.22 m above the seat, and a camel back 0.35–0.5 m above the seat rising from
/// the arms to one central hump or a serpentine double hump.
fn settee(rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    let w = rng.range(1.2, 1.5);
    let d = rng.range(0.6, 0.78);
    let seat_top = rng.range(0.42, 0.48);
    let frame_h = rng.range(0.06, 0.1);
    let cush = rng.range(0.05, 0.09);
    let leg_h = seat_top - frame_h - cush;
    let arm_w = rng.range(0.05, 0.1);
    let back_t = rng.range(0.08, 0.13);
    let round = rng.range(0.008, 0.025);
    let (hw, hd) = (0.5 * w, 0.5 * d);
    b.add(rounded_box(
        [0.0, leg_h + 0.5 * frame_h, 0.0],
        [w, frame_h, d],
        round,
        2,
    ));
    if rng.chance(0.5) {
        // Show-wood apron with a shaped lower edge.
        let drop = rng.range(0.02, 0.05);
        let ax = hw - 0.04;
        let ytop = leg_h + 0.5 * frame_h;
        let mut poly = vec![[ax, ytop], [-ax, ytop]];
        for j in 0..=12 {
            let u = j as f32 / 12.0;
            poly.push([-ax + 2.0 * ax * u, leg_h + 0.005 - drop * (PI * u).sin()]);
        }
        b.add(extrude(&poly, Plane::XY, hd - 0.01, hd + 0.008));
    }
    // Seat cushions.
    let inner = w - 2.0 * arm_w;
    let cd = d - back_t - 0.02;
    let n = if rng.chance(0.65) { 1 } else { 2 };
    let cw = inner / n as f32;
    for k in 0..n {
        let cx = -0.5 * inner + cw * (k as f32 + 0.5);
        b.add(rounded_box(
            [cx, leg_h + frame_h + 0.5 * cush - 0.005, hd - 0.5 * cd],
            [cw - 0.006, cush + 0.01, cd],
            0.4 * cush,
            2,
        ));
    }
    // Camel back.
    let y_end = seat_top + rng.range(0.15, 0.22);
    let y_peak = seat_top + rng.range(0.35, 0.5);
    let serpentine = rng.chance(0.4);
    let dip = rng.range(0.25, 0.45);
    let pointed = rng.range(1.0, 2.2);
    let shape = |u: f32| -> f32 {
        if serpentine {
            (1.0 - u * u) * (1.0 - dip * (0.9 * PI * u).cos().powi(2))
        } else {
            (0.5 * PI * u).cos().max(0.0).powf(pointed)
        }
    };
    let steps = 24;
    let us: Vec<f32> = (0..=steps)
        .map(|j| 1.0 - 2.0 * j as f32 / steps as f32)
        .collect();
    let peak = us.iter().map(|&u| shape(u)).fold(1e-3, f32::max);
    let yb = leg_h + 0.5 * frame_h;
    let mut poly = vec![[hw, yb]];
    for &u in &us {
        poly.push([hw * u, y_end + (y_peak - y_end) * shape(u) / peak]);
    }
    poly.push([-hw, yb]);
    let tilt = rng.range(0.05, 0.18);
    b.add(
        extrude(&poly, Plane::XY, -0.5 * back_t, 0.5 * back_t)
            .rotated_about([0.0, yb, 0.0], [1.0, 0.0, 0.0], -tilt)
            .translated([0.0, 0.0, -hd + 0.5 * back_t]),
    );
    // Thin arms.
    let zb = -hd + 0.5 * back_t;
    if rng.chance(0.55) {
        let ah = y_end - leg_h;
        let scroll = rng.chance(0.5);
        for s in [-1.0f32, 1.0] {
            let x = s * (hw - 0.5 * arm_w);
            b.add(rounded_box(
                [x, leg_h + 0.5 * ah, 0.5 * (zb + hd)],
                [arm_w, ah, hd - zb],
                (0.45 * arm_w).min(0.03),
                2,
            ));
            if scroll {
                let r = 0.5 * arm_w + 0.015;
                b.add(cylinder(
                    [x + s * 0.01, y_end - r + 0.01, zb],
                    [x + s * 0.01, y_end - r + 0.01, hd + 0.01],
                    r,
                    16,
                ));
            }
        }
    } else {
        let post = *rng.pick(&[LegStyle::Turned, LegStyle::TaperedRound]);
        for s in [-1.0f32, 1.0] {
            let x = s * (hw - 0.03);
            b.add(rounded_box(
                [x, y_end, 0.5 * (zb + hd + 0.03)],
                [0.055, 0.035, hd + 0.03 - zb],
                0.012,
                2,
            ));
            b.add(rounded_box(
                [x, y_end + 0.025, 0.5 * (zb + hd) - 0.03],
                [0.05, 0.03, 0.6 * (hd - zb)],
                0.012,
                2,
            ));
            b.add(leg(
                post,
                [x, y_end, hd - 0.04],
                [x, leg_h + frame_h - 0.01, hd - 0.05],
                0.04,
                0.035,
            ));
        }
    }
    // Tall legs, the rear ones raked back.
    let style = *rng.pick(&[
        LegStyle::Turned,
        LegStyle::TaperedRound,
        LegStyle::TaperedSquare,
    ]);
    let lw = rng.range(0.04, 0.055);
    let rake = rng.range(0.02, 0.06);
    let mut xs = vec![-(hw - 0.06), hw - 0.06];
    if w > 1.35 && rng.chance(0.3) {
        xs.push(0.0);
    }
    for &x in &xs {
        let zf = hd - 0.06;
        b.add(leg(
            style,
            [x, leg_h + 0.01, zf],
            [x, 0.0, zf],
            lw,
            0.6 * lw,
        ));
        let zr = -hd + 0.06;
        b.add(leg(
            style,
            [x, leg_h + 0.01, zr],
            [x, 0.0, zr - rake],
            lw,
            0.6 * lw,
        ));
    }
    b.finish()
}
