//! Boats and ships ([`SUBTYPES`]): rowing boats, sailing dinghies, canoes, kayaks,
//! outrigger canoes, gondolas, sloops and ketches, catamarans, speedboats, cabin
//! cruisers, motor yachts, fishing trawlers, tugs, ferries, cruise liners, container
//! ships, tankers, freighters with cranes, warships, aircraft carriers, landing craft,
//! submarines, paddle steamers, pontoon boats and square-rigged tall ships, with
//! proportions from real ranges documented at each generator.
//!
//! Built in metres, keel at y ≈ 0, bow towards +z. A hull is a loft of sections along
//! its length: an outer skin (round, V or flat-bottomed with chines, or a ship's box
//! section with a tight bilge) and an inner skin that either closes it as a cambered
//! deck or, where the boat is open, hollows it out to a given depth with a wall
//! thickness.

use super::extra::{bezier2, pick_weighted, plate};
use super::primitives::{self as p, Builder, MeshExt, V3, vec3::*};
use crate::mesh::Mesh;
use crate::rng::Rng;
use std::f32::consts::{FRAC_PI_2, PI};

const UP: V3 = [0.0, 1.0, 0.0];

/// Names of the structurally distinct sub-types, in [`generate_kind`] order.
pub const SUBTYPES: [&str; 26] = [
    "rowboat",
    "dinghy",
    "canoe",
    "kayak",
    "outrigger",
    "gondola",
    "sloop",
    "ketch",
    "catamaran",
    "speedboat",
    "cabin_cruiser",
    "motor_yacht",
    "trawler",
    "tug",
    "ferry",
    "cruise_liner",
    "container_ship",
    "tanker",
    "freighter",
    "warship",
    "carrier",
    "landing_craft",
    "submarine",
    "paddle_steamer",
    "pontoon",
    "tall_ship",
];

/// Relative frequency of each sub-type in [`generate`]: balanced, the common small
/// craft and yachts a little more often.
pub(crate) const WEIGHTS: [f32; 26] = [
    1.0, 0.9, 1.0, 1.0, 0.7, 0.7, 1.3, 0.9, 1.0, 1.2, 1.0, 1.1, 0.9, 0.9, 0.9, 0.9, 1.0, 0.9, 0.9,
    1.0, 0.8, 0.8, 0.9, 0.8, 0.8, 0.9,
];

/// Generates one boat in world units (metres, y up, front +z), its sub-type drawn
/// from `rng` (see [`SUBTYPES`]).
pub fn generate(rng: &mut Rng) -> Mesh {
    let kind = pick_weighted(rng, &WEIGHTS);
    generate_kind(kind, rng)
}

/// Generates one boat of sub-type `kind` (index into [`SUBTYPES`]; larger values
/// are taken modulo the count) with continuous parameters drawn from `rng`.
pub fn generate_kind(kind: usize, rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    match kind % SUBTYPES.len() {
        0 => rowboat(rng, &mut b),
        1 => dinghy(rng, &mut b),
        2 => canoe(rng, &mut b),
        3 => kayak(rng, &mut b),
        4 => outrigger(rng, &mut b),
        5 => gondola(rng, &mut b),
        6 => sailboat(rng, &mut b, false),
        7 => sailboat(rng, &mut b, true),
        8 => catamaran(rng, &mut b),
        9 => speedboat(rng, &mut b),
        10 => cabin_cruiser(rng, &mut b),
        11 => motor_yacht(rng, &mut b),
        12 => tug(rng, &mut b, true),
        13 => tug(rng, &mut b, false),
        14 => ship(rng, &mut b, ShipKind::Ferry),
        15 => ship(rng, &mut b, ShipKind::Cruise),
        16 => ship(rng, &mut b, ShipKind::Container),
        17 => ship(rng, &mut b, ShipKind::Tanker),
        18 => ship(rng, &mut b, ShipKind::Freighter),
        19 => ship(rng, &mut b, ShipKind::Warship),
        20 => carrier(rng, &mut b),
        21 => landing_craft(rng, &mut b),
        22 => submarine(rng, &mut b),
        23 => paddle_steamer(rng, &mut b),
        24 => pontoon(rng, &mut b),
        _ => tall_ship(rng, &mut b),
    }
    b.finish()
}

/// The large-ship families sharing one hull.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ShipKind {
    Container,
    Tanker,
    Freighter,
    Cruise,
    Ferry,
    Warship,
}

/// Hull section families.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Section {
    /// Superelliptic: 2 round bilge, larger exponents approach a box (ships).
    Round(f32),
    /// V-bottom with a hard chine; deadrise angle in radians.
    Vee(f32),
    /// Flat bottom with a small chine and flared sides.
    Flat,
}

/// A parametric hull.
#[derive(Debug, Clone, Copy)]
struct Hull {
    /// Length overall; z from −len/2 (stern) to len/2 (bow).
    len: f32,
    /// Maximum half breadth.
    beam: f32,
    /// Depth from keel to sheer amidships.
    depth: f32,
    section: Section,
    /// Where the beam is greatest (fraction of the length from the stern).
    max_at: f32,
    /// Fullness of the bow in plan (1 straight, 2+ full).
    bow_full: f32,
    /// Transom half breadth / beam; `None` for a pointed (double-ended) stern.
    transom: Option<f32>,
    /// Sheer rise at the bow and at the stern, m.
    sheer_bow: f32,
    sheer_stern: f32,
    /// Height of the stem foot above the keel at the bow / depth (0 plumb, 1 all rake).
    stem_rake: f32,
    /// Keel rise at the stern / depth (rocker of double-enders, run of transoms).
    stern_rise: f32,
    /// Open region `[u0, u1]` and its depth below the sheer / depth (0 = decked).
    open: Option<(f32, f32, f32)>,
    /// Wall thickness of open boats.
    wall: f32,
    /// Deck camber (rise at the centreline), m.
    camber: f32,
}

impl Hull {
    fn z(&self, u: f32) -> f32 {
        -0.5 * self.len + u * self.len
    }

    fn u(&self, z: f32) -> f32 {
        ((z + 0.5 * self.len) / self.len).clamp(0.0, 1.0)
    }

    fn half_breadth(&self, u: f32) -> f32 {
        let m = self.max_at;
        let b = if u >= m {
            let s = ((u - m) / (1.0 - m)).clamp(0.0, 1.0);
            1.0 - s.powf(self.bow_full)
        } else {
            let s = ((m - u) / m).clamp(0.0, 1.0);
            match self.transom {
                Some(tr) => tr + (1.0 - tr) * (1.0 - s.powf(2.2)),
                None => 1.0 - s.powf(self.bow_full),
            }
        };
        (self.beam * b).max(0.004 * self.beam)
    }

    fn sheer(&self, u: f32) -> f32 {
        let f = ((u - 0.5) / 0.5).max(0.0);
        let a = ((0.5 - u) / 0.5).max(0.0);
        self.depth + self.sheer_bow * f * f + self.sheer_stern * a * a
    }

    fn keel(&self, u: f32) -> f32 {
        let f = ((u - 0.6) / 0.4).clamp(0.0, 1.0);
        let bow = self.stem_rake * self.sheer(1.0) * f.powf(2.5);
        let a = ((0.35 - u) / 0.35).clamp(0.0, 1.0);
        let stern = self.stern_rise * self.depth * a.powf(2.0);
        bow.max(stern)
    }

    /// Open depth fraction at `u`.
    fn openness(&self, u: f32) -> f32 {
        let Some((a, c, d)) = self.open else {
            return 0.0;
        };
        let ramp = 0.04;
        let s = ((u - a) / ramp)
            .clamp(0.0, 1.0)
            .min(((c - u) / ramp).clamp(0.0, 1.0));
        d * s * s * (3.0 - 2.0 * s)
    }

    /// Height of the deck (or of the inside floor where open) at `u` on the centreline.
    fn deck(&self, u: f32) -> f32 {
        let o = self.openness(u);
        let ys = self.sheer(u);
        let yk = self.keel(u) + self.wall;
        ys + self.camber * (1.0 - o) - o * (ys - yk)
    }

    /// Outer skin point on one side at parameter `t` ∈ [0, 1] (0 gunwale, 1 keel) for
    /// half breadth `b`, keel `yk` and sheer `ys`.
    fn skin(&self, t: f32, b: f32, yk: f32, ys: f32) -> [f32; 2] {
        let h = (ys - yk).max(1e-3);
        match self.section {
            Section::Round(e) => {
                let phi = FRAC_PI_2 * (1.0 - t);
                let q = 2.0 / e;
                [
                    b * phi.sin().max(0.0).powf(q),
                    yk + h * (1.0 - phi.cos().max(0.0).powf(q)),
                ]
            }
            Section::Vee(dead) => {
                let chine_x = 0.88 * b;
                let chine_y = yk + (chine_x * dead.tan()).min(0.6 * h);
                if t < 0.4 {
                    let s = t / 0.4;
                    [b + (chine_x - b) * s, ys + (chine_y - ys) * s]
                } else {
                    let s = (t - 0.4) / 0.6;
                    [chine_x * (1.0 - s), chine_y + (yk - chine_y) * s]
                }
            }
            Section::Flat => {
                let chine_x = 0.85 * b;
                let chine_y = yk + (0.08 * h).min(0.1 * b);
                if t < 0.45 {
                    let s = t / 0.45;
                    [b + (chine_x - b) * s, ys + (chine_y - ys) * s]
                } else {
                    let s = (t - 0.45) / 0.55;
                    [chine_x * (1.0 - s), chine_y + (yk - chine_y) * s.powf(0.5)]
                }
            }
        }
    }

    fn section_points(&self, u: f32, m: usize) -> Vec<V3> {
        let z = self.z(u);
        let b = self.half_breadth(u);
        let ys = self.sheer(u);
        let yk = self.keel(u).min(ys - 0.02 * self.depth);
        let o = self.openness(u);
        let mut pts = Vec::with_capacity(4 * m + 2);
        // Outer skin: starboard gunwale → keel → port gunwale.
        for i in 0..m {
            let q = self.skin(i as f32 / m as f32, b, yk, ys);
            pts.push([q[0], q[1], z]);
        }
        pts.push([0.0, yk, z]);
        for i in (0..m).rev() {
            let q = self.skin(i as f32 / m as f32, b, yk, ys);
            pts.push([-q[0], q[1], z]);
        }
        // Inner skin: port inner rim → inner keel → starboard inner rim, lifted towards a
        // cambered deck where the boat is closed.
        let t = self.wall.min(0.3 * b);
        let bi = (b - t).max(0.2 * b);
        let yki = (yk + self.wall).min(ys - 1e-3);
        let inner = |i: usize, sign: f32| -> V3 {
            let q = self.skin(i as f32 / m as f32, bi, yki, ys);
            let x = q[0];
            let deck = ys + self.camber * (1.0 - (x / b).powi(2));
            let y = deck + (q[1] - deck) * o;
            [sign * x, y, z]
        };
        for i in 0..m {
            pts.push(inner(i, -1.0));
        }
        let deck_c = ys + self.camber;
        pts.push([0.0, deck_c + (yki - deck_c) * o, z]);
        for i in (0..m).rev() {
            pts.push(inner(i, 1.0));
        }
        pts
    }

    fn mesh(&self, stations: usize, m: usize) -> Mesh {
        let mut secs = Vec::with_capacity(stations + 1);
        for k in 0..=stations {
            let s = k as f32 / stations as f32;
            // Denser at the ends.
            let u = 0.5 - 0.5 * (PI * s).cos();
            secs.push(self.section_points(u, m));
        }
        p::loft(&secs)
    }
}

/// A block superstructure with raked front and rear faces, extruded across the beam.
fn cabin(z_aft: f32, z_fore: f32, y: f32, h: f32, hw: f32, rake_f: f32, rake_r: f32) -> Mesh {
    let poly = [
        [y, z_aft],
        [y, z_fore],
        [y + h, z_fore - rake_f * h],
        [y + h, z_aft + rake_r * h],
    ];
    p::extrude(&poly, p::Plane::YZ, -hw, hw)
}

/// A mast from `base` up `h`, with optional boom aft of length `boom` at height `boom_y`.
fn add_mast(b: &mut Builder, base: V3, h: f32, r: f32) {
    b.add(p::frustum(base, add(base, [0.0, h, 0.0]), r, 0.6 * r, 8));
}

/// Bermuda rig: mast, boom, mainsail and jib (or furled sails).
#[allow(clippy::too_many_arguments)]
fn add_sloop_rig(
    rng: &mut Rng,
    b: &mut Builder,
    deck_y: f32,
    mast_z: f32,
    mast_h: f32,
    boom: f32,
    bow_z: f32,
    bow_y: f32,
) {
    let r = 0.012 * mast_h;
    add_mast(b, [0.0, deck_y, mast_z], mast_h, r);
    let boom_y = deck_y + rng.range(0.08, 0.14) * mast_h;
    let swing = rng.range(-0.4, 0.4);
    let dir = rotate([0.0, 0.0, -1.0], UP, swing);
    let boom_end = add([0.0, boom_y, mast_z], scale(dir, boom));
    b.add(p::cylinder([0.0, boom_y, mast_z], boom_end, 0.6 * r, 8));
    let top = deck_y + mast_h * 0.97;
    if rng.chance(0.8) {
        // Mainsail: triangle from the tack, along the boom, up the mast.
        let main = plate(
            [0.0, boom_y, mast_z],
            dir,
            UP,
            &[[0.0, 0.0], [boom, 0.0], [0.0, top - boom_y]],
            0.01 * boom,
        );
        b.add(main);
        // Jib from the masthead (or seven-eighths) to the bow.
        let head = deck_y + mast_h * rng.range(0.8, 0.97);
        let tack = [0.0, bow_y, bow_z];
        let clew_z = mast_z - rng.range(0.0, 0.25) * boom;
        let clew = [
            swing.signum() * 0.25 * boom * swing.abs().sqrt(),
            deck_y + 0.05 * mast_h,
            clew_z,
        ];
        let luff = sub([0.0, head, mast_z], tack);
        let foot = sub(clew, tack);
        let n = cross(luff, foot);
        let u = normalize(foot);
        let v = normalize(cross(normalize(n), u));
        let pts = [
            [0.0, 0.0],
            [dot(foot, u), dot(foot, v)],
            [dot(luff, u), dot(luff, v)],
        ];
        b.add(plate(tack, u, v, &pts, 0.01 * boom));
    } else {
        // Sail furled on the boom, forestay only.
        b.add(p::cylinder(
            [0.0, boom_y + 0.8 * r, mast_z],
            add(boom_end, [0.0, 0.8 * r, 0.0]),
            1.5 * r,
            8,
        ));
    }
    // Forestay and backstay.
    b.add(p::cylinder(
        [0.0, top, mast_z],
        [0.0, bow_y, bow_z],
        0.15 * r,
        4,
    ));
}

/// A pulpit / guard rail along the deck edge of a hull between `u0` and `u1`.
fn add_rail(b: &mut Builder, hull: &Hull, u0: f32, u1: f32, h: f32, dx: f32) {
    let n = 14;
    let path: Vec<V3> = (0..=n)
        .map(|k| {
            let u = u0 + (u1 - u0) * k as f32 / n as f32;
            [hull.half_breadth(u) - dx, hull.sheer(u) + h, hull.z(u)]
        })
        .collect();
    let r = 0.015 * h.max(0.3);
    let rail = p::tube(&path, r, 6);
    b.add_mirrored_x(rail);
    for k in (0..=n).step_by(3) {
        let q = path[k];
        b.add_mirrored_x(p::cylinder([q[0], q[1] - h, q[2]], q, r, 4));
    }
}

fn rowboat(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(2.4, 4.5);
    let hull = Hull {
        len,
        beam: len * rng.range(0.18, 0.23),
        depth: rng.range(0.4, 0.6),
        section: if rng.chance(0.5) {
            Section::Round(rng.range(2.0, 3.0))
        } else if rng.chance(0.5) {
            Section::Vee(rng.range(0.2, 0.4))
        } else {
            Section::Flat
        },
        max_at: rng.range(0.4, 0.5),
        bow_full: rng.range(1.6, 2.4),
        transom: Some(rng.range(0.45, 0.75)),
        sheer_bow: rng.range(0.1, 0.25),
        sheer_stern: rng.range(0.0, 0.1),
        stem_rake: rng.range(0.3, 0.7),
        stern_rise: rng.range(0.1, 0.3),
        open: Some((0.03, 0.93, 1.0)),
        wall: 0.025,
        camber: 0.0,
    };
    b.add(hull.mesh(36, 8));
    // Thwarts.
    let n = rng.int(2, 3);
    for k in 0..n {
        let u = 0.2 + 0.6 * k as f32 / (n - 1).max(1) as f32;
        let y = hull.sheer(u) - 0.18;
        let w = hull.half_breadth(u) * 0.95;
        let z = hull.z(u);
        b.add(p::cuboid([-w, y - 0.03, z - 0.12], [w, y, z + 0.12]));
    }
    if rng.chance(0.6) {
        // Oars in the oarlocks.
        let u = 0.5;
        let z = hull.z(u);
        let y = hull.sheer(u) + 0.05;
        let w = hull.half_breadth(u);
        let ol = len * rng.range(0.55, 0.7);
        let sweep = rng.range(-0.6, 0.6);
        for s in [-1.0f32, 1.0] {
            let dir = normalize([s * sweep.cos(), -0.15, sweep.sin()]);
            let a = [s * (w - 0.3 * ol * 0.3), y + 0.05, z];
            let e = add_scaled(a, dir, ol);
            b.add(p::cylinder(a, e, 0.02, 6));
            let blade_c = add_scaled(a, dir, ol * 0.9);
            b.add(p::oriented_box(
                blade_c,
                [0.07, 0.008, 0.25 * ol * 0.5],
                [[dir[2], 0.0, -dir[0]], [0.0, 1.0, 0.0], dir],
            ));
            b.add(p::cylinder(
                [s * w, y - 0.05, z],
                [s * w, y + 0.05, z],
                0.015,
                6,
            ));
        }
    }
    if rng.chance(0.3) {
        // Small outboard on the transom.
        add_outboard(b, &hull, 0.35);
    }
}

/// An outboard motor hung on the transom, scaled by `s` (m of cowl height).
fn add_outboard(b: &mut Builder, hull: &Hull, s: f32) {
    let z = hull.z(0.0) - 0.3 * s;
    let y = hull.sheer(0.0);
    b.add(p::rounded_box(
        [0.0, y + 0.35 * s, z],
        [0.45 * s, 0.7 * s, 0.6 * s],
        0.12 * s,
        2,
    ));
    b.add(p::cuboid(
        [-0.08 * s, hull.keel(0.0) - 0.5 * s, z - 0.1 * s],
        [0.08 * s, y, z + 0.1 * s],
    ));
    b.add(p::cuboid(
        [-0.25 * s, hull.keel(0.0) - 0.2 * s, z - 0.3 * s],
        [0.25 * s, hull.keel(0.0) - 0.17 * s, z + 0.1 * s],
    ));
    b.add(p::cylinder(
        [0.0, hull.keel(0.0) - 0.4 * s, z - 0.2 * s],
        [0.0, hull.keel(0.0) - 0.4 * s, z + 0.1 * s],
        0.07 * s,
        8,
    ));
}

fn canoe(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(4.2, 5.8);
    let hull = Hull {
        len,
        beam: len * rng.range(0.075, 0.095),
        depth: rng.range(0.3, 0.4),
        section: Section::Round(rng.range(2.0, 2.8)),
        max_at: 0.5,
        bow_full: rng.range(1.5, 2.2),
        transom: None,
        sheer_bow: rng.range(0.12, 0.35),
        sheer_stern: rng.range(0.12, 0.35),
        stem_rake: rng.range(0.5, 0.9),
        stern_rise: rng.range(0.3, 0.8),
        open: Some((0.06, 0.94, 1.0)),
        wall: 0.015,
        camber: 0.0,
    };
    b.add(hull.mesh(40, 8));
    let n = rng.int(1, 3);
    for k in 0..n {
        let u = if n == 1 {
            0.5
        } else {
            0.25 + 0.5 * k as f32 / (n - 1) as f32
        };
        let y = hull.sheer(u) - 0.04;
        let w = hull.half_breadth(u) * 0.98;
        let z = hull.z(u);
        b.add(p::cuboid([-w, y - 0.025, z - 0.04], [w, y, z + 0.04]));
    }
    if rng.chance(0.5) {
        // A paddle resting across the gunwales.
        let z = hull.z(rng.range(0.3, 0.7));
        let y = hull.sheer(0.5) + 0.03;
        let a = [-0.6, y, z - 0.5];
        let e = [0.5, y, z + 0.5];
        b.add(p::cylinder(a, e, 0.015, 6));
        let d = normalize(sub(e, a));
        b.add(p::oriented_box(
            add_scaled(e, d, 0.2),
            [0.09, 0.01, 0.25],
            [[d[2], 0.0, -d[0]], UP, d],
        ));
    }
}

fn kayak(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(3.0, 5.5);
    let hull = Hull {
        len,
        beam: rng.range(0.28, 0.36),
        depth: rng.range(0.22, 0.3),
        section: if rng.chance(0.5) {
            Section::Round(rng.range(2.0, 2.6))
        } else {
            Section::Vee(rng.range(0.2, 0.35))
        },
        max_at: rng.range(0.45, 0.55),
        bow_full: rng.range(1.3, 2.0),
        transom: None,
        sheer_bow: rng.range(0.03, 0.12),
        sheer_stern: rng.range(0.0, 0.08),
        stem_rake: rng.range(0.5, 0.9),
        stern_rise: rng.range(0.4, 0.8),
        open: None,
        wall: 0.01,
        camber: rng.range(0.06, 0.14),
    };
    b.add(hull.mesh(40, 8));
    // Cockpit coaming.
    let u = rng.range(0.42, 0.5);
    let z = hull.z(u);
    let y = hull.sheer(u) + hull.camber * 0.9;
    let a = rng.range(0.35, 0.5);
    let w = hull.half_breadth(u) * 0.7;
    let ring: Vec<V3> = (0..24)
        .map(|k| {
            let t = 2.0 * PI * k as f32 / 24.0;
            [w * t.cos(), y + 0.02 * (1.0 + t.sin()), z + a * t.sin()]
        })
        .collect();
    b.add(p::tube_loop(&ring, 0.025, 6));
    // The seated paddler's torso or a seat back, sometimes.
    if rng.chance(0.3) {
        b.add(p::cuboid(
            [-0.6 * w, y - 0.1, z - 0.8 * a],
            [0.6 * w, y + 0.2, z - 0.7 * a],
        ));
    }
    if rng.chance(0.4) {
        // Double-bladed paddle lying on the deck.
        let pl = rng.range(2.0, 2.4);
        let zz = z + a + 0.2;
        let yy = hull.sheer(hull.u(zz)) + hull.camber + 0.03;
        b.add(p::cylinder(
            [-0.5 * pl, yy, zz],
            [0.5 * pl, yy, zz],
            0.015,
            6,
        ));
        for s in [-1.0f32, 1.0] {
            b.add(p::oriented_box(
                [s * 0.45 * pl, yy, zz],
                [0.22, 0.008, 0.08],
                [[1.0, 0.0, 0.0], UP, [0.0, 0.0, 1.0]],
            ));
        }
    }
}

/// A fin keel with optional bulb and a spade rudder under a hull.
fn add_keel_rudder(rng: &mut Rng, b: &mut Builder, hull: &Hull) {
    let kd = hull.depth * rng.range(1.0, 1.8);
    let kc = hull.len * rng.range(0.15, 0.3);
    let kz = hull.z(0.5);
    let k0 = hull.keel(0.5);
    let long = rng.chance(0.3);
    let (root, tip) = if long {
        (kc * 2.0, kc * 1.5)
    } else {
        (kc, kc * 0.6)
    };
    let poly = [
        [k0 + 0.05, kz + 0.5 * root],
        [k0 + 0.05, kz - 0.5 * root],
        [k0 - kd, kz - 0.5 * root + (root - tip) * 0.3],
        [k0 - kd, kz + 0.5 * root - (root - tip) * 0.7],
    ];
    let t = 0.05 * kc.max(0.5);
    b.add(p::extrude(&poly, p::Plane::YZ, -t, t));
    if !long && rng.chance(0.5) {
        b.add(p::ellipsoid(
            [0.0, k0 - kd, kz - 0.1 * tip],
            [2.5 * t, 2.5 * t, 0.6 * tip],
            12,
        ));
    }
    let rz = hull.z(0.08);
    let rk = hull.keel(0.08);
    let rd = kd * 0.6;
    let rc = kc * 0.35;
    let rp = [
        [rk + 0.1, rz + 0.5 * rc],
        [rk + 0.1, rz - 0.5 * rc],
        [rk - rd, rz - 0.4 * rc],
        [rk - rd, rz + 0.3 * rc],
    ];
    b.add(p::extrude(&rp, p::Plane::YZ, -0.6 * t, 0.6 * t));
}

fn sailboat(rng: &mut Rng, b: &mut Builder, ketch: bool) {
    let len = rng.range(6.0, 15.0);
    let hull = Hull {
        len,
        beam: len * rng.range(0.13, 0.17),
        depth: len * rng.range(0.08, 0.1),
        section: if rng.chance(0.6) {
            Section::Round(rng.range(2.0, 2.6))
        } else {
            Section::Vee(rng.range(0.25, 0.45))
        },
        max_at: rng.range(0.35, 0.5),
        bow_full: rng.range(1.6, 2.4),
        transom: if rng.chance(0.8) {
            Some(rng.range(0.45, 0.8))
        } else {
            None
        },
        sheer_bow: len * rng.range(0.01, 0.025),
        sheer_stern: len * rng.range(0.0, 0.01),
        stem_rake: rng.range(0.4, 0.8),
        stern_rise: rng.range(0.4, 0.7),
        open: Some((0.04, rng.range(0.22, 0.3), 0.4)),
        wall: 0.04,
        camber: len * 0.006,
    };
    b.add(hull.mesh(40, 8));
    add_keel_rudder(rng, b, &hull);
    // Cabin trunk.
    let (ua, uf) = (rng.range(0.3, 0.36), rng.range(0.55, 0.68));
    let ch = hull.depth * rng.range(0.25, 0.45);
    let y = hull.sheer(0.45);
    let hw = hull.half_breadth(0.5) * rng.range(0.55, 0.7);
    b.add(cabin(
        hull.z(ua),
        hull.z(uf),
        y,
        ch,
        hw,
        rng.range(0.8, 2.0),
        rng.range(0.0, 0.3),
    ));
    let deck_y = y + hull.camber;
    let mast_u = rng.range(0.55, 0.62);
    let mast_h = len * rng.range(1.1, 1.5);
    let boom = len * rng.range(0.32, 0.42);
    add_sloop_rig(
        rng,
        b,
        deck_y,
        hull.z(mast_u),
        mast_h,
        boom,
        hull.z(1.0) - 0.05,
        hull.sheer(1.0),
    );
    if ketch {
        let mz = hull.z(0.18);
        let mh = mast_h * 0.6;
        add_mast(b, [0.0, hull.sheer(0.18), mz], mh, 0.01 * mast_h);
        let by = hull.sheer(0.18) + 0.1 * mh;
        b.add(plate(
            [0.0, by, mz],
            [0.0, 0.0, -1.0],
            UP,
            &[[0.0, 0.0], [boom * 0.5, 0.0], [0.0, 0.85 * mh]],
            0.01 * boom,
        ));
    }
    if rng.chance(0.6) {
        add_rail(b, &hull, 0.05, 0.92, 0.6, 0.05);
    }
}

fn speedboat(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(4.5, 9.0);
    let hull = Hull {
        len,
        beam: len * rng.range(0.17, 0.21),
        depth: len * rng.range(0.1, 0.13),
        section: Section::Vee(rng.range(0.3, 0.45)),
        max_at: rng.range(0.3, 0.45),
        bow_full: rng.range(1.6, 2.4),
        transom: Some(rng.range(0.8, 0.95)),
        sheer_bow: len * rng.range(0.01, 0.03),
        sheer_stern: 0.0,
        stem_rake: rng.range(0.55, 0.85),
        stern_rise: 0.0,
        open: Some((0.06, rng.range(0.55, 0.7), rng.range(0.45, 0.6))),
        wall: 0.05,
        camber: 0.05,
    };
    b.add(hull.mesh(40, 8));
    let open = hull.open.map(|o| o.1).unwrap_or(0.6);
    // Windscreen: three panels raked back at the front of the cockpit.
    let u = open - 0.06;
    let z = hull.z(u);
    let y = hull.sheer(u);
    let w = hull.half_breadth(u) * 0.9;
    let h = rng.range(0.3, 0.5);
    let rake = rng.range(0.6, 1.2);
    b.add(plate(
        [0.0, y, z],
        [1.0, 0.0, 0.0],
        normalize([0.0, 1.0, -rake]),
        &[
            [-0.5 * w, 0.0],
            [0.5 * w, 0.0],
            [0.45 * w, h],
            [-0.45 * w, h],
        ],
        0.02,
    ));
    for s in [-1.0f32, 1.0] {
        let a = [s * 0.5 * w, y, z];
        let c = [s * w, y, z - 0.5];
        let side = sub(c, a);
        b.add(plate(
            a,
            normalize(side),
            normalize([0.0, 1.0, -rake * 0.3]),
            &[
                [0.0, 0.0],
                [length(side), 0.0],
                [length(side) * 0.8, h * 0.8],
                [0.0, h],
            ],
            0.02,
        ));
    }
    // Seats.
    let floor = hull.deck(0.35);
    for s in [-1.0f32, 1.0] {
        let zc = hull.z(open - 0.18);
        b.add(p::rounded_box(
            [s * 0.35 * w, floor + 0.25, zc],
            [0.5, 0.5, 0.5],
            0.08,
            2,
        ));
        b.add(p::rounded_box(
            [s * 0.35 * w, floor + 0.7, zc - 0.25],
            [0.5, 0.6, 0.12],
            0.05,
            2,
        ));
    }
    b.add(p::rounded_box(
        [0.0, floor + 0.25, hull.z(0.15)],
        [1.6 * w, 0.5, 0.6],
        0.08,
        2,
    ));
    if rng.chance(0.7) {
        add_outboard(b, &hull, rng.range(0.5, 0.8));
    }
    if rng.chance(0.35) {
        // T-top / bimini.
        let zc = hull.z(open - 0.25);
        let top = floor + rng.range(1.9, 2.2);
        for s in [-1.0f32, 1.0] {
            b.add(p::cylinder(
                [s * 0.6 * w, floor, zc + 0.3],
                [s * 0.6 * w, top, zc + 0.3],
                0.03,
                6,
            ));
            b.add(p::cylinder(
                [s * 0.6 * w, floor, zc - 0.6],
                [s * 0.6 * w, top, zc - 0.6],
                0.03,
                6,
            ));
        }
        b.add(p::rounded_box(
            [0.0, top, zc - 0.15],
            [1.5 * w, 0.06, 1.6],
            0.02,
            1,
        ));
    }
}

fn motor_yacht(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(10.0, 30.0);
    let hull = Hull {
        len,
        beam: len * rng.range(0.12, 0.16),
        depth: len * rng.range(0.09, 0.12),
        section: Section::Vee(rng.range(0.25, 0.4)),
        max_at: rng.range(0.35, 0.45),
        bow_full: rng.range(1.6, 2.4),
        transom: Some(rng.range(0.75, 0.92)),
        sheer_bow: len * rng.range(0.015, 0.03),
        sheer_stern: 0.0,
        stem_rake: rng.range(0.5, 0.8),
        stern_rise: 0.0,
        open: None,
        wall: 0.05,
        camber: len * 0.004,
    };
    b.add(hull.mesh(40, 8));
    let tiers = rng.int(1, 3);
    let mut ua = rng.range(0.12, 0.22);
    let mut uf = rng.range(0.62, 0.75);
    let mut y = hull.sheer(0.4) + hull.camber;
    let mut hw = hull.half_breadth(0.45) * rng.range(0.8, 0.95);
    for k in 0..tiers {
        let h = hull.depth * rng.range(0.45, 0.7) * if k == 0 { 1.2 } else { 1.0 };
        b.add(cabin(
            hull.z(ua),
            hull.z(uf),
            y,
            h,
            hw,
            rng.range(0.8, 2.5),
            rng.range(0.0, 0.5),
        ));
        y += h;
        ua += rng.range(0.02, 0.08);
        uf -= rng.range(0.08, 0.18);
        hw *= rng.range(0.8, 0.95);
        if uf - ua < 0.12 {
            break;
        }
    }
    // Radar arch / mast.
    let mz = hull.z(0.5 * (ua + uf));
    if rng.chance(0.6) {
        let ah = len * rng.range(0.04, 0.07);
        let arch = bezier2(
            [-hw * 0.8, y, mz],
            [0.0, y + 2.0 * ah, mz - 0.3 * ah],
            [hw * 0.8, y, mz],
            12,
        );
        b.add(p::tube(&arch, 0.008 * len, 8));
    } else {
        add_mast(b, [0.0, y, mz], len * 0.12, 0.006 * len);
        b.add(p::cylinder(
            [0.0, y + len * 0.09, mz],
            [0.0, y + len * 0.095, mz],
            0.03 * len,
            12,
        ));
    }
    if rng.chance(0.7) {
        add_rail(b, &hull, 0.5, 0.95, 0.9, 0.1);
    }
}

/// A ship's funnel at `(z, y)`, of height `h` and radius `r`.
fn add_funnel(rng: &mut Rng, b: &mut Builder, z: f32, y: f32, h: f32, r: f32) {
    let rake = rng.range(0.0, 0.4) * h;
    let secs: Vec<Vec<V3>> = (0..3)
        .map(|k| {
            let f = k as f32 / 2.0;
            p::superellipse(
                [0.0, y + h * f, z - rake * f],
                [1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0],
                0.75 * r,
                r * 1.1,
                2.2,
                16,
            )
        })
        .collect();
    b.add(p::loft(&secs));
}

/// Large ships. Real proportions (beam / length, depth to the main deck / length):
/// container ships 200–400 m, 0.13–0.16 and ≈ 0.075–0.09; tankers 180–330 m, 0.17–0.19
/// and ≈ 0.085–0.095 (very full hulls); bulk freighters 150–300 m, ≈ 0.16–0.17 and
/// ≈ 0.09; cruise ships 200–360 m, ≈ 0.12–0.14 (hull) with 6–10 decks above;
/// ro-pax ferries 100–200 m, ≈ 0.15; destroyers and frigates 120–175 m, ≈ 0.12–0.13
/// with a fine bow.
fn ship(rng: &mut Rng, b: &mut Builder, kind: ShipKind) {
    use ShipKind::*;
    let len = match kind {
        Container => rng.range(200.0, 400.0),
        Tanker => rng.range(180.0, 330.0),
        Freighter => rng.range(150.0, 300.0),
        Cruise => rng.range(200.0, 360.0),
        Ferry => rng.range(100.0, 200.0),
        Warship => rng.range(120.0, 175.0),
    };
    let half_beam = match kind {
        Container => rng.range(0.065, 0.08),
        Tanker => rng.range(0.085, 0.095),
        Freighter => rng.range(0.08, 0.086),
        Cruise => rng.range(0.06, 0.07),
        Ferry => rng.range(0.07, 0.08),
        Warship => rng.range(0.06, 0.066),
    };
    let fine = matches!(kind, Cruise | Ferry | Warship);
    let hull = Hull {
        len,
        beam: len * half_beam,
        depth: len
            * match kind {
                Cruise => rng.range(0.06, 0.07),
                Warship => rng.range(0.075, 0.085),
                _ => rng.range(0.075, 0.095),
            },
        section: Section::Round(if fine {
            rng.range(2.5, 4.0)
        } else {
            rng.range(5.0, 10.0)
        }),
        max_at: rng.range(0.4, 0.55),
        bow_full: match kind {
            Tanker => rng.range(3.0, 3.8),
            Warship => rng.range(1.5, 1.9),
            _ => rng.range(1.8, 3.0),
        },
        transom: Some(rng.range(0.55, 0.85)),
        sheer_bow: len * rng.range(0.005, 0.02),
        sheer_stern: len * rng.range(0.0, 0.005),
        stem_rake: if kind == Warship {
            rng.range(0.4, 0.7)
        } else {
            rng.range(0.1, 0.4)
        },
        stern_rise: rng.range(0.2, 0.5),
        open: None,
        wall: 0.5,
        camber: 0.0,
    };
    b.add(hull.mesh(44, 10));
    if rng.chance(0.5) && !matches!(kind, Cruise | Ferry) {
        // Bulbous bow.
        let z = hull.z(0.985);
        b.add(p::ellipsoid(
            [0.0, hull.depth * 0.3, z],
            [hull.beam * 0.18, hull.depth * 0.22, len * 0.03],
            12,
        ));
    }
    let deck = hull.sheer(0.5);
    let w = hull.beam;
    match kind {
        // Container ship: stacks of boxes, bridge aft.
        Container => {
            let bridge_u = rng.range(0.1, 0.2);
            add_bridge_block(rng, b, &hull, bridge_u, deck);
            let rows = rng.int(5, 12);
            let (u0, u1) = (bridge_u + 0.07, 0.85);
            for k in 0..rows {
                let ua = u0 + (u1 - u0) * k as f32 / rows as f32;
                let ub = ua + (u1 - u0) / rows as f32 * 0.9;
                let hw = hull.half_breadth(ub).min(hull.half_breadth(ua)) * 0.9;
                let h = hull.depth * rng.range(0.2, 0.7);
                b.add(p::cuboid(
                    [-hw, deck, hull.z(ua)],
                    [hw, deck + h, hull.z(ub)],
                ));
            }
            add_funnel(
                rng,
                b,
                hull.z(bridge_u - 0.05),
                deck,
                hull.depth * 0.9,
                w * 0.2,
            );
        }
        // Tanker: flat deck with a catwalk and pipes, bridge aft.
        Tanker => {
            let bridge_u = rng.range(0.08, 0.15);
            add_bridge_block(rng, b, &hull, bridge_u, deck);
            let (za, zf) = (hull.z(bridge_u + 0.08), hull.z(0.9));
            b.add(p::cuboid(
                [-0.05 * w, deck, za],
                [0.05 * w, deck + 0.06 * hull.depth, zf],
            ));
            for s in [-0.3f32, 0.3] {
                b.add(p::cylinder(
                    [s * w, deck + 0.03 * hull.depth, za],
                    [s * w, deck + 0.03 * hull.depth, zf],
                    0.02 * w,
                    8,
                ));
            }
            b.add(p::cuboid(
                [-0.9 * w, deck, hull.z(0.9)],
                [0.9 * w, deck + 0.15 * hull.depth, hull.z(0.97)],
            ));
            add_funnel(
                rng,
                b,
                hull.z(bridge_u - 0.04),
                deck,
                hull.depth * 0.9,
                w * 0.18,
            );
        }
        // Bulk carrier: hatch covers and deck cranes.
        Freighter => {
            let bridge_u = rng.range(0.08, 0.14);
            add_bridge_block(rng, b, &hull, bridge_u, deck);
            let n = rng.int(4, 8);
            let (u0, u1) = (bridge_u + 0.08, 0.88);
            for k in 0..n {
                let uc = u0 + (u1 - u0) * (k as f32 + 0.5) / n as f32;
                let hl = 0.35 * (u1 - u0) / n as f32;
                let hw = hull.half_breadth(uc) * 0.6;
                b.add(p::cuboid(
                    [-hw, deck, hull.z(uc - hl)],
                    [hw, deck + 0.12 * hull.depth, hull.z(uc + hl)],
                ));
                if k < n - 1 && rng.chance(0.7) {
                    let zc = hull.z(uc + 0.5 * (u1 - u0) / n as f32);
                    let ch = hull.depth * rng.range(0.6, 1.0);
                    b.add(p::cylinder(
                        [0.0, deck, zc],
                        [0.0, deck + ch, zc],
                        0.04 * w,
                        10,
                    ));
                    b.add(p::cylinder(
                        [0.0, deck + ch * 0.9, zc],
                        [w * 0.8, deck + ch * 0.4, zc + w * 0.3],
                        0.02 * w,
                        6,
                    ));
                }
            }
            add_funnel(
                rng,
                b,
                hull.z(bridge_u - 0.04),
                deck,
                hull.depth * 0.8,
                w * 0.18,
            );
        }
        // Cruise ship / ferry: long tiered superstructure with funnels.
        Cruise | Ferry => {
            let decks = if kind == Ferry {
                rng.int(3, 5)
            } else {
                rng.int(6, 10)
            };
            let mut ua = rng.range(0.04, 0.1);
            let mut uf = rng.range(0.72, 0.82);
            let mut y = deck;
            let dh = hull.depth
                * if kind == Ferry {
                    rng.range(0.3, 0.4)
                } else {
                    rng.range(0.22, 0.3)
                };
            let mut hw = w * 0.98;
            for _ in 0..decks {
                b.add(cabin(
                    hull.z(ua),
                    hull.z(uf),
                    y,
                    dh,
                    hw,
                    rng.range(0.0, 0.8),
                    0.0,
                ));
                y += dh;
                ua += rng.range(0.0, 0.03);
                uf -= rng.range(0.0, 0.03);
                hw *= rng.range(0.94, 1.0);
            }
            // Bridge wings at the front of the second deck.
            let bz = hull.z(uf - 0.02);
            b.add(p::cuboid(
                [
                    -w * 1.1,
                    deck + 3.0 * dh.min(y - deck - dh),
                    bz - 0.01 * len,
                ],
                [w * 1.1, deck + 3.0 * dh.min(y - deck - dh) + 0.5 * dh, bz],
            ));
            let funnels = rng.int(1, 2);
            for k in 0..funnels {
                let u = 0.25 + 0.12 * k as f32;
                let fh = hull.depth * rng.range(0.6, 1.0);
                add_funnel(rng, b, hull.z(u), y, fh, w * 0.25);
            }
            // Lifeboats along the sides.
            let n = rng.int(4, 10);
            for k in 0..n {
                let u = 0.2 + 0.45 * k as f32 / n as f32;
                let yy = deck + dh * 1.5;
                for s in [-1.0f32, 1.0] {
                    b.add(p::ellipsoid(
                        [s * w * 1.02, yy, hull.z(u)],
                        [0.07 * w, 0.05 * w, 0.015 * len],
                        10,
                    ));
                }
            }
        }
        // Warship: angular superstructure, gun turrets, masts.
        Warship => {
            let (ua, uf) = (rng.range(0.25, 0.35), rng.range(0.55, 0.65));
            let h = hull.depth * rng.range(0.6, 0.9);
            b.add(cabin(hull.z(ua), hull.z(uf), deck, h, w * 0.7, 0.6, 0.6));
            b.add(cabin(
                hull.z(ua + 0.04),
                hull.z(uf - 0.05),
                deck + h,
                h * 0.7,
                w * 0.45,
                0.4,
                0.4,
            ));
            add_mast(
                b,
                [0.0, deck + 1.7 * h, hull.z(0.5 * (ua + uf))],
                hull.depth * 1.2,
                0.02 * w,
            );
            for u in [0.78f32, 0.15] {
                let z = hull.z(u);
                b.add(p::cylinder(
                    [0.0, deck, z],
                    [0.0, deck + 0.25 * h, z],
                    0.35 * w,
                    16,
                ));
                b.add(cabin(
                    z - 0.3 * w,
                    z + 0.3 * w,
                    deck + 0.25 * h,
                    0.25 * h,
                    0.25 * w,
                    0.8,
                    0.2,
                ));
                let dir = if u > 0.5 { 1.0 } else { -1.0 };
                b.add(p::cylinder(
                    [0.0, deck + 0.4 * h, z],
                    [0.0, deck + 0.45 * h, z + dir * 0.06 * len],
                    0.05 * w,
                    8,
                ));
            }
            add_funnel(
                rng,
                b,
                hull.z(ua + 0.02),
                deck + h,
                hull.depth * 0.6,
                w * 0.25,
            );
        }
    }
}

/// Accommodation block with a bridge deck on top, aft.
fn add_bridge_block(rng: &mut Rng, b: &mut Builder, hull: &Hull, u: f32, deck: f32) {
    let w = hull.half_breadth(u) * 0.9;
    let zl = hull.len * rng.range(0.04, 0.07);
    let z = hull.z(u);
    let floors = rng.int(3, 6);
    let fh = hull.depth * rng.range(0.2, 0.3);
    let mut y = deck;
    for k in 0..floors {
        let ww = if k == floors - 1 {
            w * 1.1
        } else {
            w * (1.0 - 0.05 * k as f32)
        };
        b.add(p::cuboid(
            [-ww, y, z - 0.5 * zl],
            [ww, y + fh, z + 0.5 * zl],
        ));
        y += fh;
    }
    add_mast(b, [0.0, y, z], hull.depth * 0.5, 0.01 * hull.len);
}

fn tug(rng: &mut Rng, b: &mut Builder, trawler: bool) {
    let len = rng.range(15.0, 35.0);
    let hull = Hull {
        len,
        beam: len * rng.range(0.15, 0.19),
        depth: len * rng.range(0.11, 0.14),
        section: Section::Round(rng.range(2.2, 3.5)),
        max_at: rng.range(0.4, 0.5),
        bow_full: rng.range(2.0, 3.0),
        transom: if rng.chance(0.6) {
            Some(rng.range(0.6, 0.8))
        } else {
            None
        },
        sheer_bow: len * rng.range(0.03, 0.06),
        sheer_stern: len * rng.range(0.0, 0.01),
        stem_rake: rng.range(0.3, 0.6),
        stern_rise: rng.range(0.3, 0.6),
        open: None,
        wall: 0.1,
        camber: len * 0.004,
    };
    b.add(hull.mesh(40, 8));
    let deck = hull.sheer(0.5) + hull.camber;
    let (ua, uf) = if trawler {
        (rng.range(0.55, 0.62), rng.range(0.72, 0.8))
    } else {
        (rng.range(0.35, 0.45), rng.range(0.6, 0.7))
    };
    let hw = hull.half_breadth(0.5 * (ua + uf)) * rng.range(0.6, 0.8);
    let h1 = hull.depth * rng.range(0.5, 0.8);
    b.add(cabin(hull.z(ua), hull.z(uf), deck, h1, hw, 0.2, 0.0));
    // Wheelhouse with raked windows.
    let h2 = hull.depth * rng.range(0.5, 0.7);
    let uf2 = uf - rng.range(0.0, 0.05);
    b.add(cabin(
        hull.z(uf2 - 0.12),
        hull.z(uf2),
        deck + h1,
        h2,
        hw * 0.9,
        -0.3,
        0.0,
    ));
    let top = deck + h1 + h2;
    add_mast(
        b,
        [0.0, top, hull.z(uf2 - 0.06)],
        hull.depth * rng.range(0.8, 1.4),
        0.006 * len,
    );
    if trawler {
        // A-frame gantry at the stern and booms.
        let z = hull.z(0.06);
        let ah = hull.depth * rng.range(1.0, 1.5);
        let y0 = hull.sheer(0.06);
        let w = hull.half_breadth(0.06) * 0.9;
        for s in [-1.0f32, 1.0] {
            b.add(p::cylinder(
                [s * w, y0, z],
                [s * 0.3 * w, y0 + ah, z - 0.02 * len],
                0.012 * len,
                8,
            ));
        }
        b.add(p::cylinder(
            [-0.3 * w, y0 + ah, z - 0.02 * len],
            [0.3 * w, y0 + ah, z - 0.02 * len],
            0.012 * len,
            8,
        ));
        let mz = hull.z(ua - 0.05);
        add_mast(b, [0.0, deck, mz], hull.depth * 1.6, 0.008 * len);
        for s in [-1.0f32, 1.0] {
            b.add(p::cylinder(
                [0.0, deck + hull.depth * 0.5, mz],
                [s * hull.beam * 1.8, deck + hull.depth * 1.3, mz],
                0.004 * len,
                6,
            ));
        }
    } else {
        add_funnel(
            rng,
            b,
            hull.z(ua + 0.03),
            deck + h1,
            hull.depth * 0.6,
            hull.beam * 0.18,
        );
        // Fenders: tyres along the sheer.
        let n = rng.int(4, 8);
        for k in 0..n {
            let u = 0.15 + 0.65 * k as f32 / (n - 1) as f32;
            let x = hull.half_breadth(u) + 0.03 * len * 0.3;
            let y = hull.sheer(u) - 0.25 * hull.depth;
            for s in [-1.0f32, 1.0] {
                b.add(p::torus(
                    [s * x, y, hull.z(u)],
                    [1.0, 0.0, 0.0],
                    0.012 * len,
                    0.006 * len,
                    12,
                ));
            }
        }
        // Bow fender.
        b.add(p::capsule(
            [-0.3, hull.sheer(1.0) - 0.3 * hull.depth, hull.z(1.0)],
            [0.3, hull.sheer(1.0) - 0.3 * hull.depth, hull.z(1.0)],
            0.02 * len,
            8,
        ));
    }
}

fn catamaran(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(8.0, 18.0);
    let spread = len * rng.range(0.18, 0.26);
    let hull = Hull {
        len,
        beam: len * rng.range(0.045, 0.06),
        depth: len * rng.range(0.08, 0.1),
        section: Section::Round(rng.range(2.0, 2.8)),
        max_at: rng.range(0.4, 0.5),
        bow_full: rng.range(1.2, 1.8),
        transom: if rng.chance(0.7) {
            Some(rng.range(0.5, 0.8))
        } else {
            None
        },
        sheer_bow: len * rng.range(0.0, 0.01),
        sheer_stern: 0.0,
        stem_rake: rng.range(0.0, 0.3),
        stern_rise: rng.range(0.1, 0.3),
        open: None,
        wall: 0.05,
        camber: 0.02,
    };
    let m = hull.mesh(36, 6);
    b.add(m.clone().translated([spread, 0.0, 0.0]));
    b.add(m.translated([-spread, 0.0, 0.0]));
    let deck = hull.depth * 1.05;
    let (za, zf) = (hull.z(rng.range(0.02, 0.1)), hull.z(rng.range(0.6, 0.8)));
    b.add(p::cuboid(
        [-spread, deck - 0.15 * hull.depth, za],
        [spread, deck, zf],
    ));
    if rng.chance(0.5) {
        // Cruising catamaran with a saloon and a sloop rig.
        let hw = spread * rng.range(0.7, 1.0);
        let h = hull.depth * rng.range(0.6, 0.9);
        b.add(cabin(
            za + 0.1 * len,
            zf - 0.05 * len,
            deck,
            h,
            hw,
            1.0,
            0.2,
        ));
        let mast_z = zf - 0.05 * len;
        let mh = len * rng.range(1.0, 1.3);
        add_sloop_rig(
            rng,
            b,
            deck + h,
            mast_z,
            mh,
            len * 0.35,
            hull.z(1.0),
            hull.sheer(1.0),
        );
    } else if rng.chance(0.5) {
        // Beach catamaran: trampoline and a tall rig.
        let mast_z = hull.z(0.6);
        let mh = len * rng.range(1.1, 1.4);
        add_sloop_rig(
            rng,
            b,
            deck,
            mast_z,
            mh,
            len * 0.4,
            hull.z(1.0),
            hull.sheer(1.0),
        );
    } else {
        // Motor catamaran with a two-level cabin.
        let hw = spread * 1.05;
        let h = hull.depth * rng.range(0.7, 1.0);
        b.add(cabin(za, zf, deck, h, hw, 1.5, 0.0));
        b.add(cabin(
            za + 0.15 * len,
            zf - 0.1 * len,
            deck + h,
            h * 0.8,
            hw * 0.8,
            1.5,
            0.3,
        ));
    }
}

fn outrigger(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(5.0, 9.0);
    let main = Hull {
        len,
        beam: len * rng.range(0.05, 0.07),
        depth: len * rng.range(0.06, 0.08),
        section: Section::Round(rng.range(1.8, 2.4)),
        max_at: 0.5,
        bow_full: rng.range(1.4, 2.0),
        transom: None,
        sheer_bow: len * rng.range(0.01, 0.04),
        sheer_stern: len * rng.range(0.01, 0.04),
        stem_rake: rng.range(0.6, 0.9),
        stern_rise: rng.range(0.5, 0.9),
        open: Some((0.1, 0.9, 0.9)),
        wall: 0.02,
        camber: 0.0,
    };
    b.add(main.mesh(36, 8));
    let float = Hull {
        len: len * rng.range(0.5, 0.7),
        beam: main.beam * 0.5,
        depth: main.depth * 0.6,
        open: None,
        camber: 0.01,
        ..main
    };
    let d = len * rng.range(0.25, 0.4);
    let double = rng.chance(0.3);
    let fm = float.mesh(28, 6);
    let sides: &[f32] = if double { &[-1.0, 1.0] } else { &[1.0] };
    for &s in sides {
        b.add(fm.clone().translated([s * d, 0.1 * main.depth, 0.0]));
        for u in [0.35f32, 0.62] {
            let z = main.z(u);
            let y0 = main.sheer(u) + 0.03;
            let boom = bezier2(
                [0.0, y0, z],
                [s * d * 0.6, y0 + 0.1, z],
                [s * d, float.depth * 1.1, z],
                10,
            );
            b.add(p::tube(&boom, 0.04, 6));
        }
    }
    if rng.chance(0.4) {
        // Crab-claw sail.
        let z = main.z(0.6);
        let y = main.sheer(0.6);
        let h = len * 0.7;
        add_mast(b, [0.0, y, z], h * 0.6, 0.05);
        b.add(plate(
            [0.0, y + 0.1, z + 0.3],
            [0.0, 0.0, -1.0],
            UP,
            &[[0.0, 0.0], [0.5 * h, 0.8 * h], [0.1 * h, 0.9 * h]],
            0.02,
        ));
    }
}

fn tall_ship(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(30.0, 60.0);
    let hull = Hull {
        len,
        beam: len * rng.range(0.11, 0.14),
        depth: len * rng.range(0.1, 0.13),
        section: Section::Round(rng.range(2.2, 3.0)),
        max_at: rng.range(0.45, 0.55),
        bow_full: rng.range(1.6, 2.4),
        transom: Some(rng.range(0.5, 0.7)),
        sheer_bow: len * rng.range(0.02, 0.04),
        sheer_stern: len * rng.range(0.03, 0.06),
        stem_rake: rng.range(0.4, 0.7),
        stern_rise: rng.range(0.3, 0.6),
        open: None,
        wall: 0.2,
        camber: len * 0.003,
    };
    b.add(hull.mesh(40, 8));
    // Stern castle and forecastle.
    let deck = hull.sheer(0.5);
    b.add(cabin(
        hull.z(0.0) + 0.5,
        hull.z(0.2),
        hull.sheer(0.1) - 0.2 * hull.depth,
        hull.depth * rng.range(0.3, 0.6),
        hull.half_breadth(0.1) * 0.95,
        -0.2,
        -0.1,
    ));
    if rng.chance(0.6) {
        b.add(cabin(
            hull.z(0.85),
            hull.z(0.95),
            hull.sheer(0.9) - 0.1 * hull.depth,
            hull.depth * 0.3,
            hull.half_breadth(0.88) * 0.9,
            0.0,
            0.0,
        ));
    }
    // Bowsprit.
    let bow = [0.0, hull.sheer(1.0), hull.z(1.0)];
    b.add(p::cylinder(
        add(bow, [0.0, -0.05 * len, -0.05 * len]),
        add(bow, [0.0, 0.08 * len, 0.2 * len]),
        0.006 * len,
        8,
    ));
    let masts = rng.int(2, 3);
    let mh = len * rng.range(0.7, 1.0);
    let square = rng.chance(0.7);
    for k in 0..masts {
        let u = 0.25 + 0.5 * k as f32 / (masts - 1) as f32;
        let z = hull.z(u);
        let h =
            mh * if k == masts - 1 && masts == 3 {
                0.9
            } else {
                1.0
            } * if k == 0 && masts == 3 { 0.85 } else { 1.0 };
        add_mast(b, [0.0, deck, z], h, 0.01 * len);
        if square {
            let tiers = rng.int(3, 4);
            let belly = rng.range(0.0, 0.04) * len;
            for t in 0..tiers {
                let y0 = deck + h * (0.25 + 0.7 * t as f32 / tiers as f32);
                let sh = h * 0.7 / tiers as f32 * 0.9;
                let w = hull.beam * (1.6 - 0.3 * t as f32);
                b.add(p::cylinder(
                    [-w * 1.05, y0 + sh, z],
                    [w * 1.05, y0 + sh, z],
                    0.004 * len,
                    6,
                ));
                // A billowing square sail: a loft of three bowed rows.
                let rows: Vec<Vec<V3>> = (0..3)
                    .map(|r| {
                        let fy = r as f32 / 2.0;
                        let y = y0 + sh * fy;
                        let wr = w * (0.9 + 0.1 * fy);
                        let bz = belly * (1.0 - (2.0 * fy - 1.0).powi(2) * 0.5);
                        let mut row = Vec::new();
                        for i in 0..7 {
                            let fx = i as f32 / 6.0 * 2.0 - 1.0;
                            row.push([wr * fx, y, z + 0.003 * len + bz * (1.0 - fx * fx)]);
                        }
                        for i in (0..7).rev() {
                            let fx = i as f32 / 6.0 * 2.0 - 1.0;
                            row.push([
                                wr * fx,
                                y,
                                z + 0.003 * len + bz * (1.0 - fx * fx) - 0.004 * len,
                            ]);
                        }
                        row
                    })
                    .collect();
                b.add(p::loft(&rows));
            }
        } else {
            // Gaff-rigged fore-and-aft sails.
            let boom = len * 0.22;
            let by = deck + 0.08 * h;
            b.add(plate(
                [0.0, by, z - 0.5],
                [0.0, 0.0, -1.0],
                UP,
                &[
                    [0.0, 0.0],
                    [boom, 0.0],
                    [boom * 0.7, 0.6 * h],
                    [0.0, 0.7 * h],
                ],
                0.004 * len,
            ));
        }
    }
    // Jibs to the bowsprit.
    let fz = hull.z(0.75);
    let tip = add(bow, [0.0, 0.08 * len, 0.2 * len]);
    let head = [0.0, deck + mh * 0.8, fz];
    let foot = [0.0, deck + 0.05 * len, fz + 0.05 * len];
    let u = normalize(sub(tip, foot));
    let hv = sub(head, foot);
    let v = normalize(sub(hv, scale(u, dot(hv, u))));
    b.add(plate(
        foot,
        u,
        v,
        &[
            [0.0, 0.0],
            [length(sub(tip, foot)), 0.0],
            [dot(hv, u), dot(hv, v)],
        ],
        0.004 * len,
    ));
}

fn pontoon(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(6.0, 9.0);
    let tubes = if rng.chance(0.3) { 3 } else { 2 };
    let r = rng.range(0.3, 0.4);
    let w = rng.range(1.1, 1.3);
    let xs: Vec<f32> = if tubes == 3 {
        vec![-w, 0.0, w]
    } else {
        vec![-w, w]
    };
    for &x in &xs {
        b.add(p::cylinder([x, r, -0.5 * len], [x, r, 0.4 * len], r, 16));
        b.add(p::cone([x, r, 0.4 * len], [x, r * 1.4, 0.5 * len], r, 16));
    }
    let deck = 2.0 * r + 0.15;
    b.add(p::cuboid(
        [-w - r, deck - 0.12, -0.5 * len],
        [w + r, deck, 0.45 * len],
    ));
    // Fence panels and a bimini.
    let fh = rng.range(0.7, 0.9);
    let (za, zf) = (-0.35 * len, 0.35 * len);
    for s in [-1.0f32, 1.0] {
        b.add(p::cuboid(
            [s * (w + r) - 0.02, deck, za],
            [s * (w + r) + 0.02, deck + fh, zf],
        ));
    }
    b.add(p::cuboid(
        [-w - r, deck, zf - 0.02],
        [-0.3, deck + fh, zf + 0.02],
    ));
    b.add(p::cuboid(
        [0.3, deck, zf - 0.02],
        [w + r, deck + fh, zf + 0.02],
    ));
    // Seats.
    b.add(p::rounded_box(
        [0.0, deck + 0.25, za + 0.3],
        [2.0 * w, 0.5, 0.6],
        0.08,
        2,
    ));
    b.add(p::rounded_box(
        [-(w + r) + 0.35, deck + 0.25, 0.0],
        [0.6, 0.5, 0.4 * len],
        0.08,
        2,
    ));
    if rng.chance(0.6) {
        let top = deck + rng.range(1.8, 2.1);
        let (ba, bf) = (-0.2 * len, 0.15 * len);
        for s in [-1.0f32, 1.0] {
            for z in [ba, bf] {
                b.add(p::cylinder(
                    [s * (w + r - 0.05), deck + fh, z],
                    [s * (w + r - 0.05), top, z],
                    0.025,
                    6,
                ));
            }
        }
        b.add(p::rounded_box(
            [0.0, top, 0.5 * (ba + bf)],
            [2.0 * (w + r), 0.05, bf - ba + 0.4],
            0.02,
            1,
        ));
    }
    // Outboard.
    let z = -0.5 * len - 0.2;
    b.add(p::rounded_box(
        [0.0, deck + 0.2, z],
        [0.5, 0.6, 0.55],
        0.1,
        2,
    ));
    b.add(p::cuboid([-0.07, 0.0, z - 0.08], [0.07, deck, z + 0.08]));
}

/// Sailing dinghy (Optimist to Laser / 420 size): 2.3–4.7 m, beam ≈ 0.35–0.45 of the
/// length, open, with a single mast 1.3–1.6 lengths tall, a cat-rigged (una) sail on
/// a boom, a daggerboard and a kick-up rudder.
fn dinghy(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(2.3, 4.7);
    let hull = Hull {
        len,
        beam: len * rng.range(0.17, 0.22),
        depth: len * rng.range(0.1, 0.13),
        section: if rng.chance(0.5) {
            Section::Round(rng.range(2.2, 3.0))
        } else {
            Section::Vee(rng.range(0.15, 0.3))
        },
        max_at: rng.range(0.35, 0.45),
        bow_full: rng.range(1.6, 2.4),
        transom: Some(rng.range(0.6, 0.85)),
        sheer_bow: len * rng.range(0.01, 0.03),
        sheer_stern: 0.0,
        stem_rake: rng.range(0.4, 0.7),
        stern_rise: rng.range(0.05, 0.15),
        open: Some((0.05, rng.range(0.6, 0.8), 0.75)),
        wall: 0.02,
        camber: 0.01,
    };
    b.add(hull.mesh(36, 8));
    let mast_u = rng.range(0.68, 0.78);
    let mz = hull.z(mast_u);
    let deck = hull.sheer(mast_u);
    let mh = len * rng.range(1.3, 1.6);
    add_mast(b, [0.0, hull.keel(mast_u) + 0.02, mz], mh, 0.025);
    let boom = len * rng.range(0.6, 0.75);
    let by = deck + rng.range(0.3, 0.5);
    let swing = rng.range(-0.35, 0.35);
    let dir = rotate([0.0, 0.0, -1.0], UP, swing);
    b.add(p::cylinder(
        [0.0, by, mz],
        add([0.0, by, mz], scale(dir, boom)),
        0.02,
        6,
    ));
    // Una sail with a curved (roached) leech: a quadrilateral from the boom up the mast.
    let top = hull.keel(mast_u) + mh * 0.97 - by;
    b.add(plate(
        [0.0, by, mz],
        dir,
        UP,
        &[
            [0.0, 0.0],
            [boom, 0.0],
            [0.45 * boom, 0.55 * top],
            [0.0, top],
        ],
        0.01,
    ));
    // Daggerboard and rudder.
    let zc = hull.z(0.55);
    let kd = len * rng.range(0.2, 0.3);
    b.add(p::cuboid([-0.01, -kd, zc - 0.15], [0.01, 0.1, zc + 0.15]));
    let zt = hull.z(0.0);
    b.add(p::extrude(
        &[
            [hull.sheer(0.0) + 0.1, zt + 0.05],
            [hull.sheer(0.0) + 0.1, zt - 0.1],
            [-0.7 * kd, zt - 0.2],
            [-0.7 * kd, zt],
        ],
        p::Plane::YZ,
        -0.012,
        0.012,
    ));
}

/// Venetian gondola: ≈ 11 m long, 1.4 m beam (L/B ≈ 8), flat-bottomed, both ends swept
/// high out of the water (bow ≈ 0.7–1 m, stern ≈ 0.5 m above the sheer), the toothed
/// iron (fèro) on the bow, a rowing post (fórcola) and the standing gondolier's oar.
fn gondola(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(10.5, 11.2);
    let hull = Hull {
        len,
        beam: len * rng.range(0.06, 0.068),
        depth: rng.range(0.45, 0.55),
        section: Section::Flat,
        max_at: rng.range(0.45, 0.55),
        bow_full: rng.range(1.5, 2.0),
        transom: None,
        sheer_bow: rng.range(0.7, 1.0),
        sheer_stern: rng.range(0.45, 0.6),
        stem_rake: 0.95,
        stern_rise: 0.9,
        open: Some((0.15, 0.85, 0.8)),
        wall: 0.03,
        camber: 0.0,
    };
    b.add(hull.mesh(40, 8));
    // Fèro: a flat iron blade rising from the stem, six teeth forward and a curved top.
    let zb = hull.z(1.0);
    let yb = hull.sheer(1.0);
    let h = rng.range(0.55, 0.75);
    let mut comb: Vec<[f32; 2]> = vec![[yb - 0.1, zb - 0.25], [yb - 0.1, zb]];
    for k in 0..6 {
        let y = yb + 0.06 + k as f32 * 0.065;
        comb.push([y - 0.02, zb + 0.02]);
        comb.push([y, zb + 0.2]);
        comb.push([y + 0.025, zb + 0.02]);
    }
    comb.push([yb + h, zb + 0.15]);
    comb.push([yb + h + 0.08, zb - 0.05]);
    comb.push([yb + h - 0.05, zb - 0.25]);
    b.add(p::extrude(&comb, p::Plane::YZ, -0.015, 0.015));
    // Passenger seats amidships.
    for u in [0.45f32, 0.58] {
        let w = hull.half_breadth(u) * 0.9;
        let y = hull.deck(u) + 0.25;
        b.add(p::rounded_box(
            [0.0, y, hull.z(u)],
            [2.0 * w, 0.15, 0.5],
            0.05,
            2,
        ));
    }
    // The gondolier on the stern deck with the oar on its post.
    let zs = hull.z(0.16);
    let ys = hull.sheer(0.16);
    b.add(p::capsule(
        [0.0, ys + 0.3, zs],
        [0.0, ys + 1.4, zs],
        0.18,
        10,
    ));
    b.add(p::sphere([0.0, ys + 1.7, zs], 0.12, 10));
    let zf = hull.z(0.22);
    b.add(p::cylinder([0.0, ys, zf], [0.0, ys + 0.7, zf], 0.05, 8));
    let oar_top = [0.0, ys + 1.2, zs + 0.6];
    let blade = [0.0, -0.3, zs - 2.8];
    b.add(p::cylinder(oar_top, blade, 0.035, 6));
}

/// Cabin cruiser (8–13 m): a planing V hull, a raised cabin forward with a raked
/// windscreen, an open cockpit aft, a swim platform on the transom and often a
/// flybridge. Beam ≈ 0.3–0.35 of the length.
fn cabin_cruiser(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(8.0, 13.0);
    let hull = Hull {
        len,
        beam: len * rng.range(0.15, 0.17),
        depth: len * rng.range(0.11, 0.13),
        section: Section::Vee(rng.range(0.3, 0.4)),
        max_at: rng.range(0.35, 0.45),
        bow_full: rng.range(1.6, 2.4),
        transom: Some(rng.range(0.8, 0.92)),
        sheer_bow: len * rng.range(0.015, 0.03),
        sheer_stern: 0.0,
        stem_rake: rng.range(0.55, 0.8),
        stern_rise: 0.0,
        open: Some((0.04, rng.range(0.3, 0.38), 0.45)),
        wall: 0.05,
        camber: len * 0.004,
    };
    b.add(hull.mesh(40, 8));
    let ua = hull.open.map(|o| o.1).unwrap_or(0.35) - 0.02;
    let uf = rng.range(0.68, 0.76);
    let y = hull.sheer(0.5);
    let ch = hull.depth * rng.range(0.5, 0.7);
    let hw = hull.half_breadth(0.5) * rng.range(0.85, 0.95);
    b.add(cabin(
        hull.z(ua),
        hull.z(uf),
        y,
        ch,
        hw,
        rng.range(1.5, 2.5),
        rng.range(-0.2, 0.1),
    ));
    // Swim platform.
    let zt = hull.z(0.0);
    let wt = hull.half_breadth(0.0);
    b.add(p::cuboid(
        [-wt, 0.35 * hull.depth, zt - 0.06 * len],
        [wt, 0.42 * hull.depth, zt + 0.05],
    ));
    if rng.chance(0.5) {
        // Flybridge: a console and a bimini on the cabin roof.
        let yt = y + ch;
        let zc = hull.z(ua + 0.08);
        b.add(p::rounded_box(
            [0.0, yt + 0.4, zc],
            [1.2 * hw, 0.8, 0.12 * len],
            0.05,
            1,
        ));
        b.add(p::rounded_box(
            [0.0, yt + 1.9, zc],
            [1.6 * hw, 0.06, 0.2 * len],
            0.02,
            1,
        ));
        for s in [-1.0f32, 1.0] {
            b.add(p::cylinder(
                [s * 0.75 * hw, yt, zc - 0.08 * len],
                [s * 0.75 * hw, yt + 1.9, zc - 0.08 * len],
                0.03,
                6,
            ));
        }
    } else {
        add_mast(b, [0.0, y + ch, hull.z(0.5 * (ua + uf))], 0.12 * len, 0.03);
    }
    if rng.chance(0.7) {
        add_rail(b, &hull, 0.55, 0.97, 0.6, 0.08);
    }
}

/// Aircraft carrier: a 250–335 m hull (waterline beam ≈ 0.12 of the length) under a
/// much wider flat flight deck (≈ 0.23 of the length) with an angled landing deck to
/// port, the island on the starboard edge, and aircraft parked on deck.
fn carrier(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(250.0, 335.0);
    let hull = Hull {
        len,
        beam: len * rng.range(0.058, 0.065),
        depth: len * rng.range(0.07, 0.085),
        section: Section::Round(rng.range(3.0, 5.0)),
        max_at: rng.range(0.4, 0.5),
        bow_full: rng.range(1.6, 2.2),
        transom: Some(rng.range(0.7, 0.85)),
        sheer_bow: len * rng.range(0.005, 0.012),
        sheer_stern: 0.0,
        stem_rake: rng.range(0.3, 0.5),
        stern_rise: rng.range(0.2, 0.4),
        open: None,
        wall: 0.5,
        camber: 0.0,
    };
    b.add(hull.mesh(44, 10));
    let d0 = hull.depth * 1.05;
    let dt = hull.depth * rng.range(0.12, 0.18);
    let hw = len * rng.range(0.1, 0.12);
    let z0 = hull.z(0.0) - 0.01 * len;
    let z1 = hull.z(1.0) + 0.01 * len;
    // Flight deck: the straight deck, widened to port by the angled deck aft.
    let ang = len * rng.range(0.06, 0.09);
    let deck = [
        [-hw * 0.7, z1],
        [-hw * 0.85, hull.z(0.75)],
        [-hw - ang, hull.z(0.45)],
        [-hw - 0.6 * ang, hull.z(0.02)],
        [-hw * 0.6, z0],
        [hw * 0.9, z0],
        [hw, hull.z(0.2)],
        [hw, hull.z(0.7)],
        [hw * 0.5, z1],
    ];
    b.add(p::extrude(&deck, p::Plane::XZ, d0, d0 + dt));
    // The supporting hangar sides between the hull and the deck.
    b.add(p::cuboid(
        [-hull.beam * 0.95, hull.depth * 0.8, hull.z(0.08)],
        [hull.beam * 0.95, d0, hull.z(0.88)],
    ));
    // Island on the starboard side.
    let iz = hull.z(rng.range(0.35, 0.55));
    let ih = hull.depth * rng.range(0.9, 1.3);
    let il = len * rng.range(0.06, 0.09);
    let ix = hw * 0.85;
    let top = d0 + dt;
    b.add(p::cuboid(
        [ix - 0.03 * len, top, iz - 0.5 * il],
        [ix + 0.02 * len, top + ih, iz + 0.5 * il],
    ));
    b.add(p::cuboid(
        [ix - 0.025 * len, top + ih, iz - 0.3 * il],
        [ix + 0.015 * len, top + 1.3 * ih, iz + 0.2 * il],
    ));
    add_mast(
        b,
        [ix - 0.005 * len, top + 1.3 * ih, iz],
        0.7 * ih,
        0.004 * len,
    );
    // Parked aircraft: small delta shapes along the deck edges.
    let n = rng.int(3, 8);
    for k in 0..n {
        let z = hull.z(0.6 + 0.35 * k as f32 / n as f32);
        let x = hw * 0.55;
        let s = 0.045 * len;
        b.add(p::extrude(
            &[
                [x, z + 0.5 * s],
                [x - 0.35 * s, z - 0.4 * s],
                [x + 0.35 * s, z - 0.4 * s],
            ],
            p::Plane::XZ,
            top,
            top + 0.05 * s,
        ));
        b.add(p::cuboid(
            [x - 0.05 * s, top, z - 0.5 * s],
            [x + 0.05 * s, top + 0.12 * s, z + 0.5 * s],
        ));
    }
}

/// Landing craft (LCM / LCU): a box-shaped, flat-bottomed hull (L/B ≈ 3.5–4.5, 15–40 m),
/// an open well deck between high side walls, a full-width bow ramp (raised or
/// lowered) and the wheelhouse aft.
fn landing_craft(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(15.0, 40.0);
    let hw = 0.5 * len / rng.range(3.5, 4.5);
    let d = len * rng.range(0.09, 0.12);
    let (z0, z1) = (-0.5 * len, 0.5 * len);
    let floor = 0.4 * d;
    let rake = len * rng.range(0.08, 0.12);
    // Lower hull: flat bottom rising at the bow.
    b.add(p::extrude(
        &[[0.0, z0], [0.0, z1 - rake], [floor, z1], [floor, z0]],
        p::Plane::YZ,
        -hw,
        hw,
    ));
    // Side walls up to the gunwale.
    let t = hw * 0.08;
    let side = [[floor, z0], [floor, z1], [d, z1 - 0.02 * len], [d, z0]];
    b.add(p::extrude(&side, p::Plane::YZ, hw - t, hw));
    b.add(p::extrude(&side, p::Plane::YZ, -hw, -hw + t));
    // Stern block with the wheelhouse on it.
    let zs = z0 + len * rng.range(0.18, 0.25);
    b.add(p::cuboid([-hw, floor, z0], [hw, d, zs]));
    let wh = d * rng.range(0.6, 0.9);
    let ww = hw * rng.range(0.45, 0.7);
    b.add(p::cuboid(
        [-ww, d, z0 + 0.03 * len],
        [ww, d + wh, zs - 0.02 * len],
    ));
    add_mast(b, [0.0, d + wh, z0 + 0.08 * len], 0.8 * d, 0.008 * len);
    // Guard rails along both walls.
    for s in [-1.0f32, 1.0] {
        let rail: Vec<V3> = (0..=12)
            .map(|k| {
                [
                    s * (hw - 0.5 * t),
                    d + 0.04 * d,
                    z0 + len * k as f32 / 12.0 * 0.95,
                ]
            })
            .collect();
        b.add(p::tube(&rail, 0.01 * d + 0.02, 8));
    }
    // Bow ramp: raised (near vertical) or lowered towards the water.
    let lowered = rng.chance(0.3);
    let angle: f32 = if lowered {
        rng.range(0.9, 1.3)
    } else {
        rng.range(0.05, 0.25)
    };
    let rl = d * 1.1;
    let dir = [0.0, angle.cos(), angle.sin()];
    b.add(plate(
        [0.0, floor, z1],
        [1.0, 0.0, 0.0],
        dir,
        &[[-hw, 0.0], [hw, 0.0], [hw, rl], [-hw, rl]],
        0.06 * d,
    ));
    if rng.chance(0.5) {
        // A vehicle in the well.
        let zc = 0.5 * (zs + z1);
        b.add(p::rounded_box(
            [0.0, floor + 0.7 * d, zc],
            [hw * 0.9, 1.1 * d, 0.3 * len],
            0.05 * d,
            1,
        ));
    }
}

/// Submarine on the surface: a body of revolution with L/D ≈ 10–13 (Virginia 115 m ×
/// 10.4 m, Ohio 170 m × 12.8 m), a sail (fin) ≈ 0.6–0.9 D tall at 0.6–0.75 of the length
/// from the stern with planes, cruciform stern control surfaces and a propulsor.
fn submarine(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(70.0, 170.0);
    let r = 0.5 * len / rng.range(10.0, 13.0);
    let z0 = -0.5 * len;
    let nose = rng.range(0.12, 0.18) * len;
    let tail = rng.range(0.25, 0.32) * len;
    let mut prof: Vec<[f32; 2]> = Vec::new();
    // (radius, distance from the stern) along the axis.
    prof.push([0.04 * r, 0.0]);
    for k in 1..=8 {
        let f = k as f32 / 8.0;
        prof.push([r * (0.08 + 0.92 * (1.0 - (1.0 - f).powi(2))), tail * f]);
    }
    prof.push([r, len - nose]);
    for k in 1..8 {
        let f = k as f32 / 8.0;
        prof.push([r * (1.0 - f * f).sqrt(), len - nose + nose * f]);
    }
    prof.push([0.0, len]);
    let c = [0.0, r, z0];
    b.add(p::lathe(c, [0.0, 0.0, 1.0], &prof, 24));
    // Sail with fairwater planes.
    let sz = z0 + len * rng.range(0.6, 0.75);
    let sh = 2.0 * r * rng.range(0.6, 0.9);
    let sc = len * rng.range(0.07, 0.1);
    let st = r * 0.22;
    b.add(p::extrude(
        &[
            [1.6 * r, sz - 0.5 * sc],
            [1.6 * r, sz + 0.5 * sc],
            [2.0 * r + sh, sz + 0.35 * sc],
            [2.0 * r + sh, sz - 0.4 * sc],
        ],
        p::Plane::YZ,
        -st,
        st,
    ));
    if rng.chance(0.6) {
        let py = 2.0 * r + 0.6 * sh;
        b.add(p::cuboid(
            [-2.0 * r, py - 0.03 * r, sz],
            [2.0 * r, py + 0.03 * r, sz + 0.25 * sc],
        ));
    } else {
        // Bow planes instead.
        let pz = z0 + len - 0.8 * nose;
        b.add(p::cuboid(
            [-1.9 * r, 1.2 * r, pz - 0.04 * len],
            [1.9 * r, 1.26 * r, pz],
        ));
    }
    b.add(p::cylinder(
        [0.0, 2.0 * r + sh, sz - 0.1 * sc],
        [0.0, 2.0 * r + sh * 1.25, sz - 0.1 * sc],
        0.03 * r,
        6,
    ));
    // Cruciform stern planes and rudder.
    let fz = z0 + 0.06 * len;
    let fs = 1.1 * r;
    let fc = 0.08 * len;
    let ft = 0.05 * r;
    b.add(p::cuboid(
        [-r - fs * 0.6, r - ft, fz - 0.5 * fc],
        [r + fs * 0.6, r + ft, fz + 0.5 * fc],
    ));
    b.add(p::cuboid(
        [-ft, 0.05 * r, fz - 0.5 * fc],
        [ft, 2.0 * r + 0.6 * fs, fz + 0.5 * fc],
    ));
    // Propulsor.
    b.add(p::cylinder(
        [0.0, r, z0 - 0.02 * len],
        [0.0, r, z0 + 0.03 * len],
        0.45 * r,
        16,
    ));
}

/// Paddle steamer (river side-wheeler or stern-wheeler): a long, shallow hull (L/B ≈
/// 5–7), two or three decks of superstructure over most of the length, tall thin
/// twin funnels, and big paddle wheels (radius ≈ 0.06–0.09 of the length) in boxes on
/// the sides or one across the stern.
fn paddle_steamer(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(40.0, 90.0);
    let hull = Hull {
        len,
        beam: len * rng.range(0.075, 0.095),
        depth: len * rng.range(0.04, 0.055),
        section: Section::Round(rng.range(3.0, 5.0)),
        max_at: rng.range(0.4, 0.5),
        bow_full: rng.range(1.6, 2.2),
        transom: Some(rng.range(0.7, 0.9)),
        sheer_bow: len * rng.range(0.005, 0.015),
        sheer_stern: 0.0,
        stem_rake: rng.range(0.3, 0.6),
        stern_rise: rng.range(0.1, 0.3),
        open: None,
        wall: 0.2,
        camber: 0.0,
    };
    b.add(hull.mesh(40, 8));
    let stern_wheel = rng.chance(0.4);
    let deck = hull.sheer(0.5);
    let decks = rng.int(2, 3);
    let dh = len * rng.range(0.03, 0.04);
    let mut y = deck;
    let (mut ua, mut uf) = (if stern_wheel { 0.08 } else { 0.06 }, rng.range(0.75, 0.85));
    let mut hw = hull.beam * rng.range(0.95, 1.1);
    for _ in 0..decks {
        b.add(cabin(hull.z(ua), hull.z(uf), y, dh, hw, 0.0, 0.0));
        // Overhanging deck roof.
        b.add(p::cuboid(
            [-hw * 1.05, y + dh, hull.z(ua) - 0.01 * len],
            [hw * 1.05, y + dh + 0.004 * len, hull.z(uf) + 0.01 * len],
        ));
        y += dh + 0.004 * len;
        ua += rng.range(0.03, 0.08);
        uf -= rng.range(0.05, 0.12);
        hw *= rng.range(0.75, 0.9);
    }
    // Pilot house.
    let up = uf - 0.04;
    b.add(cabin(
        hull.z(up - 0.06),
        hull.z(up),
        y,
        dh * 0.9,
        hw * 0.5,
        0.0,
        0.0,
    ));
    // Twin tall funnels side by side forward of the wheels.
    let fz = hull.z(uf - 0.02);
    let fh = len * rng.range(0.15, 0.25);
    let fr = len * 0.012;
    for s in [-1.0f32, 1.0] {
        let x = s * hull.beam * 0.45;
        b.add(p::cylinder([x, deck, fz], [x, y + fh, fz], fr, 12));
        b.add(p::frustum(
            [x, y + fh, fz],
            [x, y + fh + 0.04 * fh, fz],
            fr * 1.6,
            fr * 1.9,
            12,
        ));
    }
    let wr = len * rng.range(0.06, 0.09);
    let ww = len * rng.range(0.05, 0.08);
    if stern_wheel {
        let z = hull.z(0.0) - wr * 0.9;
        let hwb = hull.half_breadth(0.0) * 0.9;
        b.add(p::cylinder([-hwb, wr * 0.7, z], [hwb, wr * 0.7, z], wr, 20));
        for s in [-1.0f32, 1.0] {
            b.add(p::cuboid(
                [s * hwb - 0.01 * len, 0.0, z],
                [s * hwb + 0.01 * len, deck + dh, hull.z(0.0) + 0.05 * len],
            ));
        }
    } else {
        let z = hull.z(rng.range(0.45, 0.55));
        let x = hull.beam + 0.5 * ww;
        for s in [-1.0f32, 1.0] {
            // Wheel and its semicircular box.
            b.add(p::cylinder(
                [s * (x - 0.5 * ww), deck * 0.9, z],
                [s * (x + 0.5 * ww), deck * 0.9, z],
                wr,
                20,
            ));
            b.add(p::cuboid(
                [s * hull.beam * 0.9, deck - 0.02 * len, z - 1.3 * wr],
                [s * (x + 0.5 * ww), deck, z + 1.3 * wr],
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::extra::testing::*;
    use super::*;

    #[test]
    fn seeds_are_valid_deterministic_and_fit_the_cube() {
        check_class_seeds("boat");
    }

    #[test]
    fn every_subtype_has_boat_proportions() {
        check_subtypes(&SUBTYPES, generate_kind, |kind, _m, lo, hi, what| {
            let (w, l) = (ext(lo, hi, 0), ext(lo, hi, 2));
            let name = SUBTYPES[kind];
            if name != "rowboat" {
                // Oars reach far out; everything else is longer than wide.
                assert!(l > w, "{what}: {w} wide, {l} long");
            }
            if !matches!(
                name,
                "outrigger" | "canoe" | "carrier" | "dinghy" | "sloop" | "ketch"
            ) {
                // (A single outrigger float, a paddle lying across, a carrier's angled
                // deck and island or a sailing rig's boom swung out break symmetry.)
                assert!(
                    (lo[0] + hi[0]).abs() < 0.03 * w.max(1.0),
                    "{what}: asymmetric {lo:?} {hi:?}"
                );
            }
            assert!(
                lo[1] < 0.35 * (hi[1] - lo[1]) + 0.01,
                "{what}: floats above the keel"
            );
        });
        check_all_subtypes_drawn(&WEIGHTS);
    }

    #[test]
    fn hull_sections_close_decks_and_open_cockpits() {
        let hull = Hull {
            len: 4.0,
            beam: 0.8,
            depth: 0.5,
            section: Section::Round(2.0),
            max_at: 0.45,
            bow_full: 2.0,
            transom: Some(0.6),
            sheer_bow: 0.2,
            sheer_stern: 0.0,
            stem_rake: 0.5,
            stern_rise: 0.2,
            open: Some((0.1, 0.9, 1.0)),
            wall: 0.03,
            camber: 0.0,
        };
        // Open amidships: the inside floor lies a wall thickness above the keel.
        assert!((hull.deck(0.5) - (hull.keel(0.5) + 0.03)).abs() < 1e-4);
        // Decked at the ends.
        assert!((hull.deck(0.0) - hull.sheer(0.0)).abs() < 1e-5);
        assert!((hull.half_breadth(0.0) - 0.48).abs() < 1e-4 && hull.half_breadth(1.0) < 0.01);
        let mid = hull.section_points(0.5, 8);
        assert_eq!(mid.len(), 34);
        let m = hull.mesh(30, 8);
        let (lo, hi) = m.bounds().unwrap();
        assert!((hi[0] - 0.8).abs() < 0.01 && lo[1].abs() < 1e-4 && (hi[1] - 0.7).abs() < 1e-3);
        // Hollow: much less volume than the decked version of the same hull.
        let closed = Hull { open: None, ..hull };
        let v_open = super::super::primitives::signed_volume(&m);
        let v_closed = super::super::primitives::signed_volume(&closed.mesh(30, 8));
        assert!(
            v_open > 0.0 && v_open < 0.3 * v_closed,
            "{v_open} vs {v_closed}"
        );
    }
}
