//! Marching cubes: the isosurface of a scalar grid as a welded, consistently oriented
//! triangle mesh.
//!
//! * Samples sit at voxel centres: sample `(i, j, k)` is at `(i + 0.5, j + 0.5, k + 0.5)`
//!   in the grid's voxel units; a cell joins eight neighbouring samples. Output
//!   positions are in those units ([`marching_cubes`]) or in the object frame
//!   ([`marching_cubes_in_frame`], scaled by [`voxel_size`]).
//! * A sample is *inside* when its value is below `level` (`v < level`; NaN counts as
//!   outside, `-inf` as inside). For a distance field the inside is the region closer
//!   to the surface than `level`.
//! * Vertices lie on the cell edges whose two samples are on different sides, placed
//!   by linear interpolation, and each such edge has exactly one vertex shared by all
//!   cells around it (the mesh is welded: a closed isosurface gives a watertight,
//!   edge-manifold mesh).
//! * Triangles are wound counter-clockwise seen from outside, i.e. their normals point
//!   towards increasing values (away from the inside); per-vertex normals are the
//!   field's gradient (central differences at the samples, interpolated along the edge),
//!   normalised, pointing the same way.
//!
//! # The case table
//!
//! The 256-case table is the classic marching-cubes triangulation, computed at compile
//! time by [`build_case_table`] rather than transcribed: on each cube face the contour
//! segments cut off each run of inside corners (so an ambiguous face, two inside
//! corners on a diagonal, separates them — the same rule from both cubes sharing the
//! face, hence no cracks); the face segments, directed counter-clockwise seen from
//! outside the cube, chain into closed polygons through the cut edges, and each
//! polygon is fanned into triangles from a vertex whose diagonals stay off the cube's
//! faces (so no chord is shared with a neighbouring cube: the mesh is edge-manifold). Corner `c` of a cell is at offset
//! `(c & 1, c >> 1 & 1, c >> 2 & 1)`; edges `0..4` run along x, `4..8` along y, `8..12`
//! along z (see [`EDGE_CORNERS`]).

use crate::conventions::voxel_size;
use crate::grid::Grid;

use super::Mesh;

mod tables;

pub use tables::{CASE_TABLE, CaseTriangles, EDGE_CORNERS, MAX_CASE_TRIANGLES, build_case_table};

const NONE: u32 = u32::MAX;

/// The isosurface `value = level` of `grid` as a welded mesh in the grid's voxel units
/// (sample centres at `i + 0.5`), with gradient normals. Triangles face increasing
/// values. A grid with a side shorter than 2, or without a sign change, gives an empty
/// mesh. Surfaces that reach the grid's border are left open there; see
/// [`marching_cubes_closed`].
///
/// Slabs of cells along z run in parallel and are welded at the slices they share; the
/// mesh (vertex and triangle order included) is the same as one pass over the grid.
/// Rows of samples all on one side are skipped whole (no edge or cell between such rows
/// is cut), so a surface in a small part of the grid costs little more than reading it.
pub fn marching_cubes(grid: &Grid<f32>, level: f32) -> Mesh {
    let cells = grid.dims()[2].saturating_sub(1);
    let slabs = 2 * rayon::current_num_threads();
    marching_cubes_chunked(grid, level, cells.div_ceil(slabs).max(MIN_SLAB_CELLS))
}

/// Fewest cells along z of a parallel slab.
const MIN_SLAB_CELLS: usize = 12;

/// [`marching_cubes`] in slabs of `slab` cells along z.
fn marching_cubes_chunked(grid: &Grid<f32>, level: f32, slab: usize) -> Mesh {
    let [nx, ny, nz] = grid.dims();
    if nx < 2 || ny < 2 || nz < 2 {
        return Mesh::new();
    }
    let sxy = nx * ny;
    let bounds: Vec<(usize, usize)> = (0..nz - 1)
        .step_by(slab.max(1))
        .map(|z0| (z0, (z0 + slab.max(1)).min(nz - 1)))
        .collect();
    let mut slabs: Vec<Slab> = if bounds.len() == 1 {
        vec![marching_cubes_slab(grid, level, 0, nz - 1)]
    } else {
        use rayon::prelude::*;
        bounds
            .par_iter()
            .map(|&(z0, z1)| marching_cubes_slab(grid, level, z0, z1))
            .collect()
    };
    let mut first = slabs.remove(0);
    let mut mesh = std::mem::take(&mut first.mesh);
    // Global ids of the vertices on the x- and y-edges of the last slice so far.
    let (mut last_x, mut last_y) = (first.last_x, first.last_y);
    let mut map = Vec::new();
    for s in slabs {
        // The slab's first slice is the previous slab's last: its vertices (the slab's
        // first `shared` ones) are the previous slab's.
        let shared = s
            .first_x
            .iter()
            .chain(&s.first_y)
            .filter(|&&v| v != NONE)
            .count();
        let offset = mesh.positions.len() as u32;
        map.clear();
        map.resize(shared, NONE);
        for i in 0..sxy {
            for (own, prev) in [(s.first_x[i], last_x[i]), (s.first_y[i], last_y[i])] {
                if own != NONE {
                    map[own as usize] = prev;
                }
            }
        }
        let global = |v: u32| -> u32 {
            if (v as usize) < shared {
                map[v as usize]
            } else {
                v - shared as u32 + offset
            }
        };
        mesh.positions
            .extend_from_slice(&s.mesh.positions[shared..]);
        mesh.normals.extend_from_slice(&s.mesh.normals[shared..]);
        mesh.triangles
            .extend(s.mesh.triangles.iter().map(|t| t.map(global)));
        last_x = s
            .last_x
            .iter()
            .map(|&v| if v == NONE { NONE } else { global(v) })
            .collect();
        last_y = s
            .last_y
            .iter()
            .map(|&v| if v == NONE { NONE } else { global(v) })
            .collect();
    }
    debug_assert!(mesh.triangles.iter().flatten().all(|&v| v != NONE));
    mesh
}

/// The isosurface of the cells `z0..z1` (sample slices `z0..=z1`) with slab-local
/// vertex ids, the first slice's vertices first.
struct Slab {
    mesh: Mesh,
    /// Vertex ids on the x- and y-edges of slice `z0` and of slice `z1`.
    first_x: Vec<u32>,
    first_y: Vec<u32>,
    last_x: Vec<u32>,
    last_y: Vec<u32>,
}

fn marching_cubes_slab(grid: &Grid<f32>, level: f32, z0: usize, z1: usize) -> Slab {
    let [nx, ny, _] = grid.dims();
    let mut mesh = Mesh::new();
    let data = grid.data();
    let sxy = nx * ny;
    let mut b = Builder {
        grid,
        level,
        mesh: &mut mesh,
    };

    // Inside flags (0/1) of two sample slices, z and z+1 (a ring indexed by z & 1), and
    // per row of each whether it is all outside, all inside or mixed ([`RowKind`]).
    let mut masks = [vec![0u8; sxy], vec![0u8; sxy]];
    let mut kinds = [vec![RowKind::Out; ny], vec![RowKind::Out; ny]];
    // Vertex ids on the x- and y-edges of the same two slices and on the z-edges
    // between them, indexed by the edge's base sample (x + y·nx).
    let mut xe = [vec![NONE; sxy], vec![NONE; sxy]];
    let mut ye = [vec![NONE; sxy], vec![NONE; sxy]];
    let mut ze = vec![NONE; sxy];

    let r0 = z0 & 1;
    fill_mask(
        &mut masks[r0],
        &mut kinds[r0],
        &data[z0 * sxy..(z0 + 1) * sxy],
        level,
    );
    slice_edges(&mut b, z0, &masks[r0], &kinds[r0], &mut xe[r0], &mut ye[r0]);
    let (first_x, first_y) = (xe[r0].clone(), ye[r0].clone());
    let mut triangles = Vec::new();
    for z in z0..z1 {
        let (s0, s1) = (z & 1, 1 - (z & 1));
        let (m0, m1) = {
            let (lo, hi) = masks.split_at_mut(1);
            if s0 == 0 {
                (&mut lo[0], &mut hi[0])
            } else {
                (&mut hi[0], &mut lo[0])
            }
        };
        let (k0, k1) = {
            let (lo, hi) = kinds.split_at_mut(1);
            if s0 == 0 {
                (&mut lo[0], &mut hi[0])
            } else {
                (&mut hi[0], &mut lo[0])
            }
        };
        fill_mask(m1, k1, &data[(z + 1) * sxy..(z + 2) * sxy], level);
        slice_edges(&mut b, z + 1, m1, k1, &mut xe[s1], &mut ye[s1]);
        let base = z * sxy;
        for y in 0..ny {
            let row = y * nx..(y + 1) * nx;
            if RowKind::same_uniform(&[k0[y], k1[y]]) {
                ze[row].fill(NONE);
                continue;
            }
            for (x, i) in row.enumerate() {
                ze[i] = if m0[i] != m1[i] {
                    b.vertex([x, y, z], 2, data[base + i], data[base + sxy + i])
                } else {
                    NONE
                };
            }
        }

        let (xs, ys, zs) = (&xe, &ye, &ze);
        for y in 0..ny - 1 {
            // Four rows all outside or all inside: no cell of theirs is cut.
            if RowKind::same_uniform(&[k0[y], k0[y + 1], k1[y], k1[y + 1]]) {
                continue;
            }
            let ra = &m0[y * nx..(y + 1) * nx];
            let rb = &m0[(y + 1) * nx..(y + 2) * nx];
            let rc = &m1[y * nx..(y + 1) * nx];
            let rd = &m1[(y + 1) * nx..(y + 2) * nx];
            // Corner bits of the cell's low-x (bits 0, 2, 4, 6) side at column x; the
            // high-x side of one cell is the low-x side of the next.
            let column = |x: usize| ra[x] | (rb[x] << 2) | (rc[x] << 4) | (rd[x] << 6);
            let mut low = column(0);
            for x in 0..nx - 1 {
                let high = column(x + 1);
                let case = (low | (high << 1)) as usize;
                low = high;
                if case == 0 || case == 255 {
                    continue;
                }
                let entry = &CASE_TABLE[case];
                let i = y * nx + x;
                let edge_vertex = |e: u8| -> u32 {
                    let k = (e & 3) as usize;
                    match e >> 2 {
                        0 => xs[if k >> 1 == 0 { s0 } else { s1 }][i + (k & 1) * nx],
                        1 => ys[if k >> 1 == 0 { s0 } else { s1 }][i + (k & 1)],
                        _ => zs[i + (k & 1) + (k >> 1) * nx],
                    }
                };
                for t in &entry.edges[..entry.count as usize] {
                    let tri = [edge_vertex(t[0]), edge_vertex(t[1]), edge_vertex(t[2])];
                    debug_assert!(tri.iter().all(|&v| v != NONE));
                    triangles.push(tri);
                }
            }
        }
    }
    mesh.triangles = triangles;
    let r1 = z1 & 1;
    let [last_x, last_y] = [&mut xe[r1], &mut ye[r1]].map(std::mem::take);
    Slab {
        mesh,
        first_x,
        first_y,
        last_x,
        last_y,
    }
}

/// What a row of samples holds: only outside, only inside, or both.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RowKind {
    Out,
    In,
    Mixed,
}

impl RowKind {
    /// All rows are all outside, or all are all inside: no edge or cell between them
    /// is cut.
    #[inline]
    fn same_uniform(rows: &[RowKind]) -> bool {
        rows[0] != RowKind::Mixed && rows.iter().all(|&k| k == rows[0])
    }
}

/// `mask[i] = 1` where `values[i]` is inside (below `level`), and the kind of each row
/// of `kinds.len()` rows.
fn fill_mask(mask: &mut [u8], kinds: &mut [RowKind], values: &[f32], level: f32) {
    let nx = mask.len() / kinds.len();
    for ((row, kind), vals) in mask
        .chunks_exact_mut(nx)
        .zip(kinds.iter_mut())
        .zip(values.chunks_exact(nx))
    {
        let mut inside = 0usize;
        for (m, &v) in row.iter_mut().zip(vals) {
            *m = (v < level) as u8;
            inside += *m as usize;
        }
        *kind = match inside {
            0 => RowKind::Out,
            k if k == nx => RowKind::In,
            _ => RowKind::Mixed,
        };
    }
}

/// Vertices on the sign-changing x- and y-edges of sample slice `z`.
fn slice_edges(
    b: &mut Builder,
    z: usize,
    mask: &[u8],
    kinds: &[RowKind],
    xs: &mut [u32],
    ys: &mut [u32],
) {
    let [nx, ny, _] = b.grid.dims();
    let sxy = nx * ny;
    let values = &b.grid.data()[z * sxy..(z + 1) * sxy];
    xs.fill(NONE);
    ys.fill(NONE);
    for y in 0..ny {
        if kinds[y] != RowKind::Mixed {
            continue;
        }
        let row = &mask[y * nx..(y + 1) * nx];
        for x in 0..nx - 1 {
            if row[x] != row[x + 1] {
                let i = y * nx + x;
                xs[i] = b.vertex([x, y, z], 0, values[i], values[i + 1]);
            }
        }
    }
    for y in 0..ny - 1 {
        if RowKind::same_uniform(&kinds[y..y + 2]) {
            continue;
        }
        let row = &mask[y * nx..(y + 1) * nx];
        let next = &mask[(y + 1) * nx..(y + 2) * nx];
        for x in 0..nx {
            if row[x] != next[x] {
                let i = y * nx + x;
                ys[i] = b.vertex([x, y, z], 1, values[i], values[i + nx]);
            }
        }
    }
}

/// [`marching_cubes`] mapped into the object frame: positions scaled by
/// `voxel_size(dims[0])` (the grid covers the cube `[0, 32]³`).
pub fn marching_cubes_in_frame(grid: &Grid<f32>, level: f32) -> Mesh {
    let mut mesh = marching_cubes(grid, level);
    let s = voxel_size(grid.dims()[0]);
    for p in &mut mesh.positions {
        *p = [p[0] * s, p[1] * s, p[2] * s];
    }
    mesh
}

/// Like [`marching_cubes`], but every sample outside the grid counts as `outside`
/// (which should be above `level`), so a surface that reaches the border is closed
/// there and the mesh is watertight. Positions are in the same voxel units as
/// [`marching_cubes`]; the closing caps lie half a voxel beyond the outermost samples
/// (when `outside` is far above `level`, close to them).
pub fn marching_cubes_closed(grid: &Grid<f32>, level: f32, outside: f32) -> Mesh {
    let [nx, ny, nz] = grid.dims();
    if nx == 0 || ny == 0 || nz == 0 {
        return Mesh::new();
    }
    let dims = [nx + 2, ny + 2, nz + 2];
    let mut padded = Grid::new(dims, outside);
    for z in 0..nz {
        for y in 0..ny {
            let src = &grid.data()[grid.index(0, y, z)..grid.index(0, y, z) + nx];
            let start = padded.index(1, y + 1, z + 1);
            padded.data_mut()[start..start + nx].copy_from_slice(src);
        }
    }
    let mut mesh = marching_cubes(&padded, level);
    for p in &mut mesh.positions {
        *p = [p[0] - 1.0, p[1] - 1.0, p[2] - 1.0];
    }
    mesh
}

/// Creates vertices on sign-changing edges.
struct Builder<'a> {
    grid: &'a Grid<f32>,
    level: f32,
    mesh: &'a mut Mesh,
}

impl Builder<'_> {
    /// The vertex on the edge from sample `p` one step along `axis`, where the values
    /// are `v0` at `p` and `v1` at the other end.
    #[inline]
    fn vertex(&mut self, p: [usize; 3], axis: usize, v0: f32, v1: f32) -> u32 {
        let mut t = (self.level - v0) / (v1 - v0);
        if !t.is_finite() {
            t = 0.5;
        }
        let t = t.clamp(0.0, 1.0);
        let mut pos = [p[0] as f32 + 0.5, p[1] as f32 + 0.5, p[2] as f32 + 0.5];
        pos[axis] += t;
        let mut q = p;
        q[axis] += 1;
        let g0 = gradient(self.grid, p);
        let g1 = gradient(self.grid, q);
        let g = [
            g0[0] + t * (g1[0] - g0[0]),
            g0[1] + t * (g1[1] - g0[1]),
            g0[2] + t * (g1[2] - g0[2]),
        ];
        let l = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        let n = if l.is_finite() && l > 1e-20 {
            [g[0] / l, g[1] / l, g[2] / l]
        } else {
            // No usable gradient: the edge itself points from the inside out.
            let mut n = [0.0; 3];
            n[axis] = if v1 > v0 || (v0.is_nan() && !v1.is_nan()) {
                1.0
            } else {
                -1.0
            };
            n
        };
        self.mesh.positions.push(pos);
        self.mesh.normals.push(n);
        (self.mesh.positions.len() - 1) as u32
    }
}

/// Central-difference gradient at a sample (one-sided at the border), in value units
/// per voxel.
#[inline]
fn gradient(grid: &Grid<f32>, p: [usize; 3]) -> [f32; 3] {
    let dims = grid.dims();
    let mut g = [0f32; 3];
    for a in 0..3 {
        let mut lo = p;
        let mut hi = p;
        if p[a] > 0 {
            lo[a] -= 1;
        }
        if p[a] + 1 < dims[a] {
            hi[a] += 1;
        }
        let span = (hi[a] - lo[a]) as f32;
        if span > 0.0 {
            g[a] = (grid.get(hi[0], hi[1], hi[2]) - grid.get(lo[0], lo[1], lo[2])) / span;
        }
    }
    g
}

#[cfg(test)]
mod tests {
    #[test]
    fn slabs_give_the_mesh_of_one_pass() {
        // A wavy surface with many sign changes across slab borders.
        let n = 40;
        let mut g = Grid::new([n, n + 3, n - 5], 0.0f32);
        for z in 0..n - 5 {
            for y in 0..n + 3 {
                for x in 0..n {
                    let (fx, fy, fz) = (x as f32, y as f32, z as f32);
                    *g.get_mut(x, y, z) = (fx * 0.37).sin() + (fy * 0.23).cos() + (fz * 0.41).sin();
                }
            }
        }
        let one = marching_cubes_chunked(&g, 0.2, usize::MAX);
        assert!(one.triangle_count() > 1000);
        for slab in [1, 2, 3, 7, 12, 34] {
            let m = marching_cubes_chunked(&g, 0.2, slab);
            assert_eq!(m.positions, one.positions, "slab {slab}");
            assert_eq!(m.normals, one.normals, "slab {slab}");
            assert_eq!(m.triangles, one.triangles, "slab {slab}");
        }
        assert_eq!(marching_cubes(&g, 0.2).triangles, one.triangles);
    }

    use super::tables::{edge_of, share_face};
    use super::*;
    use crate::rng::Rng;
    use crate::vec3::{cross, dot, norm, sub};
    use std::collections::HashMap;

    fn field(dim: usize, mut f: impl FnMut([f32; 3]) -> f32) -> Grid<f32> {
        let mut g = Grid::cube(dim, 0.0f32);
        for z in 0..dim {
            for y in 0..dim {
                for x in 0..dim {
                    *g.get_mut(x, y, z) = f([x as f32 + 0.5, y as f32 + 0.5, z as f32 + 0.5]);
                }
            }
        }
        g
    }

    fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
        norm(sub(a, b))
    }

    fn assert_closed_and_oriented(m: &Mesh) -> usize {
        crate::mesh::closed_and_oriented(m).unwrap()
    }

    #[test]
    fn case_table_uses_exactly_the_cut_edges() {
        assert_eq!(CASE_TABLE[0].count, 0);
        assert_eq!(CASE_TABLE[255].count, 0);
        for (case, entry) in CASE_TABLE.iter().enumerate() {
            let mut cut = [false; 12];
            for (e, [a, b]) in EDGE_CORNERS.iter().enumerate() {
                assert_eq!(edge_of(*a as usize, *b as usize), e);
                cut[e] = ((case >> a) & 1) != ((case >> b) & 1);
            }
            let mut used = [false; 12];
            for t in &entry.edges[..entry.count as usize] {
                for &e in t {
                    used[e as usize] = true;
                }
            }
            assert_eq!(used, cut, "case {case}");
            // Single-corner cases are one triangle; the complement too.
            if case.count_ones() == 1 || case.count_ones() == 7 {
                assert_eq!(entry.count, 1, "case {case}");
            }
        }
        // The 15 classic configurations' triangle counts appear: e.g. two adjacent
        // corners = a quad = 2 triangles, four corners of a face = 2 triangles.
        assert_eq!(CASE_TABLE[0b0000_0011].count, 2);
        assert_eq!(CASE_TABLE[0b0000_1111].count, 2);
    }

    #[test]
    fn case_table_chords_stay_off_the_faces() {
        // Within a case, an edge used by two triangles is a chord through the cell; it
        // must not join two edges of one face (the neighbour cell could use it too).
        for (case, entry) in CASE_TABLE.iter().enumerate() {
            let mut uses: HashMap<(u8, u8), usize> = HashMap::new();
            for t in &entry.edges[..entry.count as usize] {
                for k in 0..3 {
                    let (a, b) = (t[k], t[(k + 1) % 3]);
                    *uses.entry((a.min(b), a.max(b))).or_default() += 1;
                }
            }
            for (&(a, b), &n) in &uses {
                assert!(n <= 2, "case {case}: edge pair {a}-{b} used {n} times");
                if n == 2 {
                    assert!(
                        !share_face(a as usize, b as usize),
                        "case {case}: chord {a}-{b} lies in a face"
                    );
                } else {
                    assert!(
                        share_face(a as usize, b as usize),
                        "case {case}: border {a}-{b} is not on a face"
                    );
                }
            }
        }
    }

    #[test]
    fn single_corner_triangle_faces_away_from_the_inside() {
        for corner in 0..8 {
            let entry = &CASE_TABLE[1 << corner];
            let c = [
                (corner & 1) as f32,
                ((corner >> 1) & 1) as f32,
                ((corner >> 2) & 1) as f32,
            ];
            let mid = |e: u8| {
                let [a, b] = EDGE_CORNERS[e as usize];
                let pa = [(a & 1) as f32, ((a >> 1) & 1) as f32, ((a >> 2) & 1) as f32];
                let pb = [(b & 1) as f32, ((b >> 1) & 1) as f32, ((b >> 2) & 1) as f32];
                [
                    (pa[0] + pb[0]) / 2.0,
                    (pa[1] + pb[1]) / 2.0,
                    (pa[2] + pb[2]) / 2.0,
                ]
            };
            let t = entry.edges[0].map(mid);
            let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
            let centre = [
                (t[0][0] + t[1][0] + t[2][0]) / 3.0,
                (t[0][1] + t[1][1] + t[2][1]) / 3.0,
                (t[0][2] + t[1][2] + t[2][2]) / 3.0,
            ];
            assert!(dot(n, sub(centre, c)) > 0.0, "corner {corner}");
        }
    }

    #[test]
    fn sphere_is_accurate_watertight_and_outward() {
        let c = [16.0f32; 3];
        let r = 10.0;
        let g = field(32, |p| dist(p, c) - r);
        let m = marching_cubes(&g, 0.0);
        m.validate().unwrap();
        assert!(m.triangle_count() > 1000);
        assert_eq!(m.normals.len(), m.vertex_count());
        let max_err = m
            .positions
            .iter()
            .map(|&p| (dist(p, c) - r).abs())
            .fold(0.0f32, f32::max);
        assert!(max_err < 0.05, "max radius error {max_err}");
        let edges = assert_closed_and_oriented(&m);
        // Sphere topology: V − E + F = 2 (welding shares every edge vertex).
        assert_eq!(
            m.vertex_count() as i64 - edges as i64 + m.triangle_count() as i64,
            2
        );
        for (p, n) in m.positions.iter().zip(&m.normals) {
            let radial = sub(*p, c);
            let l = dist(*p, c);
            assert!(dot(*n, radial) / l > 0.99, "normal {n:?} at {p:?}");
        }
        for i in 0..m.triangle_count() {
            let [a, b, cc] = m.triangle(i);
            let f = cross(sub(b, a), sub(cc, a));
            let t = m.triangles[i];
            let vn = [0, 1, 2].map(|k| m.normals[t[k] as usize]);
            let avg = [
                vn[0][0] + vn[1][0] + vn[2][0],
                vn[0][1] + vn[1][1] + vn[2][1],
                vn[0][2] + vn[1][2] + vn[2][2],
            ];
            let fl = dot(f, f).sqrt();
            assert!(fl > 0.0);
            assert!(
                dot(f, avg) / (fl * dot(avg, avg).sqrt()) > 0.8,
                "triangle {i} disagrees with gradient normals"
            );
        }
        // The area approaches 4πr².
        let area = m.area();
        let exact = 4.0 * std::f32::consts::PI * r * r;
        assert!(
            (area - exact).abs() / exact < 0.02,
            "area {area} vs {exact}"
        );
    }

    #[test]
    fn distance_field_level_one_gives_two_shells_facing_increasing_distance() {
        let c = [15.7f32, 16.2, 16.1];
        let r = 9.0;
        let g = field(32, |p| (dist(p, c) - r).abs());
        let m = marching_cubes(&g, 1.0);
        let edges = assert_closed_and_oriented(&m);
        assert_eq!(
            m.vertex_count() as i64 - edges as i64 + m.triangle_count() as i64,
            4,
            "two spheres"
        );
        let (mut inner, mut outer) = (0, 0);
        for (p, n) in m.positions.iter().zip(&m.normals) {
            let d = dist(*p, c);
            let radial = sub(*p, c);
            if d < r {
                assert!((d - (r - 1.0)).abs() < 0.05, "inner radius {d}");
                assert!(dot(*n, radial) < 0.0, "inner shell faces the centre");
                inner += 1;
            } else {
                assert!((d - (r + 1.0)).abs() < 0.05, "outer radius {d}");
                assert!(dot(*n, radial) > 0.0);
                outer += 1;
            }
        }
        assert!(inner > 100 && outer > inner);
    }

    #[test]
    fn random_fields_give_closed_oriented_meshes() {
        for seed in 0..6 {
            let mut rng = Rng::new(seed);
            let dim = 12;
            // Noise inside, a border of high values so every surface is closed.
            let g = field(dim, |p| {
                let border = p.iter().any(|&v| v < 1.0 || v > dim as f32 - 1.0);
                if border { 5.0 } else { rng.range(-1.0, 1.0) }
            });
            let m = marching_cubes(&g, 0.05);
            m.validate().unwrap();
            assert!(m.triangle_count() > 100);
            assert_closed_and_oriented(&m);
            // Every vertex lies on a cell edge between two samples of opposite sides.
            for p in &m.positions {
                let frac: Vec<f32> = p.iter().map(|v| (v - 0.5).fract()).collect();
                assert!(frac.iter().filter(|f| **f != 0.0).count() <= 1, "{p:?}");
            }
        }
    }

    #[test]
    fn uniform_grids_and_tiny_grids_are_empty() {
        assert!(marching_cubes(&Grid::cube(16, 3.0f32), 1.0).is_empty());
        assert!(marching_cubes(&Grid::cube(16, 0.0f32), 1.0).is_empty());
        assert!(marching_cubes(&Grid::new([1, 8, 8], 0.0f32), 1.0).is_empty());
        assert_eq!(
            marching_cubes(&Grid::cube(16, 3.0f32), 1.0).vertex_count(),
            0
        );
    }

    #[test]
    fn interpolation_places_vertices_on_the_level() {
        // A ramp along x: value = x-coordinate of the sample; level 3.25 lies between
        // samples 2 (at 2.5) and 3 (at 3.5), three quarters of the way: x = 3.25.
        let g = field(6, |p| p[0]);
        let m = marching_cubes(&g, 3.25);
        assert!(!m.is_empty());
        for (p, n) in m.positions.iter().zip(&m.normals) {
            assert!((p[0] - 3.25).abs() < 1e-5, "{p:?}");
            assert!((n[0] - 1.0).abs() < 1e-6);
        }
        // A plane spanning the grid: (6−1)² cells, 2 triangles each, all facing +x.
        assert_eq!(m.triangle_count(), 50);
        assert_eq!(m.vertex_count(), 36);
        for i in 0..m.triangle_count() {
            let [a, b, c] = m.triangle(i);
            assert!(cross(sub(b, a), sub(c, a))[0] > 0.0);
        }
    }

    #[test]
    fn frame_variant_scales_by_voxel_size() {
        let g = field(64, |p| dist(p, [32.0; 3]) - 20.0);
        let a = marching_cubes(&g, 0.0);
        let b = marching_cubes_in_frame(&g, 0.0);
        assert_eq!(a.triangles, b.triangles);
        for (p, q) in a.positions.iter().zip(&b.positions) {
            for k in 0..3 {
                assert!((p[k] * 0.5 - q[k]).abs() < 1e-5);
            }
        }
        // Radius 20 voxels at 64³ = 10 object-frame units around (16, 16, 16).
        let max_err = b
            .positions
            .iter()
            .map(|&p| (dist(p, [16.0; 3]) - 10.0).abs())
            .fold(0.0f32, f32::max);
        assert!(max_err < 0.03, "{max_err}");
    }

    #[test]
    fn closed_variant_caps_the_border() {
        // Everything inside: the open variant has nothing, the closed one is a box.
        let g = Grid::cube(8, 0.0f32);
        let m = marching_cubes_closed(&g, 1.0, 2.0);
        assert_closed_and_oriented(&m);
        let (lo, hi) = m.bounds().unwrap();
        // Caps halfway between the outer samples (0.5, 7.5) and the padding (−0.5, 8.5).
        assert!(
            lo.iter().all(|v| (v - 0.0).abs() < 1e-5) && hi.iter().all(|v| (v - 8.0).abs() < 1e-5),
            "{lo:?} {hi:?}"
        );
        for (p, n) in m.positions.iter().zip(&m.normals) {
            let outward = sub(*p, [4.0; 3]);
            assert!(dot(*n, outward) > 0.0);
        }
        // A sphere cut by the border becomes closed too.
        let cut = field(16, |p| dist(p, [8.0, 8.0, 2.0]) - 6.0);
        assert!(crate::mesh::closed_and_oriented(&marching_cubes(&cut, 0.0)).is_err());
        assert_closed_and_oriented(&marching_cubes_closed(&cut, 0.0, 100.0));
    }

    #[test]
    fn non_finite_samples_never_give_non_finite_vertices() {
        let mut g = field(10, |p| dist(p, [5.0; 3]) - 3.0);
        *g.get_mut(5, 5, 5) = f32::NEG_INFINITY;
        *g.get_mut(2, 5, 5) = f32::NAN;
        *g.get_mut(5, 2, 5) = f32::INFINITY;
        *g.get_mut(5, 8, 5) = f32::NEG_INFINITY;
        let m = marching_cubes(&g, 0.0);
        m.validate().unwrap();
        assert!(m.normals.iter().all(|n| n.iter().all(|v| v.is_finite())));
        assert!(!m.is_empty());
    }

    /// CPU time (user + system) of this process in seconds, from `/proc/self/stat`
    /// (Linux), so that the timing below is meaningful on a loaded machine.
    fn process_cpu_seconds() -> Option<f64> {
        let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
        let rest = &stat[stat.rfind(')')? + 2..];
        let f: Vec<&str> = rest.split_whitespace().collect();
        let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
        Some(ticks / 100.0)
    }

    /// Informal timing: `cargo test --release --lib mesh::isosurface -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn timing_128_sphere() {
        let g = field(128, |p| ((dist(p, [64.0; 3]) - 40.0).abs()).min(12.0));
        let _ = marching_cubes(&g, 4.0);
        let runs = 50;
        let cpu0 = process_cpu_seconds();
        let start = std::time::Instant::now();
        let mut best = f64::INFINITY;
        let mut tris = 0;
        for _ in 0..runs {
            let t = std::time::Instant::now();
            tris = marching_cubes(&g, 4.0).triangle_count();
            best = best.min(t.elapsed().as_secs_f64() * 1000.0);
        }
        let wall = start.elapsed().as_secs_f64() * 1000.0 / runs as f64;
        let cpu = match (cpu0, process_cpu_seconds()) {
            (Some(a), Some(b)) => format!("{:.2}", (b - a) * 1000.0 / runs as f64),
            _ => "n/a".into(),
        };
        println!(
            "marching_cubes 128³ two-shell DF: wall {wall:.2} ms/run (best {best:.2}), \
             CPU {cpu} ms/run, {tris} triangles"
        );
    }
}
