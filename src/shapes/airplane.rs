//! Airplanes ([`SUBTYPES`]): narrow- and wide-body airliners, four-engine jets (with
//! a 747 hump or an A380 double deck), regional jets (rear engines and T-tail, or under
//! the wing), business jets, regional turboprops, military transports (high wing, rear
//! ramp), light aircraft (high wing with struts, or low wing), seaplanes on floats,
//! gliders, fighters (single or twin fins, deltas with canards), straight-wing and
//! swept-wing bombers, propeller warbirds, biplanes, flying wings and V-tail drones,
//! with proportions from real ranges documented at each generator.
//!
//! Built in metres, y up, nose towards +z, span along x. The fuselage is a loft of
//! superelliptic sections along a radius law; wings and tail surfaces are lofts of
//! symmetric airfoil sections ([`lifting_surface`]).

use super::extra::{Surface, lifting_surface, pick_weighted, plate, surface_station};
use super::primitives::{self as p, Builder, MeshExt, V3, vec3::*};
use crate::mesh::Mesh;
use crate::rng::Rng;
use std::f32::consts::TAU;

const SEG: usize = 20;
const SEG_S: usize = 12;
const FORWARD: V3 = [0.0, 0.0, 1.0];
const AFT: V3 = [0.0, 0.0, -1.0];
const UP: V3 = [0.0, 1.0, 0.0];

/// Names of the structurally distinct sub-types, in [`generate_kind`] order.
pub const SUBTYPES: [&str; 20] = [
    "airliner",
    "wide_body",
    "quad_jet",
    "regional_jet",
    "business_jet",
    "turboprop",
    "transport",
    "light_high_wing",
    "light_low_wing",
    "seaplane",
    "glider",
    "fighter",
    "twin_tail_fighter",
    "delta_wing",
    "bomber",
    "swept_bomber",
    "warbird",
    "biplane",
    "flying_wing",
    "drone",
];

/// Relative frequency of each sub-type in [`generate`]: balanced, airliners (the most
/// common airplane models) somewhat more often.
pub(crate) const WEIGHTS: [f32; 20] = [
    1.6, 1.2, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.8, 0.9, 1.0, 1.0, 1.0, 0.8, 0.8, 0.9, 0.9, 0.8,
    0.8,
];

/// Generates one airplane in world units (metres, y up, front +z), its sub-type drawn
/// from `rng` (see [`SUBTYPES`]).
pub fn generate(rng: &mut Rng) -> Mesh {
    let kind = pick_weighted(rng, &WEIGHTS);
    generate_kind(kind, rng)
}

/// Generates one airplane of sub-type `kind` (index into [`SUBTYPES`]; larger values
/// are taken modulo the count) with continuous parameters drawn from `rng`.
pub fn generate_kind(kind: usize, rng: &mut Rng) -> Mesh {
    let mut b = Builder::new();
    match kind % SUBTYPES.len() {
        0 => airliner(rng, &mut b, Liner::Narrow),
        1 => airliner(rng, &mut b, Liner::Wide),
        2 => airliner(rng, &mut b, Liner::Quad),
        3 => airliner(rng, &mut b, Liner::Regional),
        4 => business_jet(rng, &mut b),
        5 => turboprop(rng, &mut b, false),
        6 => turboprop(rng, &mut b, true),
        7 => light_aircraft(rng, &mut b, true, false),
        8 => light_aircraft(rng, &mut b, false, false),
        9 => light_aircraft(rng, &mut b, true, true),
        10 => glider(rng, &mut b),
        11 => fighter(rng, &mut b, Fighter::Single),
        12 => fighter(rng, &mut b, Fighter::Twin),
        13 => fighter(rng, &mut b, Fighter::Delta),
        14 => bomber(rng, &mut b),
        15 => swept_bomber(rng, &mut b),
        16 => warbird(rng, &mut b),
        17 => biplane(rng, &mut b),
        18 => flying_wing(rng, &mut b),
        _ => drone(rng, &mut b),
    }
    b.finish()
}

/// Jet airliner families.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Liner {
    /// Narrow body, two engines under the wing (A320, 737).
    Narrow,
    /// Wide body twin (777, A350, 787).
    Wide,
    /// Four engines (747, A380, A340).
    Quad,
    /// Regional jet (CRJ with rear engines and a T-tail, or E-Jet).
    Regional,
}

/// Fighter layouts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fighter {
    /// Swept wing, one fin, tailplane (F-16, Gripen without canards).
    Single,
    /// Two canted fins (F-15, F-18, F-22).
    Twin,
    /// Delta wing, tailless or with canards (Mirage, Rafale, Typhoon).
    Delta,
}

/// A fuselage: a radius law along its length and superelliptic sections.
#[derive(Debug, Clone, Copy)]
struct Fuselage {
    /// Length (z from −len/2 at the tail to +len/2 at the nose).
    len: f32,
    /// Maximum half height.
    r: f32,
    /// Half width / half height.
    width: f32,
    /// Fraction of the length taken by the nose taper.
    nose: f32,
    /// Nose shape exponent: 1 pointed cone, 2 elliptical, 3 blunt.
    nose_exp: f32,
    /// Fraction of the length taken by the tail taper.
    tail: f32,
    /// Radius at the tail end / `r`.
    tail_r: f32,
    /// 0: tail centred, 1: tail top in line with the cabin top (upswept belly).
    upsweep: f32,
    /// Section exponent (2 round, 3 boxy).
    exponent: f32,
    /// Pod-and-boom: radius fraction of a thin boom behind the pod (1 = none).
    boom: f32,
}

impl Fuselage {
    fn z(&self, t: f32) -> f32 {
        -0.5 * self.len + t * self.len
    }

    /// Radius factor in [0, 1] at `t` (0 tail end, 1 nose tip).
    fn g(&self, t: f32) -> f32 {
        let t = t.clamp(0.0, 1.0);
        let mut g: f32 = 1.0;
        if t > 1.0 - self.nose {
            let s = ((1.0 - t) / self.nose).clamp(0.0, 1.0);
            let e = self.nose_exp;
            g = g.min((1.0 - (1.0 - s).powf(e)).max(0.0).powf(1.0 / e));
        }
        if t < self.tail {
            let s = (t / self.tail).clamp(0.0, 1.0);
            let base = self.tail_r.min(self.boom);
            let f = 1.0 - (1.0 - s) * (1.0 - s);
            g = g.min(base + (1.0 - base) * f);
        }
        if self.boom < 1.0 {
            // Pod: full radius only forward of the wing; the boom behind.
            let s = ((t - 0.35) / 0.3).clamp(0.0, 1.0);
            let f = s * s * (3.0 - 2.0 * s);
            g = g.min(self.boom + (1.0 - self.boom) * f);
        }
        g
    }

    /// `(centre y, half width, half height)` of the section at `t`.
    fn section(&self, t: f32) -> (f32, f32, f32) {
        let g = self.g(t);
        let rh = self.r * g;
        // The tail sweeps up (belly rising towards the tail top), the nose droops a little.
        let yc = if t < 0.5 {
            self.upsweep * (self.r - rh)
        } else {
            -0.15 * (self.r - rh)
        };
        (yc, rh * self.width, rh)
    }

    /// Height of the top surface at `t`.
    fn top(&self, t: f32) -> f32 {
        let (yc, _, h) = self.section(t);
        yc + h
    }

    /// Height of the bottom surface at `t`.
    fn bottom(&self, t: f32) -> f32 {
        let (yc, _, h) = self.section(t);
        yc - h
    }

    fn t_of_z(&self, z: f32) -> f32 {
        ((z + 0.5 * self.len) / self.len).clamp(0.0, 1.0)
    }

    fn mesh(&self, stations: usize, points: usize) -> Mesh {
        let mut secs = Vec::with_capacity(stations + 1);
        for k in 0..stations {
            // Denser sampling near both ends.
            let u = k as f32 / stations as f32;
            let t = 0.5 - 0.5 * (std::f32::consts::PI * u).cos();
            let (yc, a, bb) = self.section(t);
            let c = [0.0, yc, self.z(t)];
            // Start at the top, run the same way for every section.
            let sec = p::superellipse(c, UP, [1.0, 0.0, 0.0], bb, a, self.exponent, points);
            secs.push(sec);
        }
        let (yc, _, _) = self.section(1.0);
        secs.push(vec![[0.0, yc, self.z(1.0)]]);
        p::loft(&secs)
    }
}

/// A mirrored pair of lifting surfaces (right half built along +x).
fn add_pair(b: &mut Builder, s: &Surface) {
    b.add_mirrored_x(lifting_surface(s, 18, 3));
}

/// The right wing's direction for a dihedral angle (radians).
fn span_dir(dihedral: f32) -> V3 {
    [dihedral.cos(), dihedral.sin(), 0.0]
}

/// A wing half with a given planform.
#[allow(clippy::too_many_arguments)]
fn wing(
    root: V3,
    span: f32,
    root_chord: f32,
    taper: f32,
    sweep_deg: f32,
    dihedral_deg: f32,
    thick: f32,
) -> Surface {
    Surface {
        root,
        span_dir: span_dir(dihedral_deg.to_radians()),
        chord_dir: AFT,
        span,
        root_chord,
        tip_chord: root_chord * taper,
        sweep: span * sweep_deg.to_radians().tan(),
        thickness: thick,
    }
}

/// A vertical fin rooted at `root` (its leading edge on the fuselage top).
fn fin(
    root: V3,
    height: f32,
    root_chord: f32,
    taper: f32,
    sweep_deg: f32,
    cant_deg: f32,
) -> Surface {
    let c = cant_deg.to_radians();
    Surface {
        root,
        span_dir: [c.sin(), c.cos(), 0.0],
        chord_dir: AFT,
        span: height,
        root_chord,
        tip_chord: root_chord * taper,
        sweep: height * sweep_deg.to_radians().tan(),
        thickness: 0.1,
    }
}

/// Winglet at the tip of a wing half (and its mirror).
fn add_winglets(b: &mut Builder, w: &Surface) {
    let (le, chord) = surface_station(w, 1.0);
    let s = Surface {
        root: le,
        span_dir: normalize([0.25, 1.0, 0.0]),
        chord_dir: AFT,
        span: chord * 0.9,
        root_chord: chord,
        tip_chord: chord * 0.4,
        sweep: chord * 0.6,
        thickness: 0.08,
    };
    add_pair(b, &s);
}

/// A jet nacelle along z, centred at `c`, radius `r`, length `len`.
fn nacelle(c: V3, r: f32, len: f32) -> Mesh {
    let prof = [
        [r * 0.45, 0.0],
        [r * 0.7, 0.12 * len],
        [r * 0.95, 0.45 * len],
        [r, 0.75 * len],
        [r * 0.9, len],
    ];
    p::lathe(add(c, [0.0, 0.0, -0.5 * len]), FORWARD, &prof, SEG)
}

/// A propeller with spinner at `c`, axis `axis` (towards the thrust), blade radius `r`.
fn add_propeller(rng: &mut Rng, b: &mut Builder, c: V3, axis: V3, r: f32, blades: usize) {
    let axis = normalize(axis);
    let hub = 0.14 * r;
    b.add(p::cone(c, add_scaled(c, axis, hub * 2.2), hub, SEG_S));
    b.add(p::cylinder(add_scaled(c, axis, -hub * 0.6), c, hub, SEG_S));
    let u0 = any_perpendicular(axis);
    let a0 = rng.range(0.0, TAU);
    let pitch = rng.range(0.3, 0.7);
    for k in 0..blades {
        let a = a0 + TAU * k as f32 / blades as f32;
        let d = rotate(u0, axis, a);
        let up = rotate(axis, d, pitch);
        let tip = add_scaled(c, d, r);
        b.add(p::beam(
            add_scaled(c, d, hub * 0.5),
            tip,
            0.1 * r,
            0.02 * r,
            up,
        ));
    }
}

/// A wheel with axle along x.
fn wheel(c: V3, r: f32, w: f32) -> Mesh {
    p::cylinder(
        add(c, [-0.5 * w, 0.0, 0.0]),
        add(c, [0.5 * w, 0.0, 0.0]),
        r,
        SEG_S + 4,
    )
}

/// Retractable-style landing gear: a nose leg and two main legs with wheels.
#[allow(clippy::too_many_arguments)]
fn add_gear(
    b: &mut Builder,
    f: &Fuselage,
    main_t: f32,
    main_x: f32,
    main_top_y: f32,
    ground: f32,
    wheel_r: f32,
    pairs: bool,
) {
    let nz = f.z(0.88);
    let ny = f.bottom(0.88);
    b.add(p::cylinder(
        [0.0, ny + 0.1 * f.r, nz],
        [0.0, ground + wheel_r, nz],
        wheel_r * 0.2,
        8,
    ));
    b.add(wheel(
        [0.0, ground + wheel_r, nz],
        wheel_r * 0.8,
        wheel_r * 0.6,
    ));
    let mz = f.z(main_t);
    for s in [-1.0f32, 1.0] {
        let x = s * main_x;
        b.add(p::cylinder(
            [x, main_top_y, mz],
            [x, ground + wheel_r, mz],
            wheel_r * 0.25,
            8,
        ));
        if pairs {
            for dx in [-0.6f32, 0.6] {
                b.add(wheel(
                    [x + dx * wheel_r, ground + wheel_r, mz],
                    wheel_r,
                    wheel_r * 0.6,
                ));
            }
        } else {
            b.add(wheel([x, ground + wheel_r, mz], wheel_r, wheel_r * 0.5));
        }
    }
}

/// Tail arrangements.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Tail {
    Conventional,
    T,
    Cruciform,
    V,
    Twin,
}

/// Adds the empennage at the rear of the fuselage; `span` scales it to the wing span,
/// `chord` to the wing chord.
fn add_tail(
    rng: &mut Rng,
    b: &mut Builder,
    f: &Fuselage,
    tail: Tail,
    span: f32,
    chord: f32,
    sweep: f32,
) {
    let t_fin = f.tail * rng.range(0.1, 0.35);
    let fin_chord = chord * rng.range(0.8, 1.2);
    let fin_h = span * rng.range(0.13, 0.2);
    let z_le = f.z(t_fin) + fin_chord * 0.9;
    let top = f.top(f.t_of_z(z_le - 0.3 * fin_chord)) - 0.05 * f.r;
    let fin_sweep = (sweep + rng.range(5.0, 20.0)).min(60.0);
    let h_span = span * rng.range(0.16, 0.22);
    let h_chord = chord * rng.range(0.55, 0.8);
    let h_sweep = sweep + rng.range(0.0, 8.0);
    match tail {
        Tail::Conventional | Tail::T | Tail::Cruciform => {
            let fs = fin(
                [0.0, top, z_le],
                fin_h,
                fin_chord,
                rng.range(0.35, 0.7),
                fin_sweep,
                0.0,
            );
            b.add(lifting_surface(&fs, 18, 3));
            let (root, dih) = match tail {
                Tail::T => {
                    let (le, c) = surface_station(&fs, 0.97);
                    (add(le, [0.0, 0.0, -0.05 * c]), rng.range(-3.0, 2.0))
                }
                Tail::Cruciform => {
                    let (le, _) = surface_station(&fs, 0.45);
                    (le, rng.range(-1.0, 3.0))
                }
                _ => {
                    let zt = f.z(t_fin) + h_chord * rng.range(0.9, 1.2);
                    let (yc, _, _) = f.section(f.t_of_z(zt));
                    ([0.0, yc, zt], rng.range(0.0, 8.0))
                }
            };
            let chord_here = if tail == Tail::Conventional {
                h_chord
            } else {
                h_chord * 0.8
            };
            add_pair(
                b,
                &wing(
                    root,
                    h_span * 0.5,
                    chord_here,
                    rng.range(0.4, 0.7),
                    h_sweep,
                    dih,
                    0.1,
                ),
            );
        }
        Tail::V => {
            let dih = rng.range(30.0, 50.0);
            let s = wing(
                [0.0, top - 0.2 * f.r, z_le],
                h_span * 0.5 * 1.1,
                fin_chord * 0.9,
                rng.range(0.4, 0.7),
                fin_sweep * 0.7,
                dih,
                0.1,
            );
            add_pair(b, &s);
        }
        Tail::Twin => {
            // H-tail: a stabiliser with fins at its tips.
            let zt = f.z(t_fin) + h_chord;
            let (yc, _, _) = f.section(f.t_of_z(zt));
            let hs = wing([0.0, yc, zt], h_span * 0.5, h_chord, 0.9, 0.0, 0.0, 0.1);
            add_pair(b, &hs);
            let (tip, c) = surface_station(&hs, 1.0);
            let fs = fin(
                add(tip, [0.0, -0.4 * fin_h, 0.1 * c]),
                fin_h * 1.1,
                c * 1.1,
                0.7,
                fin_sweep * 0.6,
                0.0,
            );
            b.add_mirrored_x(lifting_surface(&fs, 18, 3));
        }
    }
}

fn pick_tail(rng: &mut Rng, w: [f32; 5]) -> Tail {
    [
        Tail::Conventional,
        Tail::T,
        Tail::Cruciform,
        Tail::V,
        Tail::Twin,
    ][pick_weighted(rng, &w)]
}

/// Jet airliners. Real ranges: narrow bodies 30–45 m long with fuselage diameter ≈ 0.1 of
/// the length and span ≈ 0.9–1.0 of the length; wide bodies 55–76 m, diameter ≈ 0.085–0.1
/// of the length, span ≈ 0.9–1.0; regional jets 26–36 m, diameter ≈ 0.075–0.085, span
/// ≈ 0.7–0.85; wing sweep 25–37° (regional 20–27°).
fn airliner(rng: &mut Rng, b: &mut Builder, kind: Liner) {
    let len = match kind {
        Liner::Narrow => rng.range(30.0, 45.0),
        Liner::Wide => rng.range(55.0, 75.0),
        Liner::Quad => rng.range(60.0, 76.0),
        Liner::Regional => rng.range(26.0, 36.0),
    };
    let double_deck = kind == Liner::Quad && rng.chance(0.3);
    let f = Fuselage {
        len,
        r: len
            * match kind {
                Liner::Narrow => rng.range(0.048, 0.055),
                Liner::Regional => rng.range(0.038, 0.043),
                _ => rng.range(0.044, 0.05),
            },
        width: if double_deck {
            rng.range(0.8, 0.86)
        } else {
            rng.range(0.95, 1.05)
        },
        nose: rng.range(0.07, 0.11),
        nose_exp: rng.range(1.8, 2.6),
        tail: rng.range(0.22, 0.32),
        tail_r: rng.range(0.08, 0.2),
        upsweep: rng.range(0.5, 1.0),
        exponent: 2.0,
        boom: 1.0,
    };
    b.add(f.mesh(32, 24));
    let span = len
        * match kind {
            Liner::Regional => rng.range(0.7, 0.85),
            _ => rng.range(0.88, 1.05),
        };
    let chord = len * rng.range(0.14, 0.2);
    let sweep = match kind {
        Liner::Regional => rng.range(20.0, 27.0),
        _ => rng.range(25.0, 37.0),
    };
    let t_w = rng.range(0.5, 0.6);
    let (yc, _, rh) = f.section(t_w);
    let root = [0.0, yc - rng.range(0.45, 0.7) * rh, f.z(t_w)];
    let w = wing(
        root,
        0.5 * span,
        chord,
        rng.range(0.22, 0.35),
        sweep,
        rng.range(3.0, 7.0),
        0.12,
    );
    add_pair(b, &w);
    if rng.chance(0.5) {
        add_winglets(b, &w);
    }
    let rear_engines = kind == Liner::Regional && rng.chance(0.6);
    let tail = if rear_engines {
        Tail::T
    } else {
        pick_tail(rng, [8.0, 1.0, 0.0, 0.0, 0.0])
    };
    add_tail(rng, b, &f, tail, span, chord * 0.8, sweep);
    let nac_r = f.r
        * match kind {
            Liner::Wide => rng.range(0.45, 0.6),
            Liner::Quad => rng.range(0.3, 0.4),
            _ => rng.range(0.38, 0.5),
        };
    let nac_len = nac_r * rng.range(3.0, 4.5);
    if rear_engines {
        add_rear_engines(b, &f, nac_r * 0.85, nac_len, rng.range(0.22, 0.32));
    } else {
        let four = kind == Liner::Quad;
        let fracs: &[f32] = if four {
            &[0.3, 0.6]
        } else {
            &[rng.range(0.28, 0.38)]
        };
        for &fr in fracs {
            let (le, c) = surface_station(&w, fr);
            let nc = [
                le[0],
                le[1] - 1.15 * nac_r - 0.05 * c,
                le[2] + 0.35 * nac_len,
            ];
            let n = nacelle(nc, nac_r, nac_len);
            let py = p::beam(
                add(nc, [0.0, 0.6 * nac_r, -0.2 * nac_len]),
                add(le, [0.0, 0.0, -0.4 * c]),
                0.25 * nac_r,
                0.6 * c,
                UP,
            );
            b.add_mirrored_x(n);
            b.add_mirrored_x(py);
        }
        if four && !double_deck && rng.chance(0.6) {
            // Upper-deck hump (747).
            let (yc, hw, rh) = f.section(0.85);
            b.add(p::ellipsoid(
                [0.0, yc + 0.75 * rh, f.z(0.84)],
                [0.7 * hw, 0.5 * rh, 0.13 * len],
                SEG,
            ));
        }
    }
    if rng.chance(0.4) {
        let ground = f.bottom(0.5) - rng.range(0.25, 0.4) * f.r * 2.0;
        add_gear(
            b,
            &f,
            t_w - 0.08,
            0.18 * span * 0.5,
            root[1],
            ground,
            f.r * 0.25,
            kind != Liner::Regional,
        );
    }
}

/// Two engines on short pylons either side of the rear fuselage.
fn add_rear_engines(b: &mut Builder, f: &Fuselage, r: f32, len: f32, t: f32) {
    let (yc, hw, rh) = f.section(t + 0.05);
    let c = [hw + 1.25 * r, yc + 0.35 * rh, f.z(t) + 0.5 * len];
    b.add_mirrored_x(nacelle(c, r, len));
    b.add_mirrored_x(p::beam(
        [0.0, c[1], c[2] - 0.1 * len],
        [c[0], c[1], c[2] - 0.1 * len],
        0.45 * len,
        0.25 * r,
        UP,
    ));
}

fn business_jet(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(12.0, 25.0);
    let f = Fuselage {
        len,
        r: len * rng.range(0.055, 0.07),
        width: 1.0,
        nose: rng.range(0.12, 0.18),
        nose_exp: rng.range(1.5, 2.2),
        tail: rng.range(0.25, 0.35),
        tail_r: rng.range(0.08, 0.15),
        upsweep: rng.range(0.5, 0.9),
        exponent: 2.0,
        boom: 1.0,
    };
    b.add(f.mesh(32, 24));
    let span = len * rng.range(0.85, 1.05);
    let chord = len * rng.range(0.12, 0.17);
    let sweep = rng.range(15.0, 32.0);
    let t_w = rng.range(0.45, 0.55);
    let (yc, _, rh) = f.section(t_w);
    let w = wing(
        [0.0, yc - 0.6 * rh, f.z(t_w)],
        0.5 * span,
        chord,
        rng.range(0.3, 0.45),
        sweep,
        rng.range(2.0, 5.0),
        0.12,
    );
    add_pair(b, &w);
    if rng.chance(0.6) {
        add_winglets(b, &w);
    }
    let tail = pick_tail(rng, [1.0, 4.0, 1.0, 0.0, 0.0]);
    add_tail(rng, b, &f, tail, span * 1.2, chord, sweep);
    add_rear_engines(
        b,
        &f,
        f.r * rng.range(0.35, 0.5),
        f.r * rng.range(1.6, 2.4),
        rng.range(0.22, 0.32),
    );
    if rng.chance(0.35) {
        let ground = f.bottom(0.5) - f.r * rng.range(0.5, 0.9);
        add_gear(
            b,
            &f,
            t_w - 0.06,
            0.25 * span * 0.5,
            w.root[1],
            ground,
            f.r * 0.25,
            false,
        );
    }
}

/// Turboprops: regional airliners (ATR, Dash 8: 18–30 m, span ≈ 1.05–1.3 of the length,
/// high wing) or, with `military`, transports (C-130, A400M: 28–45 m, span ≈ 1.1–1.3,
/// a fat fuselage with an upswept tail over a loading ramp and four engines).
fn turboprop(rng: &mut Rng, b: &mut Builder, military: bool) {
    let len = if military {
        rng.range(28.0, 40.0)
    } else {
        rng.range(18.0, 30.0)
    };
    let f = Fuselage {
        len,
        r: len
            * if military {
                rng.range(0.065, 0.08)
            } else {
                rng.range(0.05, 0.06)
            },
        width: if military { rng.range(1.0, 1.15) } else { 1.0 },
        nose: rng.range(0.08, 0.13),
        nose_exp: rng.range(1.6, 2.4),
        tail: rng.range(0.25, 0.35),
        tail_r: rng.range(0.1, 0.2),
        upsweep: if military { 1.0 } else { rng.range(0.5, 0.9) },
        exponent: if military { 2.6 } else { 2.0 },
        boom: 1.0,
    };
    b.add(f.mesh(32, 24));
    let span = len * rng.range(1.05, 1.3);
    let chord = span * rng.range(0.08, 0.11);
    let t_w = rng.range(0.5, 0.58);
    let top = f.top(t_w);
    let w = wing(
        [0.0, top - 0.1 * f.r, f.z(t_w)],
        0.5 * span,
        chord,
        rng.range(0.45, 0.7),
        rng.range(0.0, 6.0),
        rng.range(-2.0, 2.0),
        0.15,
    );
    add_pair(b, &w);
    if military {
        // The rear loading ramp under the upswept tail, slightly lowered.
        let (t0, t1) = (f.tail * 0.15, f.tail * 0.95);
        let a = [0.0, f.bottom(t1) + 0.05 * f.r, f.z(t1)];
        let e = [0.0, f.bottom(t0) - 0.25 * f.r, f.z(t0)];
        let d = sub(e, a);
        let hw = f.r * f.width * 0.8;
        b.add(plate(
            a,
            [1.0, 0.0, 0.0],
            normalize(d),
            &[
                [-hw, 0.0],
                [hw, 0.0],
                [0.8 * hw, length(d)],
                [-0.8 * hw, length(d)],
            ],
            0.08 * f.r,
        ));
        // Fairing on top for the wing box, and sponsons for the gear.
        b.add(p::ellipsoid(
            [0.0, top, f.z(t_w) - 0.5 * chord],
            [0.4 * f.r, 0.25 * f.r, chord * 0.9],
            SEG,
        ));
        b.add_mirrored_x(p::ellipsoid(
            [f.r * f.width * 0.85, f.bottom(0.5) + 0.45 * f.r, f.z(0.5)],
            [0.35 * f.r, 0.35 * f.r, 0.12 * len],
            SEG,
        ));
    }
    let tail = if military {
        pick_tail(rng, [2.0, 1.0, 0.0, 0.0, 0.0])
    } else {
        pick_tail(rng, [1.5, 1.5, 0.0, 0.0, 0.0])
    };
    add_tail(rng, b, &f, tail, span * 0.9, chord, 5.0);
    let fracs: &[f32] = if military {
        &[0.22, 0.45]
    } else {
        &[rng.range(0.25, 0.35)]
    };
    let blades = *rng.pick(&[3usize, 4, 4, 6]);
    let pr = chord * rng.range(0.6, 0.8);
    for &fr in fracs {
        let (le, c) = surface_station(&w, fr);
        let nr = 0.14 * c;
        let nlen = c * rng.range(1.1, 1.5);
        let nc = [le[0], le[1] - 0.15 * c, le[2] + 0.5 * nlen - 0.4 * c];
        let mut pb = Builder::new();
        pb.add(nacelle(nc, nr, nlen));
        add_propeller(
            rng,
            &mut pb,
            [nc[0], nc[1], nc[2] + 0.5 * nlen],
            FORWARD,
            pr,
            blades,
        );
        b.add_mirrored_x(pb.finish());
    }
    if rng.chance(0.3) {
        let ground = f.bottom(0.5) - f.r * 0.6;
        add_gear(
            b,
            &f,
            t_w - 0.04,
            f.r * 0.8,
            f.bottom(0.5) + 0.3 * f.r,
            ground,
            f.r * 0.25,
            true,
        );
    }
}

/// Light aircraft (Cessna 172: 8.3 m long, 11 m span; Piper PA-28: 7.3 m, 10.7 m):
/// 7–10 m long, span 1.2–1.45 lengths; a strut-braced high wing or a low wing with
/// dihedral; a seaplane (`floats`) stands on two floats ≈ 0.75 of the length.
fn light_aircraft(rng: &mut Rng, b: &mut Builder, high: bool, floats: bool) {
    let len = rng.range(7.0, 10.0);
    let twin = rng.chance(0.25);
    let f = Fuselage {
        len,
        r: len * rng.range(0.075, 0.09),
        width: rng.range(0.85, 1.0),
        nose: rng.range(0.12, 0.2),
        nose_exp: rng.range(1.6, 2.5),
        tail: rng.range(0.45, 0.55),
        tail_r: rng.range(0.1, 0.2),
        upsweep: rng.range(0.7, 1.0),
        exponent: rng.range(2.2, 3.0),
        boom: 1.0,
    };
    b.add(f.mesh(30, 20));
    let span = len * rng.range(1.2, 1.45);
    let chord = span * rng.range(0.13, 0.16);
    let t_w = rng.range(0.55, 0.65);
    let (yc, _, rh) = f.section(t_w);
    let root_y = if high {
        f.top(t_w) - 0.1 * rh
    } else {
        yc - 0.7 * rh
    };
    let dih = if high {
        rng.range(0.0, 2.0)
    } else {
        rng.range(4.0, 7.0)
    };
    let w = wing(
        [0.0, root_y, f.z(t_w)],
        0.5 * span,
        chord,
        rng.range(0.55, 1.0),
        rng.range(0.0, 4.0),
        dih,
        0.14,
    );
    add_pair(b, &w);
    // Canopy / cabin glazing bump.
    b.add(p::ellipsoid(
        [0.0, f.top(0.7) - 0.2 * f.r, f.z(0.7)],
        [0.8 * f.r * f.width, 0.6 * f.r, 0.15 * len],
        SEG,
    ));
    if high && rng.chance(0.8) {
        // Wing struts.
        let (le, c) = surface_station(&w, 0.55);
        let base = [
            f.r * f.width * 0.8,
            f.bottom(t_w) + 0.3 * f.r,
            f.z(t_w) - 0.3 * chord,
        ];
        b.add_mirrored_x(p::cylinder(base, add(le, [0.0, -0.05, -0.3 * c]), 0.04, 8));
    }
    let tail = pick_tail(rng, [6.0, 1.5, 0.5, 0.5, 0.0]);
    add_tail(rng, b, &f, tail, span * 1.4, chord * 0.9, 5.0);
    let blades = *rng.pick(&[2usize, 2, 3]);
    let pr = len * rng.range(0.1, 0.12);
    if twin {
        {
            let (le, c) = surface_station(&w, 0.28);
            let nr = 0.18 * c;
            let nlen = c * 1.3;
            let nc = [le[0], le[1], le[2] + 0.5 * nlen - 0.5 * c];
            let mut pb = Builder::new();
            pb.add(nacelle(nc, nr, nlen));
            add_propeller(
                rng,
                &mut pb,
                [nc[0], nc[1], nc[2] + 0.5 * nlen],
                FORWARD,
                pr * 0.9,
                blades,
            );
            b.add_mirrored_x(pb.finish());
        }
    } else {
        add_propeller(
            rng,
            b,
            [0.0, f.section(1.0).0, 0.5 * len],
            FORWARD,
            pr,
            blades,
        );
    }
    let ground = f.bottom(0.6) - f.r * rng.range(0.6, 0.9);
    if floats {
        // Floats.
        for s in [-1.0f32, 1.0] {
            let x = s * f.r * 1.6;
            let fl = Fuselage {
                len: len * 0.75,
                r: f.r * 0.35,
                width: 1.0,
                nose: 0.25,
                nose_exp: 2.0,
                tail: 0.3,
                tail_r: 0.1,
                upsweep: 1.0,
                exponent: 2.5,
                boom: 1.0,
            };
            let m = fl.mesh(20, 12).translated([x, ground, 0.1 * len]);
            b.add(m);
            for zt in [0.65f32, 0.45] {
                let z = f.z(zt);
                b.add(p::cylinder(
                    [x, ground + fl.r, z],
                    [s * f.r * 0.5, f.bottom(zt) + 0.2 * f.r, z],
                    0.04,
                    8,
                ));
            }
        }
    } else {
        // Fixed tricycle gear with spats.
        let wr = f.r * 0.3;
        b.add(p::cylinder(
            [0.0, f.bottom(0.9), f.z(0.9)],
            [0.0, ground + wr, f.z(0.9)],
            0.04,
            8,
        ));
        b.add(wheel([0.0, ground + wr, f.z(0.9)], wr * 0.85, wr * 0.5));
        for s in [-1.0f32, 1.0] {
            let x = s * f.r * 1.4;
            let z = f.z(t_w - 0.08);
            b.add(p::cylinder(
                [s * f.r * 0.5, f.bottom(t_w - 0.08) + 0.1 * f.r, z],
                [x, ground + wr, z],
                0.05,
                8,
            ));
            if rng.chance(0.5) {
                b.add(p::ellipsoid(
                    [x, ground + wr, z],
                    [wr * 0.4, wr * 1.1, wr * 1.8],
                    SEG_S,
                ));
            } else {
                b.add(wheel([x, ground + wr, z], wr, wr * 0.5));
            }
        }
    }
}

fn glider(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(6.5, 9.0);
    let f = Fuselage {
        len,
        r: len * rng.range(0.05, 0.065),
        width: rng.range(0.8, 0.95),
        nose: rng.range(0.15, 0.22),
        nose_exp: rng.range(1.8, 2.4),
        tail: 0.1,
        tail_r: 0.2,
        upsweep: 0.8,
        exponent: 2.0,
        boom: rng.range(0.25, 0.4),
    };
    b.add(f.mesh(36, 18));
    b.add(p::ellipsoid(
        [0.0, f.top(0.78) - 0.1 * f.r, f.z(0.78)],
        [0.75 * f.r * f.width, 0.65 * f.r, 0.13 * len],
        SEG,
    ));
    let span = len * rng.range(2.0, 3.0);
    let chord = span * rng.range(0.045, 0.06);
    let t_w = rng.range(0.58, 0.66);
    let w = wing(
        [0.0, f.top(t_w) - 0.25 * f.r, f.z(t_w)],
        0.5 * span,
        chord,
        rng.range(0.3, 0.5),
        rng.range(-2.0, 3.0),
        rng.range(2.0, 5.0),
        0.13,
    );
    add_pair(b, &w);
    if rng.chance(0.3) {
        add_winglets(b, &w);
    }
    let tail = pick_tail(rng, [1.5, 3.0, 0.0, 1.5, 0.0]);
    add_tail(rng, b, &f, tail, span * 0.55, chord * 1.2, 10.0);
    // Skid / mono wheel.
    b.add(wheel(
        [0.0, f.bottom(0.6) - 0.1 * f.r, f.z(0.6)],
        f.r * 0.35,
        f.r * 0.3,
    ));
}

/// Jet fighters: 14–20 m long, span ≈ 0.55–0.75 of the length (F-16: 15 m, 9.5 m).
fn fighter(rng: &mut Rng, b: &mut Builder, style: Fighter) {
    let len = rng.range(14.0, 20.0);
    let delta = style == Fighter::Delta;
    let f = Fuselage {
        len,
        r: len * rng.range(0.045, 0.06),
        width: rng.range(1.2, 1.6),
        nose: rng.range(0.22, 0.32),
        nose_exp: rng.range(1.1, 1.5),
        tail: rng.range(0.06, 0.12),
        tail_r: rng.range(0.5, 0.75),
        upsweep: 0.0,
        exponent: rng.range(2.2, 3.0),
        boom: 1.0,
    };
    b.add(f.mesh(32, 24));
    // Canopy.
    b.add(p::ellipsoid(
        [0.0, f.top(0.76), f.z(0.76)],
        [0.45 * f.r, 0.5 * f.r, 0.11 * len],
        SEG,
    ));
    let (yc, _, _) = f.section(0.4);
    let (span, chord, sweep, taper) = if delta {
        (
            len * rng.range(0.55, 0.7),
            len * rng.range(0.4, 0.5),
            rng.range(48.0, 62.0),
            rng.range(0.03, 0.15),
        )
    } else {
        (
            len * rng.range(0.55, 0.75),
            len * rng.range(0.22, 0.3),
            rng.range(30.0, 45.0),
            rng.range(0.25, 0.4),
        )
    };
    let t_w = if delta {
        rng.range(0.38, 0.5)
    } else {
        rng.range(0.4, 0.48)
    };
    let wing_y = yc + rng.range(-0.4, 0.3) * f.r;
    let root_z = f.z(t_w) + 0.5 * chord;
    let w = wing(
        [0.0, wing_y, root_z],
        0.5 * span,
        chord,
        taper,
        sweep,
        rng.range(-5.0, 2.0),
        0.05,
    );
    add_pair(b, &w);
    let twin_fins = style == Fighter::Twin;
    let fin_h = len * rng.range(0.12, 0.17);
    let fin_c = len * rng.range(0.16, 0.22);
    if twin_fins {
        let cant = rng.range(10.0, 25.0);
        let x = f.r * f.width * 0.6;
        let fs = fin(
            [x, f.top(0.15) - 0.05 * f.r, f.z(0.12) + fin_c],
            fin_h * 0.8,
            fin_c,
            0.4,
            rng.range(35.0, 50.0),
            cant,
        );
        b.add_mirrored_x(lifting_surface(&fs, 18, 3));
    } else {
        let fs = fin(
            [0.0, f.top(0.12) - 0.1 * f.r, f.z(0.08) + fin_c * 1.1],
            fin_h,
            fin_c * 1.1,
            0.35,
            rng.range(40.0, 55.0),
            0.0,
        );
        b.add(lifting_surface(&fs, 18, 3));
    }
    if !delta {
        let hc = len * rng.range(0.12, 0.16);
        let hs = wing(
            [0.0, yc, f.z(0.02) + hc],
            span * 0.22,
            hc,
            0.35,
            sweep + 5.0,
            rng.range(-6.0, 0.0),
            0.05,
        );
        add_pair(b, &hs);
    } else if rng.chance(0.65) {
        // Canards.
        let cc = len * 0.08;
        let cs = wing(
            [0.0, wing_y + 0.3 * f.r, f.z(0.68)],
            span * 0.15,
            cc,
            0.3,
            45.0,
            3.0,
            0.05,
        );
        add_pair(b, &cs);
    }
    // Intakes and nozzles.
    let engines = if rng.chance(0.5) { 2 } else { 1 };
    let ir = f.r * rng.range(0.35, 0.5);
    let il = len * rng.range(0.25, 0.35);
    let iz = f.z(0.55);
    let ix = f.r * f.width * 0.9;
    let iy = yc - rng.range(0.0, 0.4) * f.r;
    let intake = p::loft(&[
        p::superellipse(
            [ix, iy, iz - il],
            UP,
            [1.0, 0.0, 0.0],
            ir * 0.8,
            ir * 0.6,
            3.0,
            16,
        ),
        p::superellipse([ix, iy, iz], UP, [1.0, 0.0, 0.0], ir, ir * 0.8, 3.0, 16),
        p::superellipse(
            [ix, iy, iz + 0.1 * il],
            UP,
            [1.0, 0.0, 0.0],
            ir,
            ir * 0.8,
            3.0,
            16,
        ),
    ]);
    b.add_mirrored_x(intake);
    let nr = f.r * f.tail_r * if engines == 2 { 0.55 } else { 0.9 };
    let z0 = f.z(0.0);
    let xs: &[f32] = if engines == 2 { &[-0.55, 0.55] } else { &[0.0] };
    for &xf in xs {
        let x = xf * f.r * f.width * f.tail_r;
        b.add(p::frustum(
            [x, yc, z0 + 0.3],
            [x, yc, z0 - len * 0.05],
            nr,
            nr * 0.8,
            SEG,
        ));
    }
    if rng.chance(0.3) {
        // Wing-tip missiles / pylons.
        let (tip, c) = surface_station(&w, 1.0);
        let m = p::capsule(
            add(tip, [0.0, 0.0, 0.3]),
            add(tip, [0.0, 0.0, -c.max(1.5) - 1.0]),
            0.08,
            8,
        );
        b.add_mirrored_x(m);
    }
    if rng.chance(0.3) {
        let ground = f.bottom(0.5) - f.r * 1.2;
        add_gear(
            b,
            &f,
            t_w - 0.02,
            f.r * 1.3,
            f.bottom(0.45),
            ground,
            f.r * 0.3,
            false,
        );
    }
}

fn biplane(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(6.0, 8.5);
    let f = Fuselage {
        len,
        r: len * rng.range(0.07, 0.09),
        width: rng.range(0.8, 1.0),
        nose: rng.range(0.05, 0.1),
        nose_exp: 3.0,
        tail: rng.range(0.5, 0.6),
        tail_r: rng.range(0.08, 0.15),
        upsweep: 0.9,
        exponent: rng.range(2.5, 3.5),
        boom: 1.0,
    };
    b.add(f.mesh(28, 20));
    let span = len * rng.range(1.1, 1.4);
    let chord = span * rng.range(0.13, 0.17);
    let gap = chord * rng.range(0.9, 1.2);
    let stagger = chord * rng.range(0.0, 0.4);
    let t_w = rng.range(0.68, 0.75);
    let z = f.z(t_w);
    let low_y = f.bottom(t_w) + 0.15 * f.r;
    let lower = wing(
        [0.0, low_y, z],
        0.5 * span * rng.range(0.85, 1.0),
        chord,
        1.0,
        0.0,
        rng.range(1.0, 4.0),
        0.12,
    );
    let upper = wing(
        [0.0, low_y + gap, z + stagger],
        0.5 * span,
        chord,
        1.0,
        rng.range(0.0, 5.0),
        rng.range(0.0, 2.0),
        0.12,
    );
    add_pair(b, &lower);
    add_pair(b, &upper);
    if rng.chance(0.15) {
        // Triplane: a third wing between the two.
        let mid = wing(
            [0.0, low_y + 0.5 * gap, z + 0.5 * stagger],
            0.45 * span,
            chord * 0.9,
            1.0,
            0.0,
            1.0,
            0.12,
        );
        add_pair(b, &mid);
    }
    // Interplane and cabane struts.
    {
        let fr = 0.7f32;
        let (l, c) = surface_station(&lower, fr * upper.span / lower.span);
        let (u, cu) = surface_station(&upper, fr);
        for cf in [0.2f32, 0.7] {
            let a = add(l, [0.0, 0.0, -cf * c]);
            let bb = add(u, [0.0, 0.0, -cf * cu]);
            b.add_mirrored_x(p::beam(a, bb, 0.06, 0.12, FORWARD));
        }
        if rng.chance(0.6) {
            // Bracing wires (crossed).
            b.add_mirrored_x(p::cylinder(
                add(l, [0.0, 0.0, -0.2 * c]),
                [f.r * 0.5, low_y + gap, z + stagger - 0.7 * cu],
                0.012,
                6,
            ));
        }
    }
    for s in [-1.0f32, 1.0] {
        for cf in [0.2f32, 0.7] {
            b.add(p::cylinder(
                [s * f.r * 0.5, f.top(t_w) - 0.1 * f.r, z - cf * chord],
                [s * f.r * 0.4, low_y + gap, z + stagger - cf * chord],
                0.03,
                6,
            ));
        }
    }
    // Radial engine cowl and propeller.
    let cz = 0.5 * len;
    let (cy, _, _) = f.section(0.97);
    b.add(p::cylinder(
        [0.0, cy, cz - 0.4],
        [0.0, cy, cz + 0.05],
        f.r * 1.05,
        SEG,
    ));
    let pr = len * rng.range(0.13, 0.16);
    add_propeller(rng, b, [0.0, cy, cz + 0.05], FORWARD, pr, 2);
    add_tail(rng, b, &f, Tail::Conventional, span * 1.3, chord * 0.9, 0.0);
    // Tail-dragger gear.
    let wr = f.r * rng.range(0.4, 0.55);
    let ground = f.bottom(0.7) - f.r * 1.3;
    for s in [-1.0f32, 1.0] {
        let x = s * f.r * 1.3;
        b.add(p::cylinder(
            [s * f.r * 0.4, f.bottom(0.8) + 0.1 * f.r, f.z(0.82)],
            [x, ground + wr, f.z(0.8)],
            0.04,
            6,
        ));
        b.add(p::cylinder(
            [s * f.r * 0.4, f.bottom(0.7) + 0.1 * f.r, f.z(0.7)],
            [x, ground + wr, f.z(0.8)],
            0.04,
            6,
        ));
        b.add(wheel([x, ground + wr, f.z(0.8)], wr, wr * 0.35));
    }
    b.add(wheel(
        [0.0, f.bottom(0.03) - 0.15 * f.r, f.z(0.03)],
        wr * 0.3,
        wr * 0.2,
    ));
}

fn drone(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(7.0, 11.0);
    let f = Fuselage {
        len,
        r: len * rng.range(0.05, 0.07),
        width: rng.range(0.8, 1.0),
        nose: rng.range(0.25, 0.35),
        nose_exp: rng.range(2.0, 3.0),
        tail: rng.range(0.3, 0.4),
        tail_r: rng.range(0.2, 0.35),
        upsweep: -0.3,
        exponent: 2.2,
        boom: 1.0,
    };
    b.add(f.mesh(30, 20));
    // Sensor bulge under the nose and satellite dome on top.
    b.add(p::sphere(
        [0.0, f.bottom(0.8) + 0.1 * f.r, f.z(0.8)],
        0.45 * f.r,
        SEG_S + 4,
    ));
    b.add(p::ellipsoid(
        [0.0, f.top(0.85) - 0.3 * f.r, f.z(0.85)],
        [0.9 * f.r, 0.7 * f.r, 0.14 * len],
        SEG,
    ));
    let span = len * rng.range(1.6, 2.2);
    let chord = span * rng.range(0.05, 0.07);
    let t_w = rng.range(0.45, 0.55);
    let w = wing(
        [0.0, f.section(t_w).0 + 0.2 * f.r, f.z(t_w)],
        0.5 * span,
        chord,
        rng.range(0.4, 0.7),
        rng.range(0.0, 5.0),
        rng.range(0.0, 3.0),
        0.13,
    );
    add_pair(b, &w);
    // Inverted or upright V tail.
    let inverted = rng.chance(0.4);
    let dih = if inverted {
        -rng.range(30.0, 45.0)
    } else {
        rng.range(30.0, 45.0)
    };
    let tc = chord * 1.1;
    let tail = wing(
        [0.0, f.section(0.05).0, f.z(0.02) + tc],
        span * 0.13,
        tc,
        0.6,
        15.0,
        dih,
        0.1,
    );
    add_pair(b, &tail);
    if inverted {
        // Ventral fin.
        let fs = fin(
            [0.0, f.bottom(0.05) + 0.1 * f.r, f.z(0.02) + tc],
            -span * 0.06,
            tc,
            0.6,
            0.0,
            0.0,
        );
        b.add(lifting_surface(&fs, 18, 3));
    }
    let blades = *rng.pick(&[2usize, 3]);
    add_propeller(
        rng,
        b,
        [0.0, f.section(0.0).0, f.z(0.0)],
        AFT,
        len * 0.09,
        blades,
    );
    if rng.chance(0.5) {
        let ground = f.bottom(0.5) - f.r * 1.0;
        add_gear(
            b,
            &f,
            t_w - 0.05,
            f.r * 1.2,
            f.bottom(t_w),
            ground,
            f.r * 0.3,
            false,
        );
    }
}

/// Propeller engines in nacelles along the leading edge of wing half `w` at span
/// fractions `fracs` (mirrored).
fn add_wing_props(
    rng: &mut Rng,
    b: &mut Builder,
    w: &Surface,
    fracs: &[f32],
    pr: f32,
    blades: usize,
) {
    for &fr in fracs {
        let (le, c) = surface_station(w, fr);
        let nr = 0.16 * c;
        let nlen = c * rng.range(1.0, 1.3);
        let nc = [le[0], le[1] - 0.05 * c, le[2] + 0.5 * nlen - 0.45 * c];
        let mut pb = Builder::new();
        pb.add(nacelle(nc, nr, nlen));
        add_propeller(
            rng,
            &mut pb,
            [nc[0], nc[1], nc[2] + 0.5 * nlen],
            FORWARD,
            pr,
            blades,
        );
        b.add_mirrored_x(pb.finish());
    }
}

/// Tail-wheel landing gear: two main legs ahead of the wing's centre of pressure and a
/// small tail wheel.
fn add_taildragger_gear(b: &mut Builder, f: &Fuselage, t: f32, x: f32, wr: f32, drop: f32) {
    let ground = f.bottom(t) - drop;
    for s in [-1.0f32, 1.0] {
        b.add(p::cylinder(
            [s * 0.5 * x, f.bottom(t) + 0.1 * f.r, f.z(t)],
            [s * x, ground + wr, f.z(t) + 0.3 * wr],
            0.12 * wr,
            6,
        ));
        b.add(wheel([s * x, ground + wr, f.z(t) + 0.3 * wr], wr, 0.4 * wr));
    }
    b.add(wheel(
        [0.0, f.bottom(0.03) - 0.2 * wr, f.z(0.03)],
        0.3 * wr,
        0.2 * wr,
    ));
}

/// Second-world-war heavy bomber (B-17: 22.7 m long, 31.6 m span; Lancaster: 21.1 m,
/// 31.1 m): a straight tapered wing ≈ 1.35–1.5 lengths in span with four propeller
/// engines, a glazed nose, gun turrets, a conventional or twin-fin tail, tail-wheel gear.
fn bomber(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(20.0, 30.0);
    let f = Fuselage {
        len,
        r: len * rng.range(0.05, 0.06),
        width: rng.range(0.85, 1.0),
        nose: rng.range(0.08, 0.12),
        nose_exp: rng.range(2.0, 2.6),
        tail: rng.range(0.3, 0.4),
        tail_r: rng.range(0.15, 0.25),
        upsweep: rng.range(0.5, 0.8),
        exponent: 2.2,
        boom: 1.0,
    };
    b.add(f.mesh(30, 20));
    let span = len * rng.range(1.35, 1.5);
    let chord = span * rng.range(0.1, 0.13);
    let t_w = rng.range(0.58, 0.66);
    let high = rng.chance(0.4);
    let y = if high {
        f.top(t_w) - 0.2 * f.r
    } else {
        f.section(t_w).0 - 0.3 * f.r
    };
    let w = wing(
        [0.0, y, f.z(t_w)],
        0.5 * span,
        chord,
        rng.range(0.35, 0.5),
        rng.range(2.0, 8.0),
        rng.range(2.0, 5.0),
        0.15,
    );
    add_pair(b, &w);
    let blades = *rng.pick(&[3usize, 4]);
    let pr = chord * rng.range(0.55, 0.7);
    add_wing_props(rng, b, &w, &[0.22, 0.45], pr, blades);
    let tail = if rng.chance(0.45) {
        Tail::Twin
    } else {
        Tail::Conventional
    };
    add_tail(rng, b, &f, tail, span * 0.85, chord * 0.9, 5.0);
    // Glazed nose, dorsal and ventral turrets.
    b.add(p::sphere(
        [0.0, f.section(0.95).0, f.z(0.95)],
        0.75 * f.r,
        SEG,
    ));
    b.add(p::sphere(
        [0.0, f.top(0.72), f.z(0.72)],
        0.4 * f.r,
        SEG_S + 4,
    ));
    if rng.chance(0.6) {
        b.add(p::sphere(
            [0.0, f.bottom(0.5), f.z(0.5)],
            0.35 * f.r,
            SEG_S + 4,
        ));
    }
    if rng.chance(0.6) {
        add_taildragger_gear(
            b,
            &f,
            t_w + 0.02,
            0.2 * span * 0.5,
            f.r * 0.45,
            f.r * rng.range(1.2, 1.6),
        );
    }
}

/// Jet strategic bomber (B-52: 48.5 m long, 56.4 m span, 35° sweep): a slim fuselage, a
/// drooping high swept wing ≈ 1.1–1.2 lengths in span with paired engine pods on
/// pylons, a very tall fin.
fn swept_bomber(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(40.0, 50.0);
    let f = Fuselage {
        len,
        r: len * rng.range(0.04, 0.05),
        width: rng.range(0.85, 1.0),
        nose: rng.range(0.1, 0.14),
        nose_exp: rng.range(1.6, 2.2),
        tail: rng.range(0.25, 0.32),
        tail_r: rng.range(0.15, 0.25),
        upsweep: rng.range(0.7, 1.0),
        exponent: 2.4,
        boom: 1.0,
    };
    b.add(f.mesh(32, 20));
    let span = len * rng.range(1.1, 1.2);
    let chord = len * rng.range(0.16, 0.2);
    let sweep = rng.range(33.0, 38.0);
    let t_w = rng.range(0.55, 0.62);
    let w = wing(
        [0.0, f.top(t_w) - 0.15 * f.r, f.z(t_w)],
        0.5 * span,
        chord,
        rng.range(0.3, 0.4),
        sweep,
        rng.range(-4.0, -1.0),
        0.11,
    );
    add_pair(b, &w);
    let paired = rng.chance(0.7);
    let nr = f.r * if paired { 0.28 } else { 0.35 };
    let nl = nr * 5.0;
    for fr in [0.3f32, 0.55] {
        let (le, c) = surface_station(&w, fr);
        let nc = [le[0], le[1] - 1.6 * nr - 0.05 * c, le[2] + 0.3 * nl];
        let xs: &[f32] = if paired { &[-1.05, 1.05] } else { &[0.0] };
        for &dx in xs {
            b.add_mirrored_x(nacelle(add(nc, [dx * nr, 0.0, 0.0]), nr, nl));
        }
        b.add_mirrored_x(p::beam(
            add(nc, [0.0, 0.8 * nr, -0.2 * nl]),
            add(le, [0.0, 0.0, -0.4 * c]),
            0.3 * nr,
            0.5 * c,
            UP,
        ));
    }
    // Very tall fin and a tailplane.
    let fc = chord * rng.range(0.9, 1.1);
    let fs = fin(
        [0.0, f.top(0.1) - 0.1 * f.r, f.z(0.02) + fc],
        len * rng.range(0.22, 0.28),
        fc,
        0.45,
        rng.range(35.0, 45.0),
        0.0,
    );
    b.add(lifting_surface(&fs, 18, 3));
    let hc = chord * 0.6;
    add_pair(
        b,
        &wing(
            [0.0, f.section(0.06).0, f.z(0.02) + hc],
            span * 0.2,
            hc,
            0.4,
            sweep,
            0.0,
            0.1,
        ),
    );
}

/// Propeller fighter of the 1940s (P-51: 9.8 m long, 11.3 m span; Spitfire: 9.1 m,
/// 11.2 m): a long nose with a big three- or four-blade propeller (radius ≈ 0.17 of
/// the length), a low tapered or elliptical wing ≈ 1.15–1.25 lengths in span, a
/// bubble or framed canopy, a belly radiator scoop and a tail wheel.
fn warbird(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(8.5, 10.5);
    let f = Fuselage {
        len,
        r: len * rng.range(0.06, 0.075),
        width: rng.range(0.75, 0.9),
        nose: rng.range(0.14, 0.2),
        nose_exp: rng.range(2.0, 3.0),
        tail: rng.range(0.4, 0.5),
        tail_r: rng.range(0.08, 0.15),
        upsweep: rng.range(0.3, 0.6),
        exponent: 2.2,
        boom: 1.0,
    };
    b.add(f.mesh(30, 20));
    let span = len * rng.range(1.15, 1.25);
    let chord = span * rng.range(0.16, 0.19);
    let t_w = rng.range(0.6, 0.68);
    let (yc, _, rh) = f.section(t_w);
    let w = wing(
        [0.0, yc - 0.6 * rh, f.z(t_w)],
        0.5 * span,
        chord,
        rng.range(0.35, 0.5),
        rng.range(0.0, 5.0),
        rng.range(4.0, 7.0),
        0.14,
    );
    add_pair(b, &w);
    b.add(p::ellipsoid(
        [0.0, f.top(0.55), f.z(0.55)],
        [0.55 * f.r * f.width, 0.55 * f.r, 0.1 * len],
        SEG,
    ));
    if rng.chance(0.6) {
        b.add(p::ellipsoid(
            [0.0, f.bottom(0.45), f.z(0.45)],
            [0.45 * f.r, 0.4 * f.r, 0.12 * len],
            SEG_S + 4,
        ));
    }
    add_tail(rng, b, &f, Tail::Conventional, span * 1.3, chord * 0.8, 5.0);
    let blades = *rng.pick(&[3usize, 4, 4]);
    let pr = len * rng.range(0.16, 0.19);
    add_propeller(
        rng,
        b,
        [0.0, f.section(1.0).0, 0.5 * len],
        FORWARD,
        pr,
        blades,
    );
    if rng.chance(0.6) {
        add_taildragger_gear(b, &f, t_w + 0.05, 0.25 * span * 0.5, f.r * 0.5, f.r * 1.8);
    }
}

/// Flying wing (B-2: 21 m long, 52.4 m span, 33° leading-edge sweep): no fuselage or
/// tail, a span of ≈ 2.3–2.6 lengths, a saw-tooth (W) trailing edge made of three
/// panels per side, a cockpit hump and engine humps with intakes on top.
fn flying_wing(rng: &mut Rng, b: &mut Builder) {
    let len = rng.range(18.0, 24.0);
    let half = 0.5 * len * rng.range(2.3, 2.6);
    let sweep = rng.range(30.0, 36.0);
    let ts = sweep.to_radians().tan();
    let x1 = half * rng.range(0.3, 0.38);
    let x2 = half * rng.range(0.6, 0.7);
    let z_nose = 0.5 * len;
    let le = |x: f32| z_nose - x * ts;
    // Chords chosen so the trailing edge zig-zags: forward at x1, aft at x2.
    let c0 = len;
    let c1 = le(x1) - (z_nose - len * rng.range(0.6, 0.7));
    let c2 = le(x2) - (z_nose - len * rng.range(0.78, 0.88));
    let c3 = len * rng.range(0.05, 0.08);
    let seg = |x0: f32, x1: f32, ca: f32, cb: f32, t: f32| Surface {
        root: [x0, 0.0, le(x0)],
        span_dir: [1.0, 0.0, 0.0],
        chord_dir: AFT,
        span: x1 - x0,
        root_chord: ca,
        tip_chord: cb,
        sweep: (x1 - x0) * ts,
        thickness: t,
    };
    add_pair(b, &seg(0.0, x1, c0, c1.max(0.1 * len), 0.13));
    add_pair(b, &seg(x1, x2, c1.max(0.1 * len), c2.max(0.08 * len), 0.1));
    add_pair(b, &seg(x2, half, c2.max(0.08 * len), c3, 0.08));
    // Cockpit and engine humps.
    b.add(p::ellipsoid(
        [0.0, 0.04 * len, z_nose - 0.3 * len],
        [0.08 * len, 0.07 * len, 0.3 * len],
        SEG,
    ));
    for s in [-1.0f32, 1.0] {
        let x = s * x1 * 0.55;
        b.add(p::ellipsoid(
            [x, 0.03 * len, le(x.abs()) - 0.4 * len],
            [0.07 * len, 0.055 * len, 0.28 * len],
            SEG_S + 4,
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::super::extra::testing::*;
    use super::*;

    #[test]
    fn seeds_are_valid_deterministic_and_fit_the_cube() {
        check_class_seeds("airplane");
    }

    #[test]
    fn every_subtype_has_airplane_proportions() {
        check_subtypes(&SUBTYPES, generate_kind, |kind, _m, lo, hi, what| {
            let (span, height, len) = (ext(lo, hi, 0), ext(lo, hi, 1), ext(lo, hi, 2));
            assert!(span > 0.4 * len, "{what}: span {span} for length {len}");
            assert!(height < 0.7 * len.max(span), "{what}: height {height}");
            // Left-right symmetric (propeller blades may break it slightly).
            assert!(
                (lo[0] + hi[0]).abs() < 0.05 * span,
                "{what}: asymmetric {lo:?} {hi:?}"
            );
            if SUBTYPES[kind] == "glider" {
                assert!(span > 1.8 * len, "{what}: glider span {span}, length {len}");
            }
        });
        check_all_subtypes_drawn(&WEIGHTS);
    }

    #[test]
    fn fuselage_radius_law_closes_the_nose_and_tapers_the_tail() {
        let f = Fuselage {
            len: 40.0,
            r: 2.0,
            width: 1.0,
            nose: 0.1,
            nose_exp: 2.0,
            tail: 0.3,
            tail_r: 0.1,
            upsweep: 1.0,
            exponent: 2.0,
            boom: 1.0,
        };
        assert!(f.g(1.0) < 1e-3 && (f.g(0.5) - 1.0).abs() < 1e-6);
        assert!((f.g(0.0) - 0.1).abs() < 1e-3);
        // Upswept tail: the top stays level with the cabin.
        assert!((f.top(0.0) - f.top(0.5)).abs() < 1e-3 && f.bottom(0.0) > f.bottom(0.5) + 3.0);
        let m = f.mesh(24, 16);
        let (lo, hi) = m.bounds().unwrap();
        assert!((hi[2] - 20.0).abs() < 1e-3 && (lo[2] + 20.0).abs() < 1e-3);
        assert!((hi[1] - 2.0).abs() < 0.05 && (hi[0] - 2.0).abs() < 0.05);
    }
}
