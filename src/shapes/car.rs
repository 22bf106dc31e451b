//! Cars and other road vehicles: sedans, hatchbacks, estates, SUVs and off-roaders,
//! pickups with open beds, vans, sports cars, buses and trucks (box, tanker, flatbed).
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
pub const SUBTYPES: [&str; 9] = [
    "sedan",
    "hatchback",
    "estate",
    "suv",
    "pickup",
    "van",
    "sports_car",
    "bus",
    "truck",
];

/// Relative frequency of each sub-type in [`generate`].
const WEIGHTS: [f32; 9] = [3.0, 2.0, 1.0, 2.5, 1.5, 1.5, 2.0, 1.0, 1.0];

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
        1 => hatchback(rng, &mut b),
        2 => estate(rng, &mut b),
        3 => suv(rng, &mut b),
        4 => pickup(rng, &mut b),
        5 => van(rng, &mut b),
        6 => sports_car(rng, &mut b),
        7 => bus(rng, &mut b),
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

fn sedan(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(4.3, 5.1);
    let belt = rng.range(0.9, 1.0);
    let hood = belt - rng.range(0.0, 0.08);
    let deck = belt + rng.range(-0.05, 0.02);
    let g = Greenhouse {
        rear_base: rng.range(0.17, 0.25),
        roof_rear: rng.range(0.33, 0.4),
        roof_front: rng.range(0.58, 0.64),
        front_base: rng.range(0.7, 0.74),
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
    let v2 = rng.range(0.2, 0.25);
    let v3 = rng.range(0.17, 0.21);
    let v4 = rng.range(0.72, 0.82);
    let mut body = car_body(rng, len, v0, v1, r, (v2, v3), lower, g, v4);
    let open = rng.chance(0.1);
    if open {
        body.greenhouse = None;
    }
    finish_car(rng, b, &body, false);
    if open {
        add_open_cockpit(rng, b, &body, &g);
    }
    if rng.chance(0.2) {
        add_spoiler(rng, b, &body, 0.04);
    }
    if rng.chance(0.1) {
        add_roof_rack(rng, b, &body, 0.0, 1.0);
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
                "sports_car" => assert!(h < 1.45, "{what}: sports car {h} m high"),
                "bus" | "truck" => assert!(h > 2.4 && l > 6.0, "{what}: {h} × {l}"),
                _ => assert!(
                    (1.0..=2.9).contains(&h) && (3.4..=6.5).contains(&l),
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
