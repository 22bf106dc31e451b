//! Cars and other road vehicles ([`SUBTYPES`]): sedans, coupés, convertibles and
//! roadsters, hatchbacks, estates, SUVs, open jeeps, pickups with open beds, minivans,
//! vans, stretch limousines, sports cars, closed race cars with wings, open-wheel
//! single-seaters, stock cars, hot rods, dune buggies, taxis and police cars (roof
//! parts), buses and trucks (box, tanker, flatbed). Each sub-type's dimensions are drawn
//! from real ranges documented at its generator.
//!
//! Built in metres, wheels on y = 0, front towards +z. A body is one loft of
//! cross-sections along z: a rounded lower body up to the belt line with notched wheel
//! wells (so the wheels sit in proper arches), and a narrower greenhouse (windscreen,
//! roof, rear window) on top whose height follows a side profile.

use super::extra::{pick_weighted, plate};
use super::primitives::{self as p, Builder, V3, vec3::*};
use crate::mesh::Mesh;
use crate::rng::Rng;
use std::f32::consts::PI;

const SEG: usize = 24;

/// Names of the structurally distinct sub-types, in [`generate_kind`] order.
pub const SUBTYPES: [&str; 21] = [
    "sedan",
    "coupe",
    "convertible",
    "hatchback",
    "estate",
    "suv",
    "jeep",
    "pickup",
    "minivan",
    "van",
    "limousine",
    "sports_car",
    "race_car",
    "open_wheel",
    "stock_car",
    "hot_rod",
    "buggy",
    "taxi",
    "police",
    "bus",
    "truck",
];

/// Relative frequency of each sub-type in [`generate`]: balanced, everyday cars
/// (sedan, hatchback, SUV) a little more often than the rarer body styles.
pub(crate) const WEIGHTS: [f32; 21] = [
    1.5, 1.0, 1.0, 1.3, 1.0, 1.3, 1.0, 1.0, 1.0, 1.0, 0.8, 1.0, 0.9, 0.9, 0.8, 0.8, 0.8, 0.8, 0.8,
    1.0, 1.0,
];

/// Generates one vehicle in world units (metres, y up, front +z), its sub-type drawn
/// from `rng` (see [`SUBTYPES`]).
pub fn generate(rng: &mut Rng) -> Mesh {
    let kind = pick_weighted(rng, &WEIGHTS);
    generate_kind(kind, rng)
}

/// Generates one vehicle of sub-type `kind` (index into [`SUBTYPES`]; larger values
/// are taken modulo the count) with continuous parameters drawn from `rng`.
pub fn generate_kind(kind: usize, rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    match kind % SUBTYPES.len() {
        0 => sedan(rng, &mut b),
        1 => coupe(rng, &mut b),
        2 => convertible(rng, &mut b),
        3 => hatchback(rng, &mut b),
        4 => estate(rng, &mut b),
        5 => suv(rng, &mut b),
        6 => jeep(rng, &mut b),
        7 => pickup(rng, &mut b),
        8 => minivan(rng, &mut b),
        9 => van(rng, &mut b),
        10 => limousine(rng, &mut b),
        11 => sports_car(rng, &mut b),
        12 => race_car(rng, &mut b),
        13 => open_wheel(rng, &mut b),
        14 => stock_car(rng, &mut b),
        15 => hot_rod(rng, &mut b),
        16 => buggy(rng, &mut b),
        17 => taxi(rng, &mut b),
        18 => police(rng, &mut b),
        19 => bus(rng, &mut b),
        _ => truck(rng, &mut b),
    }
    b.finish()
}

/// The greenhouse (cabin glass and roof) side profile, in body fractions `u`
/// (0 = rear end, 1 = front end).
#[derive(Debug, Clone, Copy)]
struct Greenhouse {
    /// Where the rear window meets the lower body.
    rear_base: f32,
    /// Where the roof begins at the back.
    roof_rear: f32,
    /// Where the roof ends at the front.
    roof_front: f32,
    /// Where the windscreen meets the hood.
    front_base: f32,
    /// Roof height (m).
    roof: f32,
    /// Exponent of the rear window curve (< 1 convex fastback, 1 straight).
    rear_curve: f32,
}

/// A vehicle body: a loft along z.
#[derive(Debug, Clone)]
struct Body {
    /// Length (z from −len/2 to len/2).
    len: f32,
    /// Half width.
    hw: f32,
    /// Height of the underside.
    clearance: f32,
    /// Top of the lower body (hood, belt, deck) as `(u, y)` points, sorted by `u`.
    lower: Vec<[f32; 2]>,
    /// Extra height of the underside at the rear and front ends (overhang angles).
    bottom_rise: [f32; 2],
    greenhouse: Option<Greenhouse>,
    /// Roof half width / half width.
    tumble: f32,
    /// Wheel `(z, radius)`; arches are cut around each.
    wheels: Vec<(f32, f32)>,
    /// Tyre width.
    wheel_w: f32,
    /// Half width at the ends / `hw` (plan-view rounding).
    plan_taper: f32,
    /// Shoulder rounding radius.
    corner: f32,
    /// The portion `[u0, u1]` of the length the loft covers.
    span: [f32; 2],
}

fn interp(points: &[[f32; 2]], u: f32) -> f32 {
    if points.is_empty() {
        return 0.0;
    }
    if u <= points[0][0] {
        return points[0][1];
    }
    for w in points.windows(2) {
        if u <= w[1][0] {
            let t = (u - w[0][0]) / (w[1][0] - w[0][0]).max(1e-6);
            // Smooth (cosine) blend between control heights.
            let s = 0.5 - 0.5 * (PI * t).cos();
            return w[0][1] + (w[1][1] - w[0][1]) * s;
        }
    }
    points[points.len() - 1][1]
}

impl Body {
    fn z(&self, u: f32) -> f32 {
        -0.5 * self.len + u * self.len
    }

    fn u(&self, z: f32) -> f32 {
        (z + 0.5 * self.len) / self.len
    }

    fn lower_top(&self, u: f32) -> f32 {
        interp(&self.lower, u)
    }

    fn glass_height(&self, u: f32) -> f32 {
        let Some(g) = self.greenhouse else { return 0.0 };
        let full = |u: f32| (g.roof - self.lower_top(u)).max(0.0);
        if u <= g.rear_base || u >= g.front_base {
            0.0
        } else if u < g.roof_rear {
            let t = (u - g.rear_base) / (g.roof_rear - g.rear_base).max(1e-6);
            full(u) * t.powf(g.rear_curve)
        } else if u <= g.roof_front {
            full(u)
        } else {
            let t = (g.front_base - u) / (g.front_base - g.roof_front).max(1e-6);
            full(u) * t.powf(0.85)
        }
    }

    /// Height of the top surface at `u` (roof where there is glass).
    fn top(&self, u: f32) -> f32 {
        self.lower_top(u) + self.glass_height(u)
    }

    fn half_width(&self, u: f32) -> f32 {
        let e = (2.0 * u - 1.0).abs();
        self.hw * (1.0 - (1.0 - self.plan_taper) * e.powi(6))
    }

    fn bottom(&self, u: f32) -> f32 {
        let r = self.bottom_rise;
        let rear = (1.0 - u / 0.12).clamp(0.0, 1.0);
        let front = ((u - 0.88) / 0.12).clamp(0.0, 1.0);
        self.clearance + r[0] * rear * rear + r[1] * front * front
    }

    /// Cross-section at `u`; `arch` is the wheel-well top height when the station lies
    /// over a wheel.
    fn section(&self, u: f32, arch: Option<f32>) -> Vec<V3> {
        let z = self.z(u);
        let w = self.half_width(u);
        let yb = self.bottom(u);
        let yt = self.lower_top(u).max(yb + 0.1);
        let gh = self.glass_height(u);
        let yr = yt + gh;
        let rb = self.corner.min(0.4 * (yt - yb)).min(0.3 * w);
        let sr = (0.4 * rb).min(0.3 * (yt - yb));
        let wg = 0.97 * (w - rb);
        let wt = (self.tumble * w).min(0.97 * wg);
        let rx = (0.12 * w).min(0.5 * wt);
        let ry = rx.min(0.5 * gh);
        let mut half: Vec<[f32; 2]> = Vec::with_capacity(10);
        half.push([wt - rx, yr]);
        half.push([wt - 0.29 * rx, yr - 0.29 * ry]);
        half.push([wt, yr - ry]);
        half.push([wg, yt]);
        half.push([w - 0.3 * rb, yt - 0.3 * rb]);
        half.push([w, yt - rb]);
        match arch {
            Some(ya) => {
                let win = w - self.wheel_w - 0.05 * self.hw;
                let ya = ya.clamp(yb + sr, yt - rb - 0.01);
                half.push([w, ya]);
                half.push([win, ya]);
                half.push([win, yb]);
            }
            None => {
                half.push([w, yb + sr]);
                half.push([w - 0.3 * sr, yb + 0.3 * sr]);
                half.push([w - sr, yb]);
            }
        }
        let mut sec = Vec::with_capacity(2 * half.len() + 2);
        sec.push([0.0, yr, z]);
        for q in &half {
            sec.push([q[0], q[1], z]);
        }
        sec.push([0.0, yb, z]);
        for q in half.iter().rev() {
            sec.push([-q[0], q[1], z]);
        }
        sec
    }

    fn mesh(&self, stations: usize) -> Mesh {
        let [u0, u1] = self.span;
        // (u, arch) stations: a uniform grid plus arch outlines with both sides of
        // every arch edge.
        let mut st: Vec<(f32, Option<f32>)> = Vec::new();
        for k in 0..=stations {
            let t = k as f32 / stations as f32;
            let u = u0 + (u1 - u0) * t;
            st.push((u, None));
        }
        for &(zw, r) in &self.wheels {
            let ra = 1.12 * r;
            for k in 0..=10 {
                let a = PI * k as f32 / 10.0;
                let eps = if k == 0 {
                    -1e-3
                } else if k == 10 {
                    1e-3
                } else {
                    0.0
                };
                let z = zw + ra * (a.cos() + if k == 0 { eps } else { -eps });
                st.push((self.u(z), None));
            }
            for s in [-1.0f32, 1.0] {
                st.push((self.u(zw + s * ra * 1.002), None));
            }
        }
        st.retain(|(u, _)| *u >= u0 && *u <= u1);
        st.sort_by(|a, b| a.0.total_cmp(&b.0));
        st.dedup_by(|a, b| (a.0 - b.0).abs() < 2e-4);
        let sections: Vec<Vec<V3>> = st
            .iter()
            .map(|&(u, _)| {
                let z = self.z(u);
                let arch = self.wheels.iter().find_map(|&(zw, r)| {
                    let ra = 1.12 * r;
                    let dz = z - zw;
                    if dz.abs() < ra {
                        Some(r + (ra * ra - dz * dz).sqrt())
                    } else {
                        None
                    }
                });
                self.section(u, arch)
            })
            .collect();
        p::loft(&sections)
    }
}

/// A wheel (tyre with a dished rim) on an axle along x, centred at `c`.
fn wheel(c: V3, r: f32, w: f32, outward: f32) -> Mesh {
    let ri = 0.62 * r;
    let h = 0.5 * w;
    let k = 0.25 * w.min(r - ri);
    // Tyre cross-section: rounded rectangle (radius, axial) loop.
    let tyre = [
        [ri, -h],
        [r - k, -h],
        [r, -h + k],
        [r, h - k],
        [r - k, h],
        [ri, h],
    ];
    let axis = [1.0, 0.0, 0.0];
    let mut b = Builder::new();
    b.add(p::lathe_loop(c, axis, &tyre, SEG));
    // Rim disc, recessed on the outer side, and a hub cap.
    let o = outward.signum();
    b.add(p::cylinder(
        add(c, [-0.45 * w, 0.0, 0.0]),
        add(c, [0.45 * w, 0.0, 0.0]),
        ri * 1.01,
        SEG,
    ));
    b.add(p::cylinder(
        add(c, [o * 0.3 * w, 0.0, 0.0]),
        add(c, [o * 0.52 * w, 0.0, 0.0]),
        0.25 * r,
        12,
    ));
    b.finish()
}

/// Wheels of a body at its arches; `dual` doubles the rear wheels' width.
fn add_wheels(b: &mut Builder, body: &Body, dual_rear: bool) {
    for (i, &(z, r)) in body.wheels.iter().enumerate() {
        let rear = i > 0 && z < 0.0;
        let w = if dual_rear && rear {
            body.wheel_w * 1.6
        } else {
            body.wheel_w
        };
        let x = body.half_width(body.u(z)) - 0.5 * w - 0.02 * body.hw;
        let x = x.max(0.5 * w);
        for s in [-1.0f32, 1.0] {
            b.add(wheel([s * x, r, z], r, w * 0.95, s));
        }
    }
}

/// Side mirrors at the windscreen base.
fn add_mirrors(b: &mut Builder, body: &Body, u: f32) {
    let z = body.z(u);
    let y = body.lower_top(u) + 0.03;
    let w = body.half_width(u);
    let m = p::rounded_box([w + 0.02, y, z], [0.2, 0.1, 0.07], 0.02, 1);
    b.add_mirrored_x(m);
}

/// Bumpers at both ends.
fn add_bumpers(rng: &mut Rng, b: &mut Builder, body: &Body) {
    let h = rng.range(0.1, 0.18);
    for (u, s) in [(0.0f32, -1.0f32), (1.0, 1.0)] {
        let y = body.bottom(u) + rng.range(0.05, 0.15);
        let z = body.z(u) + s * 0.02;
        let w = 2.0 * body.half_width(u) * 0.98;
        b.add(p::rounded_box([0.0, y + 0.5 * h, z], [w, h, 0.14], 0.04, 2));
    }
}

/// A rear spoiler on two struts at `u`.
fn add_spoiler(rng: &mut Rng, b: &mut Builder, body: &Body, u: f32) {
    let z = body.z(u);
    let y0 = body.top(u);
    let h = rng.range(0.08, 0.25);
    let w = body.half_width(u) * rng.range(0.75, 0.95);
    for s in [-1.0f32, 1.0] {
        b.add(p::beam(
            [s * 0.6 * w, y0 - 0.02, z],
            [s * 0.6 * w, y0 + h, z - 0.05],
            0.04,
            0.1,
            [0.0, 0.0, 1.0],
        ));
    }
    let c = rng.range(0.2, 0.35);
    let wing = p::oriented_box(
        [0.0, y0 + h, z - 0.08],
        [w, 0.015, 0.5 * c],
        [
            [1.0, 0.0, 0.0],
            normalize([0.0, 1.0, 0.2]),
            normalize([0.0, -0.2, 1.0]),
        ],
    );
    b.add(wing);
    b.add_mirrored_x(p::cuboid(
        [w - 0.01, y0 + h - 0.06, z - 0.08 - 0.5 * c],
        [w + 0.01, y0 + h + 0.04, z - 0.08 + 0.5 * c],
    ));
}

/// Roof rails with cross bars.
fn add_roof_rack(rng: &mut Rng, b: &mut Builder, body: &Body, u0: f32, u1: f32) {
    let Some(g) = body.greenhouse else { return };
    let (a, c) = (u0.max(g.roof_rear), u1.min(g.roof_front));
    if c - a < 0.05 {
        return;
    }
    let y = g.roof;
    let x = body.tumble * body.hw * 0.8;
    let (za, zc) = (body.z(a), body.z(c));
    for s in [-1.0f32, 1.0] {
        b.add(p::beam(
            [s * x, y + 0.06, za],
            [s * x, y + 0.06, zc],
            0.04,
            0.04,
            [0.0, 1.0, 0.0],
        ));
        for z in [za + 0.05, zc - 0.05] {
            b.add(p::cuboid(
                [s * x - 0.02, y - 0.02, z - 0.03],
                [s * x + 0.02, y + 0.06, z + 0.03],
            ));
        }
    }
    let bars = rng.int(2, 4);
    for k in 0..bars {
        let z = za + (zc - za) * (k as f32 + 0.5) / bars as f32;
        b.add(p::beam(
            [-x, y + 0.09, z],
            [x, y + 0.09, z],
            0.05,
            0.025,
            [0.0, 1.0, 0.0],
        ));
    }
    if rng.chance(0.3) {
        // Roof box.
        let l = (zc - za) * 0.7;
        b.add(p::rounded_box(
            [0.0, y + 0.22, 0.5 * (za + zc)],
            [1.2 * x, 0.22, l],
            0.08,
            2,
        ));
    }
}

/// A spare wheel on the rear door.
fn add_spare(b: &mut Builder, body: &Body) {
    let r = body.wheels.last().map(|w| w.1).unwrap_or(0.35);
    let zr = body.z(0.0) - 0.5 * body.wheel_w - 0.03;
    let y = body.bottom(0.0) + 0.5 * (body.lower_top(0.0) - body.bottom(0.0)) + 0.25 * r;
    let t = wheel([0.0, 0.0, 0.0], r, body.wheel_w, 1.0);
    // Rotate the wheel so its axle points along z.
    let t = super::primitives::MeshExt::rotated_y(t, -PI / 2.0);
    b.add(super::primitives::MeshExt::translated(t, [0.0, y, zr]));
}

/// Wheel positions from the overhang fractions.
fn axle_z(len: f32, rear_overhang: f32, front_overhang: f32) -> (f32, f32) {
    (
        -0.5 * len + rear_overhang * len,
        0.5 * len - front_overhang * len,
    )
}

/// A car body with two axles and a greenhouse; the remaining shape parameters drawn
/// from `rng`.
#[allow(clippy::too_many_arguments)]
fn car_body(
    rng: &mut Rng,
    len: f32,
    hw: f32,
    clearance: f32,
    r: f32,
    overhangs: (f32, f32),
    lower: Vec<[f32; 2]>,
    g: Greenhouse,
    tumble: f32,
) -> Body {
    let (zr, zf) = axle_z(len, overhangs.0, overhangs.1);
    Body {
        len,
        hw,
        clearance,
        lower,
        bottom_rise: [rng.range(0.05, 0.15), rng.range(0.05, 0.15)],
        greenhouse: Some(g),
        tumble,
        wheels: vec![(zf, r), (zr, r)],
        wheel_w: r * rng.range(0.6, 0.75),
        plan_taper: rng.range(0.82, 0.92),
        corner: rng.range(0.08, 0.16),
        span: [0.0, 1.0],
    }
}

fn finish_car(rng: &mut Rng, b: &mut Builder, body: &Body, dual: bool) {
    b.add(body.mesh(56));
    add_wheels(b, body, dual);
    if let Some(g) = body.greenhouse
        && g.front_base < 0.99
    {
        add_mirrors(b, body, g.front_base - 0.02);
    }
    if rng.chance(0.5) {
        add_bumpers(rng, b, body);
    }
}

/// The cockpit of a convertible (roof down): a raked windscreen on its frame, two seat
/// backs with head rests and, sometimes, a roll hoop, where the greenhouse `g` would
/// have been.
fn add_open_cockpit(rng: &mut Rng, b: &mut Builder, body: &Body, g: &Greenhouse) {
    let uf = g.front_base;
    let zf = body.z(uf);
    let belt = body.lower_top(uf);
    let w = body.half_width(uf) * 0.85;
    let h = rng.range(0.3, 0.45);
    let rake = rng.range(0.8, 1.6);
    let up = normalize([0.0, 1.0, -rake]);
    b.add(plate(
        [0.0, belt - 0.02, zf],
        [1.0, 0.0, 0.0],
        up,
        &[[-w, 0.0], [w, 0.0], [0.9 * w, h], [-0.9 * w, h]],
        0.02,
    ));
    for s in [-1.0f32, 1.0] {
        let a = [s * w, belt - 0.02, zf];
        b.add(p::cylinder(a, add_scaled(a, up, h), 0.02, 6));
    }
    add_mirrors(b, body, uf - 0.02);
    let us = 0.5 * (g.roof_rear + g.roof_front) - 0.05;
    let zs = body.z(us);
    let ys = body.lower_top(us);
    for s in [-1.0f32, 1.0] {
        let x = s * body.hw * 0.42;
        b.add(p::rounded_box([x, ys + 0.2, zs], [0.5, 0.5, 0.12], 0.05, 2));
        b.add(p::rounded_box(
            [x, ys + 0.52, zs],
            [0.26, 0.16, 0.1],
            0.04,
            2,
        ));
    }
    if rng.chance(0.3) {
        let zr = zs - 0.25;
        let path = super::extra::bezier2(
            [-body.hw * 0.75, ys - 0.02, zr],
            [0.0, ys + 1.1, zr],
            [body.hw * 0.75, ys - 0.02, zr],
            12,
        );
        b.add(p::tube(&path, 0.03, 8));
    }
}

/// A three-box saloon body. Real ranges: length 4.3–5.1 m, width 1.75–1.9 m, height
/// 1.38–1.5 m, wheel radius ≈ 0.31–0.34 m (16–18″ wheels), wheelbase ≈ 58–63 % of the
/// length; `stretch` lengthens the cabin (limousines: 1.0 = none).
fn sedan_body(rng: &mut Rng, stretch: f32) -> Body {
    let len = rng.range(4.3, 5.1) * stretch;
    let belt = rng.range(0.9, 1.0);
    let hood = belt - rng.range(0.0, 0.08);
    let deck = belt + rng.range(-0.05, 0.02);
    // The cabin's share of the length grows with the stretch (the hood and boot keep
    // their metres).
    let k = 1.0 - 1.0 / stretch;
    let g = Greenhouse {
        rear_base: rng.range(0.17, 0.25) * (1.0 - 0.5 * k),
        roof_rear: rng.range(0.33, 0.4) * (1.0 - 0.55 * k),
        roof_front: rng.range(0.58, 0.64) + 0.2 * k,
        front_base: rng.range(0.7, 0.74) + 0.16 * k,
        roof: rng.range(1.38, 1.5),
        rear_curve: rng.range(0.7, 1.0),
    };
    let lower = vec![
        [0.0, deck - 0.18],
        [0.05, deck],
        [g.front_base, belt],
        [0.95, hood - 0.12],
        [1.0, hood - 0.28],
    ];
    let r = rng.range(0.3, 0.34);
    let v0 = rng.range(0.87, 0.94);
    let v1 = rng.range(0.13, 0.18);
    let v2 = rng.range(0.2, 0.25) / stretch;
    let v3 = rng.range(0.17, 0.21) / stretch;
    let v4 = rng.range(0.72, 0.82);
    car_body(rng, len, v0, v1, r, (v2, v3), lower, g, v4)
}

fn sedan(rng: &mut Rng, b: &mut Builder) {
    let body = sedan_body(rng, 1.0);
    finish_car(rng, b, &body, false);
    if rng.chance(0.2) {
        add_spoiler(rng, b, &body, 0.04);
    }
    if rng.chance(0.1) {
        add_roof_rack(rng, b, &body, 0.0, 1.0);
    }
}

/// Stretch limousine: a saloon lengthened to 6–7.5 m (typical 120″ stretch on a 5.2 m
/// car), the extra length all in the cabin, with a long row of side windows.
fn limousine(rng: &mut Rng, b: &mut Builder) {
    let stretch = rng.range(1.3, 1.55);
    let mut body = sedan_body(rng, stretch);
    body.corner = rng.range(0.06, 0.1);
    // Sometimes a third axle (long stretches), always a roof antenna pod.
    if stretch > 1.45 && rng.chance(0.5) {
        let (zr, r) = body.wheels[1];
        body.wheels.push((zr + 2.4 * r, r));
    }
    finish_car(rng, b, &body, false);
    if let Some(g) = body.greenhouse {
        let z = body.z(0.5 * (g.roof_rear + g.roof_front));
        b.add(p::rounded_box(
            [0.0, g.roof + 0.02, z],
            [0.4, 0.05, 0.25],
            0.02,
            1,
        ));
    }
}

/// Taxi: a saloon with a roof sign (typically 0.6–1.0 m wide, 0.15–0.3 m tall).
fn taxi(rng: &mut Rng, b: &mut Builder) {
    let body = sedan_body(rng, 1.0);
    finish_car(rng, b, &body, false);
    let Some(g) = body.greenhouse else { return };
    let u = 0.5 * (g.roof_rear + g.roof_front) + rng.range(-0.03, 0.03);
    let w = rng.range(0.6, 1.0);
    let h = rng.range(0.15, 0.3);
    let z = body.z(u);
    if rng.chance(0.5) {
        // Box sign across the roof.
        b.add(p::rounded_box(
            [0.0, g.roof + 0.5 * h, z],
            [w, h, rng.range(0.2, 0.3)],
            0.03,
            1,
        ));
    } else {
        // Triangular (ridge) sign along the roof.
        let t = rng.range(0.35, 0.5);
        b.add(p::extrude(
            &[[-0.5 * t, g.roof], [0.5 * t, g.roof], [0.0, g.roof + h]],
            p::Plane::XY,
            z - 0.5 * w,
            z + 0.5 * w,
        ));
    }
}

/// Police car: a saloon (or estate) with a roof light bar (≈ 1.1–1.3 m × 0.1 m × 0.3 m)
/// and a push bar over the front bumper.
fn police(rng: &mut Rng, b: &mut Builder) {
    let body = sedan_body(rng, 1.0);
    finish_car(rng, b, &body, false);
    if let Some(g) = body.greenhouse {
        let u = g.roof_front - rng.range(0.05, 0.1);
        let z = body.z(u);
        let w = rng.range(1.1, 1.3).min(2.0 * body.tumble * body.hw);
        let h = rng.range(0.08, 0.14);
        for s in [-1.0f32, 1.0] {
            b.add(p::cuboid(
                [s * 0.35 * w - 0.03, g.roof - 0.02, z - 0.05],
                [s * 0.35 * w + 0.03, g.roof + 0.04, z + 0.05],
            ));
        }
        b.add(p::rounded_box(
            [0.0, g.roof + 0.04 + 0.5 * h, z],
            [w, h, rng.range(0.25, 0.33)],
            0.04,
            2,
        ));
    }
    if rng.chance(0.7) {
        // Push bar: two uprights and a top rail ahead of the grille.
        let zf = body.z(1.0) + 0.08;
        let y0 = body.bottom(1.0) + 0.1;
        let y1 = body.lower_top(0.97) + 0.05;
        let x = 0.45 * body.hw;
        for s in [-1.0f32, 1.0] {
            b.add(p::cylinder([s * x, y0, zf], [s * x, y1, zf], 0.03, 8));
        }
        b.add(p::cylinder([-x, y1, zf], [x, y1, zf], 0.03, 8));
        b.add(p::cylinder([-x, y0 + 0.1, zf], [x, y0 + 0.1, zf], 0.025, 8));
    }
}

/// Two-door coupé: lower (1.3–1.42 m) than the saloon it derives from, a shorter cabin
/// and a long, fast rear window.
fn coupe(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(4.2, 4.8);
    let belt = rng.range(0.85, 0.95);
    let hood = belt - rng.range(0.02, 0.1);
    let g = Greenhouse {
        rear_base: rng.range(0.12, 0.18),
        roof_rear: rng.range(0.38, 0.44),
        roof_front: rng.range(0.55, 0.6),
        front_base: rng.range(0.67, 0.71),
        roof: rng.range(1.3, 1.42),
        rear_curve: rng.range(0.5, 0.75),
    };
    let lower = vec![
        [0.0, belt - 0.15],
        [0.05, belt],
        [g.front_base, belt],
        [0.95, hood - 0.12],
        [1.0, hood - 0.28],
    ];
    let r = rng.range(0.31, 0.35);
    let v0 = rng.range(0.88, 0.95);
    let v1 = rng.range(0.11, 0.15);
    let v2 = rng.range(0.19, 0.24);
    let v3 = rng.range(0.16, 0.2);
    let v4 = rng.range(0.68, 0.76);
    let body = car_body(rng, len, v0, v1, r, (v2, v3), lower, g, v4);
    finish_car(rng, b, &body, false);
    if rng.chance(0.3) {
        add_spoiler(rng, b, &body, 0.04);
    }
}

/// Convertible / roadster, roof down: a long hood, a short open cockpit with a raked
/// windscreen and seats, sometimes roll hoops. Real: length 3.9–4.7 m, height at the
/// windscreen 1.2–1.35 m.
fn convertible(rng: &mut Rng, b: &mut Builder) {
    let roadster = rng.chance(0.5);
    let len = if roadster {
        rng.range(3.9, 4.4)
    } else {
        rng.range(4.4, 4.9)
    };
    let belt = rng.range(0.82, 0.95);
    let hood = belt - rng.range(0.02, 0.1);
    let g = Greenhouse {
        rear_base: if roadster {
            rng.range(0.25, 0.3)
        } else {
            rng.range(0.15, 0.2)
        },
        roof_rear: rng.range(0.36, 0.42),
        roof_front: rng.range(0.52, 0.58),
        front_base: rng.range(0.62, 0.68),
        roof: rng.range(1.25, 1.35),
        rear_curve: 0.8,
    };
    let lower = vec![
        [0.0, belt - 0.12],
        [0.05, belt],
        [g.front_base, belt - 0.02],
        [0.94, hood - 0.12],
        [1.0, hood - 0.28],
    ];
    let r = rng.range(0.31, 0.34);
    let v0 = rng.range(0.86, 0.92);
    let v1 = rng.range(0.11, 0.15);
    let v2 = rng.range(0.17, 0.22);
    let v3 = rng.range(0.16, 0.2);
    let mut body = car_body(rng, len, v0, v1, r, (v2, v3), lower, g, 0.75);
    body.greenhouse = None;
    finish_car(rng, b, &body, false);
    add_open_cockpit(rng, b, &body, &g);
    if !roadster && rng.chance(0.6) {
        // The folded soft top behind the rear seats.
        let u = g.rear_base + 0.02;
        b.add(p::rounded_box(
            [0.0, body.lower_top(u) + 0.08, body.z(u)],
            [1.5 * body.hw, 0.18, 0.45],
            0.08,
            2,
        ));
    }
}

fn hatchback(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(3.6, 4.4);
    let belt = rng.range(0.9, 1.0);
    let hood = belt - rng.range(0.0, 0.1);
    let g = Greenhouse {
        rear_base: rng.range(0.0, 0.03),
        roof_rear: rng.range(0.1, 0.2),
        roof_front: rng.range(0.56, 0.64),
        front_base: rng.range(0.72, 0.78),
        roof: rng.range(1.42, 1.58),
        rear_curve: rng.range(0.5, 0.9),
    };
    let lower = vec![
        [0.0, belt - 0.05],
        [0.05, belt],
        [g.front_base, belt],
        [0.94, hood - 0.1],
        [1.0, hood - 0.26],
    ];
    let r = rng.range(0.29, 0.33);
    let v0 = rng.range(0.83, 0.9);
    let v1 = rng.range(0.13, 0.17);
    let v2 = rng.range(0.13, 0.18);
    let v3 = rng.range(0.15, 0.2);
    let v4 = rng.range(0.75, 0.85);
    let body = car_body(rng, len, v0, v1, r, (v2, v3), lower, g, v4);
    finish_car(rng, b, &body, false);
    if rng.chance(0.35) {
        add_spoiler_roof(b, &body);
    }
    if rng.chance(0.15) {
        add_roof_rack(rng, b, &body, 0.0, 1.0);
    }
}

/// A small spoiler lip at the top of a hatch.
fn add_spoiler_roof(b: &mut Builder, body: &Body) {
    let Some(g) = body.greenhouse else { return };
    let u = g.roof_rear;
    let z = body.z(u);
    let w = body.tumble * body.hw;
    b.add(p::oriented_box(
        [0.0, g.roof + 0.01, z - 0.05],
        [w, 0.02, 0.12],
        [
            [1.0, 0.0, 0.0],
            normalize([0.0, 1.0, 0.3]),
            normalize([0.0, -0.3, 1.0]),
        ],
    ));
}

fn estate(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(4.5, 5.1);
    let belt = rng.range(0.9, 1.0);
    let hood = belt - rng.range(0.0, 0.08);
    let g = Greenhouse {
        rear_base: rng.range(0.0, 0.02),
        roof_rear: rng.range(0.04, 0.08),
        roof_front: rng.range(0.58, 0.63),
        front_base: rng.range(0.7, 0.74),
        roof: rng.range(1.42, 1.55),
        rear_curve: rng.range(0.6, 1.0),
    };
    let lower = vec![
        [0.0, belt - 0.05],
        [0.04, belt],
        [g.front_base, belt],
        [0.95, hood - 0.12],
        [1.0, hood - 0.28],
    ];
    let r = rng.range(0.31, 0.34);
    let v0 = rng.range(0.88, 0.93);
    let v1 = rng.range(0.14, 0.18);
    let v2 = rng.range(0.2, 0.24);
    let v3 = rng.range(0.17, 0.2);
    let v4 = rng.range(0.75, 0.85);
    let body = car_body(rng, len, v0, v1, r, (v2, v3), lower, g, v4);
    finish_car(rng, b, &body, false);
    if rng.chance(0.5) {
        add_roof_rack(rng, b, &body, 0.0, 1.0);
    }
}

fn suv(rng: &mut Rng, b: &mut Builder) {
    let boxy = rng.chance(0.35);
    let len = if boxy {
        rng.range(3.9, 4.8)
    } else {
        rng.range(4.4, 5.1)
    };
    let belt = rng.range(1.05, 1.2);
    let hood = belt - rng.range(0.0, 0.08);
    let g = Greenhouse {
        rear_base: rng.range(0.0, 0.02),
        roof_rear: if boxy {
            rng.range(0.01, 0.03)
        } else {
            rng.range(0.04, 0.1)
        },
        roof_front: if boxy {
            rng.range(0.64, 0.68)
        } else {
            rng.range(0.58, 0.64)
        },
        front_base: if boxy {
            rng.range(0.67, 0.7)
        } else {
            rng.range(0.7, 0.74)
        },
        roof: rng.range(1.7, 1.9),
        rear_curve: 1.0,
    };
    let lower = vec![
        [0.0, belt - 0.05],
        [0.04, belt],
        [g.front_base, belt],
        [0.96, hood - 0.06],
        [1.0, hood - 0.18],
    ];
    let r = rng.range(0.36, 0.42);
    let v0 = if boxy {
        rng.range(0.88, 0.95)
    } else {
        rng.range(0.78, 0.88)
    };
    let v1 = rng.range(0.9, 0.98);
    let v2 = rng.range(0.2, 0.26);
    let v3 = rng.range(0.15, 0.2);
    let v4 = rng.range(0.15, 0.19);
    let mut body = car_body(rng, len, v1, v2, r, (v3, v4), lower, g, v0);
    if boxy {
        body.plan_taper = rng.range(0.92, 0.97);
        body.corner = rng.range(0.04, 0.08);
        body.wheel_w = r * rng.range(0.7, 0.85);
    }
    finish_car(rng, b, &body, false);
    if rng.chance(if boxy { 0.8 } else { 0.3 }) {
        add_spare(b, &body);
    }
    if rng.chance(0.45) {
        add_roof_rack(rng, b, &body, 0.0, 1.0);
    }
}

fn pickup(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(5.0, 5.9);
    let belt = rng.range(1.1, 1.25);
    let hood = belt - rng.range(0.0, 0.06);
    let crew = rng.chance(0.5);
    let cab_rear = if crew {
        rng.range(0.34, 0.4)
    } else {
        rng.range(0.44, 0.5)
    };
    let front_base = rng.range(0.66, 0.7);
    let g = Greenhouse {
        rear_base: cab_rear - 0.001,
        roof_rear: cab_rear + 0.01,
        roof_front: front_base - rng.range(0.08, 0.12),
        front_base,
        roof: rng.range(1.8, 1.95),
        rear_curve: 1.0,
    };
    let lower = vec![
        [cab_rear, belt],
        [g.front_base, belt],
        [0.96, hood - 0.06],
        [1.0, hood - 0.2],
    ];
    let r = rng.range(0.36, 0.42);
    let v0 = rng.range(0.92, 1.0);
    let v1 = rng.range(0.22, 0.28);
    let v2 = rng.range(0.18, 0.23);
    let v3 = rng.range(0.15, 0.18);
    let v4 = rng.range(0.85, 0.92);
    let mut body = car_body(rng, len, v0, v1, r, (v2, v3), lower, g, v4);
    body.span = [cab_rear, 1.0];
    body.plan_taper = 0.95;
    b.add(body.mesh(44));
    add_wheels(b, &body, false);
    add_mirrors(b, &body, g.front_base - 0.02);
    // The open bed: floor, sides with a wheel arch, front wall and tailgate.
    let z0 = body.z(0.0);
    let z1 = body.z(cab_rear) + 0.01;
    let w = body.hw * 0.98;
    let t = 0.06;
    let (zr, rr) = body.wheels[1];
    let floor = rr * 2.0 + 0.05;
    let yb = body.clearance + 0.1;
    b.add(p::cuboid([-w + t, floor - 0.05, z0], [w - t, floor, z1]));
    b.add(p::cuboid(
        [-w + body.wheel_w + 0.1, yb, z0 + 0.2],
        [w - body.wheel_w - 0.1, floor, z1],
    ));
    let ra = 1.12 * rr;
    let mut side: Vec<[f32; 2]> = vec![[yb, z0], [belt, z0], [belt, z1], [yb, z1]];
    let arc: Vec<[f32; 2]> = (0..=12)
        .map(|k| {
            let a = PI * k as f32 / 12.0;
            [rr + ra * a.sin(), zr + ra * a.cos()]
        })
        .collect();
    // Insert the arch (front edge to rear edge along the bottom).
    side.splice(4.., arc.into_iter().map(|q| [q[0].max(yb), q[1]]));
    let side: Vec<[f32; 2]> = side;
    b.add(p::extrude(&side, p::Plane::YZ, w - t, w));
    b.add(p::extrude(&side, p::Plane::YZ, -w, -w + t));
    b.add(p::cuboid([-w, floor, z0], [w, belt, z0 + t]));
    b.add(p::cuboid([-w, floor, z1 - t], [w, belt + 0.03, z1]));
    if rng.chance(0.3) {
        // Roll bar.
        let zb = z1 - 0.15;
        for s in [-1.0f32, 1.0] {
            b.add(p::cylinder(
                [s * (w - 0.05), belt, zb],
                [s * (w - 0.1), g.roof + 0.1, zb],
                0.03,
                8,
            ));
        }
        b.add(p::cylinder(
            [-(w - 0.1), g.roof + 0.1, zb],
            [w - 0.1, g.roof + 0.1, zb],
            0.03,
            8,
        ));
    }
    if rng.chance(0.5) {
        add_bumpers(rng, b, &body);
    }
}

fn van(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(4.6, 6.0);
    let high = rng.chance(0.4);
    let belt = rng.range(1.0, 1.15);
    let g = Greenhouse {
        rear_base: 0.0,
        roof_rear: rng.range(0.005, 0.02),
        roof_front: rng.range(0.74, 0.8),
        front_base: rng.range(0.84, 0.9),
        roof: if high {
            rng.range(2.3, 2.7)
        } else {
            rng.range(1.75, 2.0)
        },
        rear_curve: 1.0,
    };
    let lower = vec![
        [0.0, belt],
        [g.front_base, belt],
        [0.97, belt - 0.12],
        [1.0, belt - 0.3],
    ];
    let r = rng.range(0.32, 0.38);
    let v0 = rng.range(0.95, 1.02);
    let v1 = rng.range(0.16, 0.22);
    let v2 = rng.range(0.12, 0.2);
    let v3 = rng.range(0.1, 0.14);
    let v4 = rng.range(0.9, 0.96);
    let mut body = car_body(rng, len, v0, v1, r, (v2, v3), lower, g, v4);
    body.plan_taper = rng.range(0.9, 0.96);
    body.corner = rng.range(0.06, 0.12);
    finish_car(rng, b, &body, false);
    if rng.chance(0.3) {
        add_roof_rack(rng, b, &body, 0.0, 1.0);
    }
}

fn sports_car(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(4.1, 4.7);
    let belt = rng.range(0.78, 0.88);
    let hood = belt - rng.range(0.05, 0.12);
    let g = Greenhouse {
        rear_base: rng.range(0.08, 0.2),
        roof_rear: rng.range(0.33, 0.42),
        roof_front: rng.range(0.48, 0.55),
        front_base: rng.range(0.6, 0.66),
        roof: rng.range(1.1, 1.28),
        rear_curve: rng.range(0.45, 0.8),
    };
    let lower = vec![
        [0.0, belt - 0.12],
        [0.04, belt],
        [g.front_base, belt - 0.02],
        [0.93, hood - 0.12],
        [1.0, hood - 0.3],
    ];
    let r = rng.range(0.32, 0.36);
    let v0 = rng.range(0.93, 1.0);
    let v1 = rng.range(0.09, 0.12);
    let v2 = rng.range(0.17, 0.22);
    let v3 = rng.range(0.18, 0.22);
    let v4 = rng.range(0.62, 0.72);
    let mut body = car_body(rng, len, v0, v1, r, (v2, v3), lower, g, v4);
    body.corner = rng.range(0.12, 0.2);
    body.wheel_w = r * rng.range(0.75, 0.9);
    let open = rng.chance(0.3);
    if open {
        body.greenhouse = None;
    }
    finish_car(rng, b, &body, false);
    if open {
        add_open_cockpit(rng, b, &body, &g);
    }
    if rng.chance(0.55) {
        add_spoiler(rng, b, &body, 0.05);
    }
    // Exhaust pipes.
    let z = body.z(0.0);
    for s in [-1.0f32, 1.0] {
        b.add(p::cylinder(
            [s * 0.4, body.clearance + 0.12, z + 0.1],
            [s * 0.4, body.clearance + 0.12, z - 0.06],
            0.045,
            10,
        ));
    }
}

fn bus(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(9.0, 13.0);
    let h = rng.range(2.9, 3.5);
    let belt = rng.range(1.1, 1.4);
    let g = Greenhouse {
        rear_base: 0.0,
        roof_rear: 0.003,
        roof_front: rng.range(0.985, 0.992),
        front_base: 1.0,
        roof: h,
        rear_curve: 1.0,
    };
    let lower = vec![[0.0, belt], [1.0, belt]];
    let r = rng.range(0.48, 0.55);
    let overhang_f = rng.range(0.18, 0.24);
    let overhang_r = rng.range(0.2, 0.3);
    let (zr, zf) = axle_z(len, overhang_r, overhang_f);
    let mut wheels = vec![(zf, r), (zr, r)];
    if len > 11.5 && rng.chance(0.6) {
        wheels.push((zr - 2.6 * r, r));
    }
    let body = Body {
        len,
        hw: rng.range(1.22, 1.28),
        clearance: rng.range(0.25, 0.35),
        lower,
        bottom_rise: [0.15, 0.1],
        greenhouse: Some(g),
        tumble: rng.range(0.95, 0.99),
        wheels,
        wheel_w: r * 0.6,
        plan_taper: rng.range(0.95, 0.99),
        corner: rng.range(0.1, 0.2),
        span: [0.0, 1.0],
    };
    b.add(body.mesh(60));
    add_wheels(b, &body, true);
    // Mirrors on arms at the front corners.
    let zf = body.z(0.99);
    for s in [-1.0f32, 1.0] {
        b.add(p::cylinder(
            [s * body.hw, h - 0.5, zf],
            [s * (body.hw + 0.25), h - 0.6, zf + 0.3],
            0.03,
            6,
        ));
        b.add(p::rounded_box(
            [s * (body.hw + 0.27), h - 0.85, zf + 0.3],
            [0.06, 0.4, 0.2],
            0.03,
            1,
        ));
    }
    if rng.chance(0.5) {
        // Roof air-conditioning unit.
        b.add(p::rounded_box(
            [0.0, h + 0.12, body.z(rng.range(0.4, 0.7))],
            [1.4, 0.25, 2.0],
            0.08,
            2,
        ));
    }
}

fn truck(rng: &mut Rng, b: &mut Builder) {
    let cab_len = rng.range(2.0, 2.6);
    let cab_h = rng.range(2.5, 3.1);
    let r = rng.range(0.45, 0.52);
    let hw = rng.range(1.15, 1.25);
    let bonneted = rng.chance(0.35);
    let hood_len = if bonneted { rng.range(1.2, 1.8) } else { 0.0 };
    let cl = cab_len + hood_len;
    let belt = rng.range(1.5, 1.7);
    let fb = if bonneted {
        1.0 - hood_len / cl + 0.03
    } else {
        1.0
    };
    let g = Greenhouse {
        rear_base: 0.0,
        roof_rear: 0.01,
        roof_front: if bonneted { fb - 0.08 } else { 0.98 },
        front_base: fb,
        roof: cab_h,
        rear_curve: 1.0,
    };
    let lower = if bonneted {
        vec![
            [0.0, belt],
            [fb, belt],
            [0.97, belt - 0.2],
            [1.0, belt - 0.4],
        ]
    } else {
        vec![[0.0, belt], [1.0, belt]]
    };
    let cargo_len = rng.range(4.5, 8.0);
    let total = cl + cargo_len + 0.3;
    // The cab sits at the front of the whole vehicle: z from total/2 − cl to total/2.
    let cab_center = 0.5 * total - 0.5 * cl;
    let front_axle = 0.5 * cl - if bonneted { hood_len * 0.6 } else { 0.8 };
    let cab = Body {
        len: cl,
        hw,
        clearance: rng.range(0.5, 0.7),
        lower,
        bottom_rise: [0.0, 0.0],
        greenhouse: Some(g),
        tumble: rng.range(0.92, 0.97),
        wheels: vec![(front_axle, r)],
        wheel_w: r * 0.65,
        plan_taper: rng.range(0.92, 0.97),
        corner: rng.range(0.08, 0.15),
        span: [0.0, 1.0],
    };
    let cab_mesh = super::primitives::MeshExt::translated(cab.mesh(40), [0.0, 0.0, cab_center]);
    b.add(cab_mesh);
    let fz = cab_center + front_axle;
    let x = hw - 0.5 * cab.wheel_w - 0.03;
    for s in [-1.0f32, 1.0] {
        b.add(wheel([s * x, r, fz], r, cab.wheel_w * 0.95, s));
    }
    // Chassis rails and rear axles with dual wheels.
    let zc0 = -0.5 * total;
    let zc1 = cab_center;
    b.add(p::cuboid([-0.5, 0.6, zc0 + 0.2], [0.5, 0.95, zc1]));
    let axles = if cargo_len > 6.5 || rng.chance(0.3) {
        2
    } else {
        1
    };
    let zr = zc0 + cargo_len * rng.range(0.25, 0.32);
    let ww = r * 0.65 * 1.7;
    for k in 0..axles {
        let z = zr + k as f32 * 2.3 * r;
        for s in [-1.0f32, 1.0] {
            b.add(wheel([s * (hw - 0.5 * ww - 0.05), r, z], r, ww, s));
        }
    }
    let floor = 2.0 * r + 0.15;
    let cz0 = zc0;
    let cz1 = zc1 - 0.5 * cl + 0.0 - 0.1;
    let cz1 = cz1.max(cz0 + 1.0);
    match rng.int(0, 2) {
        0 => {
            // Box body.
            let h = rng.range(2.2, 2.9);
            b.add(p::rounded_box(
                [0.0, floor + 0.5 * h, 0.5 * (cz0 + cz1)],
                [2.0 * hw + 0.05, h, cz1 - cz0],
                0.05,
                1,
            ));
        }
        1 => {
            // Tank.
            let tr = rng.range(0.9, 1.15);
            let y = floor + tr;
            b.add(p::capsule(
                [0.0, y, cz0 + tr * 0.5],
                [0.0, y, cz1 - tr * 0.5],
                tr,
                SEG,
            ));
            b.add(p::cuboid(
                [-0.8, floor - 0.1, cz0 + 0.3],
                [0.8, floor + 0.3, cz1 - 0.3],
            ));
        }
        _ => {
            // Flat bed with a load of crates or a container.
            b.add(p::cuboid([-hw, floor, cz0], [hw, floor + 0.15, cz1]));
            let l = cz1 - cz0;
            if rng.chance(0.5) {
                let ch = rng.range(2.2, 2.6);
                b.add(p::cuboid(
                    [-hw + 0.05, floor + 0.15, cz0 + 0.1],
                    [hw - 0.05, floor + 0.15 + ch, cz1 - 0.1],
                ));
            } else {
                let n = rng.int(2, 4);
                for k in 0..n {
                    let s = rng.range(0.8, 1.4);
                    let z = cz0 + l * (k as f32 + 0.5) / n as f32;
                    b.add(p::cuboid(
                        [-0.5 * s, floor + 0.15, z - 0.4 * s],
                        [0.5 * s, floor + 0.15 + s, z + 0.4 * s],
                    ));
                }
            }
        }
    }
}

/// A wing on two pylons at body fraction `u`: `h` above the top, half span `w`,
/// chord `c`, with end plates.
fn add_wing(b: &mut Builder, body: &Body, u: f32, h: f32, w: f32, c: f32) {
    let z = body.z(u);
    let y0 = body.top(u);
    for s in [-1.0f32, 1.0] {
        b.add(p::beam(
            [s * 0.4 * w, y0 - 0.02, z],
            [s * 0.4 * w, y0 + h, z - 0.1],
            0.03,
            0.14,
            [0.0, 0.0, 1.0],
        ));
    }
    b.add(p::oriented_box(
        [0.0, y0 + h, z - 0.1],
        [w, 0.02, 0.5 * c],
        [
            [1.0, 0.0, 0.0],
            normalize([0.0, 1.0, 0.25]),
            normalize([0.0, -0.25, 1.0]),
        ],
    ));
    b.add_mirrored_x(p::cuboid(
        [w - 0.01, y0 + h - 0.15, z - 0.1 - 0.6 * c],
        [w + 0.01, y0 + h + 0.06, z - 0.1 + 0.6 * c],
    ));
}

/// Jeep / open off-roader: short (3.7–4.3 m), boxy, 1.75–1.9 m over the roll cage, big
/// tyres (r 0.38–0.42 m), ground clearance 0.25–0.3 m, a flat near-vertical
/// windscreen, no roof, a roll cage and a spare wheel on the tailgate.
fn jeep(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(3.7, 4.3);
    let belt = rng.range(1.0, 1.12);
    let fb = rng.range(0.62, 0.68);
    let top = rng.range(1.75, 1.9);
    let g = Greenhouse {
        rear_base: 0.0,
        roof_rear: 0.02,
        roof_front: fb - 0.04,
        front_base: fb,
        roof: top,
        rear_curve: 1.0,
    };
    let lower = vec![
        [0.0, belt],
        [fb, belt],
        [0.96, belt - 0.04],
        [1.0, belt - 0.16],
    ];
    let r = rng.range(0.38, 0.42);
    let v0 = rng.range(0.86, 0.93);
    let v1 = rng.range(0.3, 0.38);
    let v2 = rng.range(0.13, 0.17);
    let v3 = rng.range(0.13, 0.17);
    let mut body = car_body(rng, len, v0, v1, r, (v2, v3), lower, g, 0.9);
    body.greenhouse = None;
    body.plan_taper = rng.range(0.93, 0.97);
    body.corner = rng.range(0.03, 0.06);
    body.wheel_w = r * rng.range(0.75, 0.85);
    finish_car(rng, b, &body, false);
    // Flat windscreen in its frame, nearly upright.
    let zf = body.z(fb);
    let w = body.half_width(fb) * 0.95;
    let wh = rng.range(0.45, 0.55);
    let up = normalize([0.0, 1.0, -rng.range(0.1, 0.3)]);
    b.add(plate(
        [0.0, belt - 0.02, zf],
        [1.0, 0.0, 0.0],
        up,
        &[[-w, 0.0], [w, 0.0], [w, wh], [-w, wh]],
        0.04,
    ));
    // Roll cage: a hoop behind the front seats, one at the rear, rails between them
    // and to the windscreen top.
    let x = w * 0.92;
    let ws_top = add_scaled([0.0, belt - 0.02, zf], up, wh);
    let hoops = [body.z(rng.range(0.38, 0.45)), body.z(0.06)];
    for &z in &hoops {
        let path = [
            [-x, belt, z],
            [-x, top - 0.1, z],
            [-x + 0.1, top, z],
            [x - 0.1, top, z],
            [x, top - 0.1, z],
            [x, belt, z],
        ];
        b.add(p::tube(&path, 0.035, 8));
    }
    for s in [-1.0f32, 1.0] {
        b.add(p::tube(
            &[
                [s * (x - 0.1), top, hoops[1]],
                [s * (x - 0.1), top, hoops[0]],
                [s * (x - 0.05), ws_top[1], ws_top[2]],
            ],
            0.03,
            8,
        ));
    }
    // Seats.
    let us = rng.range(0.45, 0.5);
    for s in [-1.0f32, 1.0] {
        b.add(p::rounded_box(
            [s * 0.4 * body.hw, belt + 0.2, body.z(us)],
            [0.45, 0.55, 0.12],
            0.05,
            2,
        ));
    }
    add_spare(b, &body);
}

/// Minivan / MPV: a one-box body 4.6–5.2 m long and 1.68–1.8 m high, a long raked
/// windscreen flowing into a short, sloping hood.
fn minivan(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(4.6, 5.2);
    let belt = rng.range(0.95, 1.05);
    let fb = rng.range(0.82, 0.86);
    let g = Greenhouse {
        rear_base: 0.0,
        roof_rear: rng.range(0.02, 0.05),
        roof_front: rng.range(0.6, 0.66),
        front_base: fb,
        roof: rng.range(1.68, 1.8),
        rear_curve: 0.8,
    };
    let lower = vec![
        [0.0, belt - 0.05],
        [0.04, belt],
        [fb, belt],
        [0.95, belt - 0.15],
        [1.0, belt - 0.32],
    ];
    let r = rng.range(0.32, 0.35);
    let v0 = rng.range(0.93, 0.98);
    let v1 = rng.range(0.14, 0.17);
    let v2 = rng.range(0.16, 0.2);
    let v3 = rng.range(0.15, 0.19);
    let v4 = rng.range(0.8, 0.88);
    let mut body = car_body(rng, len, v0, v1, r, (v2, v3), lower, g, v4);
    body.corner = rng.range(0.1, 0.16);
    finish_car(rng, b, &body, false);
    if rng.chance(0.35) {
        add_roof_rack(rng, b, &body, 0.0, 1.0);
    }
}

/// Closed racing car (GT / Le Mans prototype): very low (1.0–1.12 m), about 2 m wide,
/// 4.6–5.0 m long, a small central canopy, a big rear wing on pylons, a front splitter
/// and a dorsal fin on the engine cover.
fn race_car(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(4.6, 5.0);
    let belt = rng.range(0.72, 0.82);
    let g = Greenhouse {
        rear_base: rng.range(0.3, 0.34),
        roof_rear: rng.range(0.43, 0.47),
        roof_front: rng.range(0.54, 0.58),
        front_base: rng.range(0.64, 0.68),
        roof: rng.range(1.0, 1.12),
        rear_curve: rng.range(0.5, 0.7),
    };
    let lower = vec![
        [0.0, belt - 0.05],
        [0.08, belt],
        [0.3, belt],
        [g.front_base, belt - 0.1],
        [0.9, belt - 0.32],
        [1.0, belt - 0.45],
    ];
    let r = rng.range(0.33, 0.36);
    let v0 = rng.range(0.97, 1.02);
    let v1 = rng.range(0.06, 0.08);
    let v2 = rng.range(0.18, 0.22);
    let v3 = rng.range(0.2, 0.24);
    let v4 = rng.range(0.45, 0.55);
    let mut body = car_body(rng, len, v0, v1, r, (v2, v3), lower, g, v4);
    body.corner = rng.range(0.15, 0.22);
    body.wheel_w = r * rng.range(0.85, 1.0);
    body.bottom_rise = [0.05, 0.03];
    b.add(body.mesh(56));
    add_wheels(b, &body, false);
    add_mirrors(b, &body, g.front_base - 0.02);
    let h = rng.range(0.22, 0.38);
    let c = rng.range(0.3, 0.45);
    add_wing(b, &body, 0.04, h, body.hw * rng.range(0.85, 0.98), c);
    // Front splitter.
    let zf = body.z(1.0);
    b.add(p::cuboid(
        [-body.hw * 0.95, body.clearance - 0.02, zf - 0.4],
        [body.hw * 0.95, body.clearance + 0.01, zf + 0.1],
    ));
    if rng.chance(0.7) {
        // Dorsal fin from the roof to the tail.
        let (ua, uf) = (0.08, g.roof_rear);
        let (za, zr) = (body.z(ua), body.z(uf));
        let fh = rng.range(0.12, 0.22);
        b.add(p::extrude(
            &[
                [body.top(uf) - 0.05, zr],
                [body.top(ua) - 0.05, za],
                [body.top(ua) + fh, za],
                [body.top(uf), zr],
            ],
            p::Plane::YZ,
            -0.01,
            0.01,
        ));
    }
}

/// Stock car (NASCAR style): a coupé-shaped body 5.0–5.3 m long, about 1.95 m wide
/// and 1.3 m high, close to the ground, wide tyres, a full-width rear blade spoiler, a
/// deep front air dam and roof flaps.
fn stock_car(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(5.0, 5.3);
    let belt = rng.range(0.85, 0.92);
    let g = Greenhouse {
        rear_base: rng.range(0.12, 0.16),
        roof_rear: rng.range(0.36, 0.4),
        roof_front: rng.range(0.55, 0.58),
        front_base: rng.range(0.66, 0.7),
        roof: rng.range(1.26, 1.32),
        rear_curve: rng.range(0.6, 0.8),
    };
    let lower = vec![
        [0.0, belt - 0.05],
        [0.05, belt],
        [g.front_base, belt],
        [0.95, belt - 0.18],
        [1.0, belt - 0.32],
    ];
    let r = rng.range(0.33, 0.35);
    let v0 = rng.range(0.96, 1.0);
    let v1 = rng.range(0.08, 0.1);
    let v2 = rng.range(0.18, 0.21);
    let v3 = rng.range(0.16, 0.19);
    let v4 = rng.range(0.72, 0.8);
    let mut body = car_body(rng, len, v0, v1, r, (v2, v3), lower, g, v4);
    body.wheel_w = r * rng.range(0.9, 1.0);
    body.bottom_rise = [0.04, 0.02];
    b.add(body.mesh(56));
    add_wheels(b, &body, false);
    // Rear blade spoiler across the deck lid, raked back.
    let zr = body.z(0.02);
    let yd = body.lower_top(0.02);
    let sh = rng.range(0.15, 0.25);
    let w = body.half_width(0.02) * 0.95;
    b.add(plate(
        [0.0, yd - 0.02, zr],
        [1.0, 0.0, 0.0],
        normalize([0.0, 1.0, -0.5]),
        &[[-w, 0.0], [w, 0.0], [w, sh], [-w, sh]],
        0.015,
    ));
    // Front air dam.
    let zf = body.z(1.0);
    b.add(p::cuboid(
        [-body.hw * 0.95, 0.05, zf - 0.3],
        [body.hw * 0.95, body.clearance + 0.1, zf - 0.05],
    ));
    // Roof flaps.
    let u = g.roof_rear + 0.05;
    for s in [-1.0f32, 1.0] {
        b.add(p::cuboid(
            [s * 0.25 - 0.12, g.roof - 0.02, body.z(u) - 0.1],
            [s * 0.25 + 0.12, g.roof + 0.02, body.z(u) + 0.1],
        ));
    }
}

/// Hot rod (1930s roadster or coupé, hot-rodded): a narrow body, open front wheels on
/// a dropped axle ahead of an upright grille, much bigger rear tyres (r 0.36–0.42 m vs
/// 0.28–0.32 m in front), an exposed engine with a blower and stacks, a chopped roof
/// (1.25–1.4 m) or none, and cycle fenders over the rear wheels. Length 3.6–4.2 m.
fn hot_rod(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(3.6, 4.2);
    let hw = rng.range(0.55, 0.65);
    let rf = rng.range(0.28, 0.32);
    let rr = rng.range(0.36, 0.42);
    let belt = rng.range(0.95, 1.05);
    let coupe = rng.chance(0.6);
    let blen = len - rng.range(0.35, 0.5);
    let g = Greenhouse {
        rear_base: 0.04,
        roof_rear: 0.1,
        roof_front: rng.range(0.34, 0.38),
        front_base: rng.range(0.42, 0.46),
        roof: rng.range(1.25, 1.4),
        rear_curve: 1.0,
    };
    let body = Body {
        len: blen,
        hw,
        clearance: rng.range(0.28, 0.35),
        lower: vec![
            [0.0, belt - 0.08],
            [0.05, belt],
            [0.45, belt],
            [0.55, belt - 0.06],
            [1.0, belt - 0.1],
        ],
        bottom_rise: [0.1, 0.05],
        greenhouse: if coupe { Some(g) } else { None },
        tumble: 0.92,
        wheels: Vec::new(),
        wheel_w: 0.25,
        plan_taper: 0.9,
        corner: 0.06,
        span: [0.0, 1.0],
    };
    // The body runs from the rear (z = −blen/2) to the grille; the front axle sits
    // ahead of it.
    b.add(body.mesh(36));
    if !coupe {
        add_open_cockpit(rng, b, &body, &g);
    }
    let len_front = 0.5 * blen + (len - blen);
    // Wheels outside the body: small fronts ahead of the grille, big rears.
    let (wf, wr) = (rng.range(0.16, 0.2), rng.range(0.3, 0.38));
    let zf = len_front - rf - 0.02;
    let zr = -0.5 * blen + rr + rng.range(0.15, 0.3);
    let xf = hw + 0.05 + 0.5 * wf;
    let xr = hw + 0.02 + 0.5 * wr;
    for s in [-1.0f32, 1.0] {
        b.add(wheel([s * xf, rf, zf], rf, wf, s));
        b.add(wheel([s * xr, rr, zr], rr, wr, s));
        // Cycle fender over the rear wheel.
        b.add(p::ellipsoid(
            [s * xr, rr * 1.3, zr],
            [0.6 * wr + 0.03, 0.5 * rr, 1.15 * rr],
            16,
        ));
    }
    b.add(p::cylinder(
        [-xf, rf + 0.05, zf],
        [xf, rf + 0.05, zf],
        0.035,
        8,
    ));
    // Upright grille shell at the body's front and the exposed engine behind it.
    let zg = 0.5 * blen;
    let gy = belt - 0.1;
    b.add(p::rounded_box(
        [0.0, 0.5 * (gy + body.clearance + 0.1), zg - 0.05],
        [1.2 * hw, gy - body.clearance, 0.12],
        0.06,
        2,
    ));
    let ze = zg - rng.range(0.45, 0.6);
    b.add(p::rounded_box(
        [0.0, gy + 0.12, ze],
        [0.6, 0.28, 0.55],
        0.04,
        1,
    ));
    if rng.chance(0.6) {
        // Supercharger with intake stacks.
        b.add(p::rounded_box(
            [0.0, gy + 0.33, ze],
            [0.3, 0.16, 0.5],
            0.03,
            1,
        ));
        for k in 0..3 {
            let z = ze - 0.15 + 0.15 * k as f32;
            b.add(p::cylinder(
                [0.0, gy + 0.4, z],
                [0.0, gy + 0.55, z],
                0.04,
                8,
            ));
        }
    }
    for s in [-1.0f32, 1.0] {
        // Headers down the engine sides and headlights on stalks.
        b.add(p::tube(
            &[
                [s * 0.3, gy + 0.12, ze + 0.15],
                [s * (hw + 0.05), gy, ze + 0.1],
                [s * (hw + 0.05), body.clearance, ze - 0.5],
            ],
            0.04,
            8,
        ));
        b.add(p::sphere([s * (hw + 0.05), gy + 0.05, zg + 0.05], 0.1, 12));
    }
}

/// Dune buggy / sand rail: an exposed tube frame and roll cage over two seats, long-
/// travel suspension arms, big balloon tyres (r 0.33–0.4 m, rears larger), a rear
/// engine; 3.2–3.9 m long, 1.6–1.9 m wide, 1.5–1.8 m high.
fn buggy(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(3.2, 3.9);
    let rf = rng.range(0.32, 0.36);
    let rr = rng.range(0.36, 0.42);
    let (wf, wr) = (rng.range(0.25, 0.3), rng.range(0.32, 0.4));
    let half = rng.range(0.8, 0.95);
    let zf = 0.5 * len - rf - 0.05;
    let zr = -0.5 * len + rr + 0.05;
    let floor = rng.range(0.35, 0.45);
    let top = rng.range(1.5, 1.75);
    let fw = 0.45;
    // Floor pan and the lower frame rails.
    b.add(p::cuboid(
        [-fw, floor - 0.04, zr + 0.2],
        [fw, floor, zf - 0.4],
    ));
    let tr = 0.03;
    for s in [-1.0f32, 1.0] {
        let x = s * fw;
        b.add(p::tube(
            &[
                [x, floor, zr - 0.1],
                [x, floor, zf - 0.5],
                [x * 0.5, floor + 0.2, zf + 0.15],
            ],
            tr,
            8,
        ));
        // Cage side: from the floor behind the seats up over the cockpit to the nose.
        b.add(p::tube(
            &[
                [x, floor, zr + 0.3],
                [x * 0.9, top - 0.05, zr + 0.55],
                [x * 0.9, top, zr + 0.9],
                [x * 0.85, top - 0.05, zf - 0.9],
                [x * 0.6, floor + 0.45, zf - 0.1],
                [x * 0.5, floor + 0.2, zf + 0.15],
            ],
            tr,
            8,
        ));
    }
    for z in [zr + 0.9, zf - 0.9] {
        b.add(p::cylinder([-0.9 * fw, top, z], [0.9 * fw, top, z], tr, 8));
    }
    b.add(p::cylinder(
        [-0.5 * fw, floor + 0.2, zf + 0.15],
        [0.5 * fw, floor + 0.2, zf + 0.15],
        tr,
        8,
    ));
    // Seats and the rear engine.
    let zs = zr + rng.range(0.9, 1.1);
    for s in [-1.0f32, 1.0] {
        b.add(p::rounded_box(
            [s * 0.22, floor + 0.1, zs],
            [0.38, 0.16, 0.4],
            0.05,
            1,
        ));
        b.add(p::rounded_box(
            [s * 0.22, floor + 0.4, zs - 0.22],
            [0.38, 0.6, 0.1],
            0.04,
            1,
        ));
    }
    b.add(p::rounded_box(
        [0.0, floor + 0.25, zr + 0.05],
        [0.6, 0.45, 0.5],
        0.05,
        1,
    ));
    if rng.chance(0.5) {
        // Front fibreglass nose panel (Manx style).
        b.add(p::ellipsoid(
            [0.0, floor + 0.25, zf - 0.2],
            [fw * 0.9, 0.22, 0.55],
            16,
        ));
    }
    // Wheels on suspension arms.
    for (z, r, w) in [(zf, rf, wf), (zr, rr, wr)] {
        let x = half + 0.5 * w - 0.1;
        for s in [-1.0f32, 1.0] {
            b.add(wheel([s * x, r, z], r, w, s));
            for dy in [-0.05f32, 0.08] {
                b.add(p::cylinder(
                    [s * 0.9 * fw, floor + dy, z],
                    [s * (x - 0.5 * w), r + dy, z],
                    0.025,
                    6,
                ));
            }
        }
    }
}

/// Open-wheel single-seater (formula style): a needle nose, a narrow monocoque with
/// side pods, fully exposed wheels (front r ≈ 0.33 m, rear ≈ 0.36 m, overall width
/// 1.9–2.0 m), front and rear wings; length 4.8–5.6 m, height ≈ 0.95 m at the airbox.
fn open_wheel(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(4.8, 5.6);
    let rf = rng.range(0.32, 0.34);
    let rr = rng.range(0.35, 0.37);
    let (wf, wr) = (rng.range(0.28, 0.32), rng.range(0.36, 0.42));
    let width = rng.range(1.9, 2.0);
    let zf = 0.5 * len - rng.range(0.65, 0.85);
    let zr = -0.5 * len + rng.range(0.5, 0.7);
    let pod = rng.range(0.45, 0.6);
    let e = rng.range(2.4, 3.2);
    // Monocoque stations from the tail to the nose: (z, centre y, half height, half width).
    let stations = [
        (-0.5 * len + 0.3, 0.33, 0.08, 0.1),
        (zr + 0.1, 0.35, 0.14, 0.2),
        (zr + 0.8, 0.36, 0.2, pod * 0.8),
        (zf - 1.6, 0.36, 0.22, pod),
        (zf - 1.0, 0.4, 0.2, 0.28),
        (zf, 0.32, 0.1, 0.14),
        (0.5 * len - 0.15, 0.22, 0.05, 0.08),
    ];
    let mut secs: Vec<Vec<V3>> = stations
        .iter()
        .map(|&(z, y, hh, hw)| {
            p::superellipse([0.0, y, z], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], hh, hw, e, 20)
        })
        .collect();
    secs.push(vec![[0.0, 0.2, 0.5 * len - 0.05]]);
    b.add(p::loft(&secs));
    // Engine cover / airbox behind the driver, and the helmet.
    let zc = zf - rng.range(1.35, 1.5);
    b.add(p::ellipsoid(
        [0.0, 0.55, zc - 0.6],
        [0.14, rng.range(0.3, 0.38), 0.75],
        16,
    ));
    b.add(p::sphere([0.0, 0.62, zc], 0.13, 12));
    if rng.chance(0.6) {
        // Halo.
        let path = [
            [-0.25, 0.5, zc - 0.15],
            [-0.2, 0.72, zc + 0.1],
            [0.0, 0.75, zc + 0.35],
            [0.2, 0.72, zc + 0.1],
            [0.25, 0.5, zc - 0.15],
        ];
        b.add(p::tube(&path, 0.025, 8));
    }
    // Front wing with end plates ahead of the front wheels.
    let hw = 0.5 * width;
    let (fz0, fz1) = (zf + rf + 0.05, 0.5 * len);
    b.add(p::cuboid([-hw, 0.07, fz0], [hw, 0.1, fz1]));
    b.add_mirrored_x(p::cuboid([hw - 0.02, 0.05, fz0], [hw, 0.25, fz1]));
    // Rear wing with end plates behind the rear axle.
    let rw = rng.range(0.45, 0.52);
    let (rz0, rz1) = (-0.5 * len, -0.5 * len + rng.range(0.3, 0.4));
    let ry = rng.range(0.82, 0.92);
    b.add(p::cuboid([-rw, ry - 0.03, rz0], [rw, ry, rz1]));
    b.add(p::cuboid(
        [-rw, ry - 0.2, rz0 + 0.05],
        [rw, ry - 0.17, rz1 - 0.05],
    ));
    b.add_mirrored_x(p::cuboid([rw, 0.45, rz0], [rw + 0.02, ry + 0.05, rz1]));
    b.add(p::cuboid([-0.03, 0.35, rz0 + 0.05], [0.03, ry - 0.03, rz1]));
    // Wheels on wishbones.
    for (z, r, w) in [(zf, rf, wf), (zr, rr, wr)] {
        let x = hw - 0.5 * w;
        for s in [-1.0f32, 1.0] {
            b.add(wheel([s * x, r, z], r, w, s));
            for dy in [-0.08f32, 0.08] {
                b.add(p::cylinder(
                    [s * 0.12, 0.33 + dy, z],
                    [s * (x - 0.5 * w), r + dy, z],
                    0.02,
                    6,
                ));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::extra::testing::*;
    use super::*;

    #[test]
    fn seeds_are_valid_deterministic_and_fit_the_cube() {
        check_class_seeds("car");
    }

    #[test]
    fn every_subtype_stands_on_its_wheels() {
        check_subtypes(&SUBTYPES, generate_kind, |kind, _m, lo, hi, what| {
            let (w, h, l) = (ext(lo, hi, 0), ext(lo, hi, 1), ext(lo, hi, 2));
            assert!(
                lo[1].abs() < 1e-3,
                "{what}: lowest point {} (wheels on y = 0)",
                lo[1]
            );
            assert!(l > w && l > h, "{what}: {w} × {h} × {l}");
            // Up to the bus's mirrors on their arms.
            assert!((1.5..=3.3).contains(&w), "{what}: width {w}");
            assert!((lo[0] + hi[0]).abs() < 0.05, "{what}: asymmetric");
            match SUBTYPES[kind] {
                "sports_car" | "race_car" | "open_wheel" | "stock_car" => {
                    assert!(h < 1.45, "{what}: {h} m high")
                }
                "limousine" => assert!(l > 5.5 && l < 8.2, "{what}: limousine {l} m long"),
                "bus" | "truck" => assert!(h > 2.4 && l > 6.0, "{what}: {h} × {l}"),
                _ => assert!(
                    (0.9..=2.9).contains(&h) && (3.1..=6.5).contains(&l),
                    "{what}: {h} × {l}"
                ),
            }
        });
        check_all_subtypes_drawn(&WEIGHTS);
    }

    #[test]
    fn wheel_wells_are_cut_above_the_wheels() {
        let mut rng = Rng::new(5);
        let g = Greenhouse {
            rear_base: 0.2,
            roof_rear: 0.35,
            roof_front: 0.6,
            front_base: 0.72,
            roof: 1.45,
            rear_curve: 1.0,
        };
        let lower = vec![[0.0, 0.8], [0.05, 0.95], [0.72, 0.95], [1.0, 0.7]];
        let body = car_body(&mut rng, 4.6, 0.9, 0.15, 0.32, (0.22, 0.18), lower, g, 0.78);
        let (zf, r) = body.wheels[0];
        let u = body.u(zf);
        let arch = r + 1.12 * r;
        let sec = body.section(u, Some(arch));
        // The outer side stops at the arch top, the inner body continues down.
        let lowest_outer = sec
            .iter()
            .filter(|p| p[0] > body.hw - 0.01)
            .map(|p| p[1])
            .fold(f32::INFINITY, f32::min);
        assert!(
            (lowest_outer - arch).abs() < 1e-4,
            "{lowest_outer} vs {arch}"
        );
        let plain = body.section(0.5, None);
        let lowest_plain = plain
            .iter()
            .filter(|p| p[0] > body.hw - 0.05)
            .map(|p| p[1])
            .fold(f32::INFINITY, f32::min);
        assert!(lowest_plain < 0.15 + 0.1, "{lowest_plain}");
        assert_eq!(sec.len(), plain.len());
        // Roof over the cabin, none over the hood.
        assert!((body.top(0.5) - 1.45).abs() < 1e-4 && body.glass_height(0.9) == 0.0);
    }
}
