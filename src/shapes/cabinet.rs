//! Cabinets (metres, y up, front facing +z; [`SUBTYPES`]).
//!
//! One carcass builder (side, top, bottom and back panels, row and column dividers) with
//! a front layout of rows of cells — doors, glazed doors, drawers or open compartments
//! with shelves — gives the sub-types: wardrobes, dressers and tall chests of drawers,
//! bookcases (open, or with lower doors), nightstands, sideboards, low TV stands, china
//! (display) cabinets, filing cabinets, lockers and kitchen base units; free-standing
//! kitchen / pantry cupboards stack two such carcasses (a deep lower one under a counter,
//! a shallow upper one) over an open shelf band or a counter ledge. Fronts overlay the
//! carcass with small gaps (the grooves between doors and drawers), carry knobs or bar
//! handles and optional raised panels; bases are plinths, legs, bun feet or nothing;
//! tops may overhang or carry a cornice.

use super::extra::pick_weighted;
use super::primitives::*;
use crate::mesh::Mesh;
use crate::rng::Rng;

/// One cell of a front row.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Cell {
    /// Hinged door; `true` when the handle sits on the right edge.
    Door(bool),
    /// Door with a glazed (open) centre: a frame of stiles and rails.
    GlassDoor(bool),
    /// Drawer front.
    Drawer,
    /// Open compartment with `n` extra shelves.
    Open(usize),
}

/// A row of cells with a relative height.
#[derive(Debug, Clone)]
struct Row {
    weight: f32,
    cells: Vec<Cell>,
}

/// What the carcass stands on.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Base {
    None,
    Plinth(f32),
    Legs(LegStyle, f32),
    Feet(f32),
}

/// Handle style for all fronts of one cabinet.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Handle {
    Knob,
    Bar,
    /// No hardware (push-to-open): the grooves alone show the fronts.
    None,
}

/// A full cabinet description.
#[derive(Debug, Clone)]
struct Spec {
    w: f32,
    h: f32,
    d: f32,
    /// Panel thickness.
    t: f32,
    base: Base,
    /// Top overhang beyond the carcass (0 = flush top panel).
    overhang: f32,
    cornice: bool,
    rows: Vec<Row>,
    handle: Handle,
    raised_panels: bool,
    /// Gap between fronts.
    gap: f32,
}

/// Names of the structurally distinct sub-types, in [`generate_kind`] order.
pub const SUBTYPES: [&str; 12] = [
    "wardrobe",
    "dresser",
    "tall_chest",
    "bookcase",
    "nightstand",
    "sideboard",
    "tv_stand",
    "china_cabinet",
    "file_cabinet",
    "locker",
    "kitchen_cabinet",
    "cupboard",
];

/// Relative frequency of each sub-type in [`generate`].
pub(crate) const WEIGHTS: [f32; 12] = [
    0.11, 0.12, 0.07, 0.13, 0.09, 0.1, 0.08, 0.07, 0.08, 0.07, 0.08, 0.08,
];

/// Generates one cabinet, its sub-type drawn from `rng` (see [`SUBTYPES`]).
pub fn generate(rng: &mut Rng) -> Mesh {
    let kind = pick_weighted(rng, &WEIGHTS);
    generate_kind(kind, rng)
}

/// Generates one cabinet of sub-type `kind` (index into [`SUBTYPES`]; larger values are
/// taken modulo the count).
pub fn generate_kind(kind: usize, rng: &mut Rng) -> Mesh {
    let kind = kind % SUBTYPES.len();
    if kind == 11 {
        return cupboard(rng);
    }
    let spec = match kind {
        0 => wardrobe(rng),
        1 => dresser(rng),
        2 => tall_chest(rng),
        3 => bookshelf(rng),
        4 => nightstand(rng),
        5 => sideboard(rng),
        6 => media_unit(rng),
        7 => display_cabinet(rng),
        8 => file_cabinet(rng),
        9 => locker(rng),
        _ => kitchen_cabinet(rng),
    };
    build(rng, &spec)
}

fn random_base(rng: &mut Rng, weights: [f32; 4]) -> Base {
    match pick_weighted(rng, &weights) {
        0 => Base::None,
        1 => Base::Plinth(rng.range(0.04, 0.12)),
        2 => Base::Legs(
            *rng.pick(&[
                LegStyle::TaperedRound,
                LegStyle::TaperedSquare,
                LegStyle::Square,
                LegStyle::Round,
                LegStyle::Turned,
            ]),
            rng.range(0.08, 0.25),
        ),
        _ => Base::Feet(rng.range(0.03, 0.08)),
    }
}

fn random_handle(rng: &mut Rng) -> Handle {
    match pick_weighted(rng, &[0.4, 0.45, 0.15]) {
        0 => Handle::Knob,
        1 => Handle::Bar,
        _ => Handle::None,
    }
}

fn common(rng: &mut Rng, w: f32, h: f32, d: f32, base: Base, rows: Vec<Row>) -> Spec {
    Spec {
        w,
        h,
        d,
        t: rng.range(0.015, 0.03),
        base,
        overhang: if rng.chance(0.4) {
            rng.range(0.005, 0.04)
        } else {
            0.0
        },
        cornice: false,
        rows,
        handle: random_handle(rng),
        raised_panels: rng.chance(0.3),
        gap: rng.range(0.004, 0.012),
    }
}

fn doors(rng: &mut Rng, n: usize) -> Vec<Cell> {
    (0..n)
        .map(|i| {
            // Pairs open from the middle: the left door's handle is on its right.
            let right = if n == 1 { rng.chance(0.5) } else { i % 2 == 0 };
            Cell::Door(right)
        })
        .collect()
}

fn wardrobe(rng: &mut Rng) -> Spec {
    let n = rng.int(1, 3) as usize;
    let w = n as f32 * rng.range(0.45, 0.6);
    let h = rng.range(1.75, 2.3);
    let d = rng.range(0.5, 0.65);
    let mut rows = Vec::new();
    if rng.chance(0.35) {
        rows.push(Row {
            weight: 0.12,
            cells: vec![Cell::Drawer; n.max(2)],
        });
    }
    rows.push(Row {
        weight: 1.0,
        cells: doors(rng, n),
    });
    if rng.chance(0.25) {
        rows.push(Row {
            weight: 0.18,
            cells: doors(rng, n),
        });
    }
    let base = random_base(rng, [0.15, 0.5, 0.15, 0.2]);
    let mut s = common(rng, w, h, d, base, rows);
    s.cornice = rng.chance(0.45);
    s
}

fn drawer_rows(rng: &mut Rng, rows: usize, cols: usize, graduated: bool) -> Vec<Row> {
    (0..rows)
        .map(|r| Row {
            weight: if graduated {
                1.0 + 0.15 * (rows - 1 - r) as f32
            } else {
                1.0
            },
            cells: vec![
                Cell::Drawer;
                if r + 1 == rows && rng.chance(0.4) {
                    cols + 1
                } else {
                    cols
                }
            ],
        })
        .collect()
}

fn dresser(rng: &mut Rng) -> Spec {
    let w = rng.range(0.8, 1.6);
    let h = rng.range(0.75, 1.2);
    let d = rng.range(0.4, 0.55);
    let rows = rng.int(3, 5) as usize;
    let cols = if w > 1.2 {
        rng.int(2, 3) as usize
    } else {
        rng.int(1, 2) as usize
    };
    let base = random_base(rng, [0.1, 0.35, 0.35, 0.2]);
    let graduated = rng.chance(0.5);
    let rows = drawer_rows(rng, rows, cols, graduated);
    common(rng, w, h, d, base, rows)
}

fn tall_chest(rng: &mut Rng) -> Spec {
    let w = rng.range(0.5, 0.9);
    let h = rng.range(1.1, 1.5);
    let d = rng.range(0.4, 0.5);
    let rows = rng.int(5, 7) as usize;
    let base = random_base(rng, [0.1, 0.4, 0.3, 0.2]);
    let graduated = rng.chance(0.6);
    let rows = drawer_rows(rng, rows, 1, graduated);
    common(rng, w, h, d, base, rows)
}

fn bookshelf(rng: &mut Rng) -> Spec {
    let w = rng.range(0.6, 1.8);
    let h = rng.range(0.8, 2.2);
    let d = rng.range(0.25, 0.4);
    let n = ((h / rng.range(0.3, 0.4)).round() as usize).clamp(2, 7);
    let cols = if w > 1.1 && rng.chance(0.6) {
        rng.int(2, 3) as usize
    } else {
        1
    };
    let mut rows: Vec<Row> = (0..n)
        .map(|_| Row {
            weight: 1.0,
            cells: vec![Cell::Open(0); cols],
        })
        .collect();
    if h > 1.2 && rng.chance(0.35) {
        // Closed lower section.
        let last = rows.len() - 1;
        rows[last] = Row {
            weight: 1.4,
            cells: doors(rng, (cols * 2).min(4)),
        };
    }
    let base = random_base(rng, [0.45, 0.4, 0.05, 0.1]);
    let mut s = common(rng, w, h, d, base, rows);
    s.cornice = rng.chance(0.2);
    s
}

fn nightstand(rng: &mut Rng) -> Spec {
    let w = rng.range(0.4, 0.6);
    let h = rng.range(0.45, 0.7);
    let d = rng.range(0.35, 0.45);
    let rows = match pick_weighted(rng, &[0.3, 0.3, 0.2, 0.2]) {
        0 => vec![
            Row {
                weight: 1.0,
                cells: vec![Cell::Drawer],
            },
            Row {
                weight: 1.0,
                cells: vec![Cell::Drawer],
            },
        ],
        1 => vec![
            Row {
                weight: 0.6,
                cells: vec![Cell::Drawer],
            },
            Row {
                weight: 1.0,
                cells: vec![Cell::Open(0)],
            },
        ],
        2 => vec![
            Row {
                weight: 0.5,
                cells: vec![Cell::Drawer],
            },
            Row {
                weight: 1.2,
                cells: doors(rng, 1),
            },
        ],
        _ => vec![
            Row {
                weight: 1.0,
                cells: vec![Cell::Drawer],
            },
            Row {
                weight: 1.0,
                cells: vec![Cell::Drawer],
            },
            Row {
                weight: 1.0,
                cells: vec![Cell::Drawer],
            },
        ],
    };
    let base = random_base(rng, [0.15, 0.25, 0.45, 0.15]);
    common(rng, w, h, d, base, rows)
}

fn sideboard(rng: &mut Rng) -> Spec {
    let w = rng.range(1.2, 2.2);
    let h = rng.range(0.7, 0.95);
    let d = rng.range(0.4, 0.5);
    let cols = rng.int(2, 4) as usize;
    let mut rows = Vec::new();
    if rng.chance(0.5) {
        rows.push(Row {
            weight: 0.25,
            cells: vec![Cell::Drawer; cols],
        });
    }
    let mut cells = doors(rng, cols);
    if cols >= 3 && rng.chance(0.4) {
        // The middle cell becomes an open compartment or a large drawer.
        cells[cols / 2] = if rng.chance(0.5) {
            Cell::Open(1)
        } else {
            Cell::Drawer
        };
    }
    rows.push(Row { weight: 1.0, cells });
    let base = random_base(rng, [0.1, 0.3, 0.5, 0.1]);
    let mut s = common(rng, w, h, d, base, rows);
    s.overhang = s.overhang.max(if rng.chance(0.5) {
        rng.range(0.01, 0.03)
    } else {
        0.0
    });
    s
}

fn media_unit(rng: &mut Rng) -> Spec {
    let w = rng.range(1.2, 2.0);
    let h = rng.range(0.4, 0.6);
    let d = rng.range(0.35, 0.5);
    let cols = rng.int(2, 4) as usize;
    let cells: Vec<Cell> = (0..cols)
        .map(|i| match pick_weighted(rng, &[0.4, 0.3, 0.3]) {
            0 => Cell::Open(if rng.chance(0.3) { 1 } else { 0 }),
            1 => Cell::Drawer,
            _ => Cell::Door(i % 2 == 0),
        })
        .collect();
    let mut rows = vec![Row { weight: 1.0, cells }];
    if rng.chance(0.3) {
        rows.insert(
            0,
            Row {
                weight: 0.6,
                cells: vec![Cell::Open(0); 1],
            },
        );
    }
    let base = random_base(rng, [0.3, 0.3, 0.3, 0.1]);
    common(rng, w, h, d, base, rows)
}

fn display_cabinet(rng: &mut Rng) -> Spec {
    let n = rng.int(1, 2) as usize;
    let w = n as f32 * rng.range(0.4, 0.55);
    let h = rng.range(1.3, 2.0);
    let d = rng.range(0.35, 0.5);
    let glass: Vec<Cell> = (0..n)
        .map(|i| Cell::GlassDoor(n == 1 || i % 2 == 0))
        .collect();
    let mut rows = vec![Row {
        weight: 1.0,
        cells: glass,
    }];
    if rng.chance(0.6) {
        rows.push(Row {
            weight: rng.range(0.3, 0.5),
            cells: doors(rng, n),
        });
    }
    let base = random_base(rng, [0.1, 0.4, 0.3, 0.2]);
    let mut s = common(rng, w, h, d, base, rows);
    s.cornice = rng.chance(0.5);
    s
}

/// Vertical filing cabinet: narrow (0.38–0.47 m, letter / legal), deep (0.6–0.7 m), two
/// to five full-width drawers with bar pulls; 0.7 m (two drawers) to 1.35 m (five).
fn file_cabinet(rng: &mut Rng) -> Spec {
    let drawers = rng.int(2, 5) as usize;
    let w = rng.range(0.38, 0.47);
    let h = 0.1 + drawers as f32 * rng.range(0.28, 0.31);
    let d = rng.range(0.6, 0.7);
    let rows = (0..drawers)
        .map(|_| Row {
            weight: 1.0,
            cells: vec![Cell::Drawer],
        })
        .collect();
    let base = random_base(rng, [0.6, 0.4, 0.0, 0.0]);
    let mut s = common(rng, w, h, d, base, rows);
    s.handle = Handle::Bar;
    s.overhang = 0.0;
    s.raised_panels = false;
    s
}

/// Locker bank: one to four narrow (0.3–0.4 m) full-height or two-tier doors, 1.8–1.95
/// m tall, 0.45–0.5 m deep, on a plinth or legs.
fn locker(rng: &mut Rng) -> Spec {
    let n = rng.int(1, 4) as usize;
    let w = n as f32 * rng.range(0.3, 0.4);
    let h = rng.range(1.8, 1.95);
    let d = rng.range(0.45, 0.5);
    let tiers = if rng.chance(0.35) { 2 } else { 1 };
    let rows = (0..tiers)
        .map(|_| Row {
            weight: 1.0,
            cells: (0..n).map(|_| Cell::Door(true)).collect(),
        })
        .collect();
    let base = random_base(rng, [0.3, 0.5, 0.2, 0.0]);
    let mut s = common(rng, w, h, d, base, rows);
    s.handle = Handle::Bar;
    s.overhang = 0.0;
    s.raised_panels = rng.chance(0.5);
    s
}

/// Kitchen base unit: counter height 0.87–0.92 m, 0.58–0.62 m deep, 0.6–2.4 m of doors
/// under a row of drawers, a worktop overhanging 2–4 cm and a recessed plinth.
fn kitchen_cabinet(rng: &mut Rng) -> Spec {
    let cols = rng.int(1, 4) as usize;
    let w = cols as f32 * rng.range(0.5, 0.6);
    let h = rng.range(0.87, 0.92);
    let d = rng.range(0.58, 0.62);
    let rows = vec![
        Row {
            weight: 0.22,
            cells: vec![Cell::Drawer; cols],
        },
        Row {
            weight: 1.0,
            cells: doors(rng, cols),
        },
    ];
    let base = Base::Plinth(rng.range(0.1, 0.15));
    let mut s = common(rng, w, h, d, base, rows);
    s.overhang = rng.range(0.02, 0.04);
    s.t = s.t.max(0.025);
    s
}

/// Free-standing kitchen / pantry cupboard 1.8–2.2 m tall and 0.8–1.4 m wide: a lower
/// cabinet 0.8–0.95 m high and 0.45–0.6 m deep with two doors (half with a row of two
/// drawers above them) under a counter top overhanging 2–4 cm; above it either an open
/// shelf band 0.25–0.4 m high (the upper carcass's sides and back carried down to the
/// counter, sometimes with a shelf) or nothing, leaving a counter ledge in front of the
/// upper cabinet; the upper cabinet 0.28–0.4 m deep, set flush at the back, with two
/// doors (a third of them glazed) and often a cornice.
fn cupboard(rng: &mut Rng) -> Mesh {
    let total = rng.range(1.8, 2.2);
    let w = rng.range(0.8, 1.4);
    let d_low = rng.range(0.45, 0.6);
    let d_up = rng.range(0.28, 0.4).min(d_low - 0.08);
    let h_low = rng.range(0.8, 0.95);
    let band = if rng.chance(0.6) {
        rng.range(0.25, 0.4)
    } else {
        0.0
    };
    let mut rows = Vec::new();
    if rng.chance(0.5) {
        rows.push(Row {
            weight: 0.22,
            cells: vec![Cell::Drawer; 2],
        });
    }
    rows.push(Row {
        weight: 1.0,
        cells: doors(rng, 2),
    });
    let base = random_base(rng, [0.2, 0.5, 0.05, 0.25]);
    let mut lower = common(rng, w, h_low, d_low, base, rows);
    lower.overhang = rng.range(0.02, 0.04);
    lower.t = lower.t.max(0.02);
    let glass = rng.chance(0.33);
    let up_cells = if glass {
        vec![Cell::GlassDoor(true), Cell::GlassDoor(false)]
    } else {
        doors(rng, 2)
    };
    let h_up = total - h_low - band;
    let mut upper = common(
        rng,
        w,
        h_up,
        d_up,
        Base::None,
        vec![Row {
            weight: 1.0,
            cells: up_cells,
        }],
    );
    upper.handle = lower.handle;
    upper.raised_panels = lower.raised_panels;
    upper.overhang = 0.0;
    upper.cornice = rng.chance(0.55);
    let mut b = Builder::new();
    b.add(build(rng, &lower));
    let counter = h_low;
    let zb = -0.5 * d_low;
    let shift = zb + 0.5 * d_up;
    b.add(build(rng, &upper).translated([0.0, counter + band, shift]));
    if band > 0.0 {
        // Sides and back of the open band, and maybe a shelf in it.
        let t = upper.t;
        let (x0, x1) = (-0.5 * w, 0.5 * w);
        let (y0, y1) = (counter - 0.005, counter + band + 0.005);
        let z1 = zb + d_up;
        b.add(cuboid([x0, y0, zb], [x0 + t, y1, z1]));
        b.add(cuboid([x1 - t, y0, zb], [x1, y1, z1]));
        b.add(cuboid([x0 + t, y0, zb], [x1 - t, y1, zb + 0.6 * t]));
        if rng.chance(0.35) {
            let y = counter + band * rng.range(0.45, 0.6);
            b.add(cuboid(
                [x0 + t, y - 0.5 * t, zb],
                [x1 - t, y + 0.5 * t, zb + 0.7 * d_up],
            ));
        }
    }
    b.finish()
}

/// Builds the mesh for a spec.
fn build(rng: &mut Rng, s: &Spec) -> Mesh {
    let mut b = Builder::new();
    let t = s.t;
    let base_h = match s.base {
        Base::None => 0.0,
        Base::Plinth(h) | Base::Legs(_, h) | Base::Feet(h) => h,
    };
    let (x0, x1) = (-0.5 * s.w, 0.5 * s.w);
    let (z0, z1) = (-0.5 * s.d, 0.5 * s.d);
    let y0 = base_h;
    let y1 = s.h - if s.overhang > 0.0 { t } else { 0.0 } - if s.cornice { 0.05 } else { 0.0 };
    // Carcass panels.
    b.add(cuboid([x0, y0, z0], [x0 + t, y1, z1]));
    b.add(cuboid([x1 - t, y0, z0], [x1, y1, z1]));
    b.add(cuboid([x0 + t, y0, z0], [x1 - t, y0 + t, z1]));
    b.add(cuboid([x0 + t, y1 - t, z0], [x1 - t, y1, z1]));
    b.add(cuboid([x0 + t, y0 + t, z0], [x1 - t, y1 - t, z0 + 0.6 * t]));
    if s.overhang > 0.0 {
        let o = s.overhang;
        b.add(cuboid(
            [x0 - o, y1, z0 - 0.3 * o],
            [x1 + o, y1 + t, z1 + o + 0.02],
        ));
    }
    if s.cornice {
        let top = if s.overhang > 0.0 { y1 + t } else { y1 };
        let o = 0.02;
        b.add(cuboid(
            [x0 - 0.5 * o, top, z0],
            [x1 + 0.5 * o, top + 0.03, z1 + 0.5 * o + 0.02],
        ));
        b.add(cuboid(
            [x0 - o, top + 0.03, z0],
            [x1 + o, s.h, z1 + o + 0.02],
        ));
    }
    // Rows from the top down.
    let inner_top = y1 - t;
    let inner_bot = y0 + t;
    let total: f32 = s.rows.iter().map(|r| r.weight.max(0.05)).sum();
    let avail = inner_top - inner_bot - t * (s.rows.len() as f32 - 1.0);
    let mut ytop = inner_top;
    let front_t = rng.range(0.016, 0.022);
    let zf = z1;
    for (ri, row) in s.rows.iter().enumerate() {
        let rh = avail * row.weight.max(0.05) / total;
        let ybot = ytop - rh;
        if ri + 1 < s.rows.len() {
            b.add(cuboid([x0 + t, ybot - t, z0], [x1 - t, ybot, z1]));
        }
        let ncol = row.cells.len().max(1);
        let cw = (s.w - 2.0 * t - t * (ncol as f32 - 1.0)) / ncol as f32;
        for (ci, cell) in row.cells.iter().enumerate() {
            let cx0 = x0 + t + ci as f32 * (cw + t);
            let cx1 = cx0 + cw;
            if ci + 1 < ncol {
                b.add(cuboid([cx1, ybot, z0], [cx1 + t, ytop, z1]));
            }
            // Front covers the cell plus half the surrounding panels, minus the gap.
            let fx0 = cx0 - 0.5 * t + 0.5 * s.gap - if ci == 0 { 0.5 * t } else { 0.0 };
            let fx1 = cx1 + 0.5 * t - 0.5 * s.gap + if ci + 1 == ncol { 0.5 * t } else { 0.0 };
            let fy0 =
                ybot - 0.5 * t + 0.5 * s.gap - if ri + 1 == s.rows.len() { 0.5 * t } else { 0.0 };
            let fy1 = ytop + 0.5 * t - 0.5 * s.gap + if ri == 0 { 0.5 * t } else { 0.0 };
            let fcx = 0.5 * (fx0 + fx1);
            let fcy = 0.5 * (fy0 + fy1);
            let fw = fx1 - fx0;
            let fh = fy1 - fy0;
            match *cell {
                Cell::Open(n) => {
                    for k in 1..=n {
                        let y = ybot + rh * k as f32 / (n + 1) as f32;
                        b.add(cuboid(
                            [cx0, y - 0.5 * t, z0],
                            [cx1, y + 0.5 * t, z1 - 0.01],
                        ));
                    }
                }
                Cell::Drawer => {
                    b.add(cuboid([fx0, fy0, zf - 0.002], [fx1, fy1, zf + front_t]));
                    if s.raised_panels && fh > 0.1 {
                        b.add(cuboid_centered(
                            [fcx, fcy, zf + front_t + 0.003],
                            [fw - 0.06, fh - 0.06, 0.008],
                        ));
                    }
                    let face = [fcx, fcy, zf + front_t];
                    match s.handle {
                        Handle::Knob => {
                            if fw > 0.6 {
                                b.add(knob([fcx - 0.25 * fw, fcy, face[2]], 0.03));
                                b.add(knob([fcx + 0.25 * fw, fcy, face[2]], 0.03));
                            } else {
                                b.add(knob(face, 0.03));
                            }
                        }
                        Handle::Bar => {
                            b.add(bar_handle(face, (0.35 * fw).clamp(0.08, 0.3), true, 0.025));
                        }
                        Handle::None => {
                            // A finger groove along the top edge.
                            b.add(cuboid(
                                [fx0, fy1 - 0.02, zf + front_t],
                                [fx1, fy1 - 0.012, zf + front_t + 0.006],
                            ));
                        }
                    }
                }
                Cell::Door(right) | Cell::GlassDoor(right) => {
                    let glass = matches!(cell, Cell::GlassDoor(_));
                    if glass {
                        let fr = 0.05f32.min(0.2 * fw);
                        b.add(cuboid(
                            [fx0, fy0, zf - 0.002],
                            [fx0 + fr, fy1, zf + front_t],
                        ));
                        b.add(cuboid(
                            [fx1 - fr, fy0, zf - 0.002],
                            [fx1, fy1, zf + front_t],
                        ));
                        b.add(cuboid(
                            [fx0 + fr, fy0, zf - 0.002],
                            [fx1 - fr, fy0 + fr, zf + front_t],
                        ));
                        b.add(cuboid(
                            [fx0 + fr, fy1 - fr, zf - 0.002],
                            [fx1 - fr, fy1, zf + front_t],
                        ));
                        // Shelves visible behind the glass.
                        let n = ((rh / 0.35).round() as usize).max(1);
                        for k in 1..n {
                            let y = ybot + rh * k as f32 / n as f32;
                            b.add(cuboid(
                                [cx0, y - 0.5 * t, z0],
                                [cx1, y + 0.5 * t, z1 - 0.03],
                            ));
                        }
                    } else {
                        b.add(cuboid([fx0, fy0, zf - 0.002], [fx1, fy1, zf + front_t]));
                        if s.raised_panels {
                            let m = 0.06f32.min(0.2 * fw);
                            b.add(cuboid_centered(
                                [fcx, fcy, zf + front_t + 0.003],
                                [fw - 2.0 * m, fh - 2.0 * m, 0.008],
                            ));
                        }
                    }
                    let hx = if right { fx1 - 0.04 } else { fx0 + 0.04 };
                    let hy = if fh > 1.0 {
                        fy0 + 0.55 * fh.min(1.9) - 0.1
                    } else {
                        fcy
                    };
                    let hy = if ri == 0 && s.rows.len() > 1 && fh < 0.6 {
                        fy0 + 0.12f32.min(0.3 * fh)
                    } else {
                        hy
                    };
                    let face = [hx, hy, zf + front_t];
                    match s.handle {
                        Handle::Knob => {
                            b.add(knob(face, 0.03));
                        }
                        Handle::Bar => {
                            b.add(bar_handle(face, (0.25 * fh).clamp(0.1, 0.4), false, 0.025));
                        }
                        Handle::None => {
                            b.add(cuboid_centered(
                                face,
                                [0.012, (0.2 * fh).clamp(0.06, 0.3), 0.012],
                            ));
                        }
                    }
                }
            }
        }
        ytop = ybot - t;
    }
    // Base.
    match s.base {
        Base::None => {}
        Base::Plinth(h) => {
            let r = 0.03;
            b.add(cuboid(
                [x0 + r, 0.0, z0 + 0.01],
                [x1 - r, h + 0.002, z1 - r],
            ));
        }
        Base::Feet(h) => {
            let round = rng.chance(0.5);
            for x in [x0 + 0.05, x1 - 0.05] {
                for z in [z0 + 0.05, z1 - 0.05] {
                    if round {
                        b.add(ellipsoid(
                            [x, 0.5 * h + 0.003, z],
                            [0.04, 0.5 * h + 0.004, 0.04],
                            10,
                        ));
                    } else {
                        b.add(leg(
                            LegStyle::TaperedSquare,
                            [x, h + 0.002, z],
                            [x, 0.0, z],
                            0.07,
                            0.05,
                        ));
                    }
                }
            }
        }
        Base::Legs(style, h) => {
            let lw = rng.range(0.03, 0.05);
            let splay = if rng.chance(0.4) {
                rng.range(0.0, 0.04)
            } else {
                0.0
            };
            let inset = 0.04;
            let mut xs = vec![x0 + inset, x1 - inset];
            if s.w > 1.6 {
                xs.push(0.0);
            }
            for &x in &xs {
                for z in [z0 + inset, z1 - inset] {
                    let sx = if x < -0.01 {
                        -1.0
                    } else if x > 0.01 {
                        1.0
                    } else {
                        0.0
                    };
                    let sz = if z < 0.0 { -1.0 } else { 1.0 };
                    b.add(leg(
                        style,
                        [x, h + 0.002, z],
                        [x + sx * splay, 0.0, z + sz * splay],
                        lw,
                        lw * 0.6,
                    ));
                }
            }
        }
    }
    b.finish()
}
