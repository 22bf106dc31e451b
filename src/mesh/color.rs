//! Vertex colours from a fused colour grid ([`paint`]): what the pipeline does to its
//! answer when the capture carried colour images.
//!
//! * **Seen.** A vertex takes the trilinear interpolation of the colours of the eight
//!   voxels around it, over those that have one (the weights of the others dropped
//!   and the rest renormalised), when the coloured ones carry at least
//!   [`MIN_SEEN_WEIGHT`] of the trilinear weight: the surface the frames saw, within
//!   the truncation band of the readings.
//! * **Carried.** Every other vertex takes the colour of the seen vertex nearest to it
//!   *along the mesh* (a multi-source Dijkstra over the edges, lengths in the mesh's
//!   units): the colour of the nearest seen surface of the same connected part, so a
//!   chair's unseen back takes the colour of its seen seat, never that of a separate
//!   part that merely lies close in space.
//! * **Grey.** A connected part with no seen vertex gets [`UNSEEN_GREY`], the neutral
//!   grey (0.7) the USDZ writer uses without colour.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::Mesh;
use crate::grid::Grid;

/// The colour of a part no frame saw (sRGB 179 ≈ 0.7, the USDZ writer's grey).
pub const UNSEEN_GREY: [u8; 3] = [179, 179, 179];
/// The share of a vertex's trilinear weight that coloured voxels must carry for it to
/// count as seen.
pub const MIN_SEEN_WEIGHT: f32 = 0.25;

/// How [`paint`] coloured a mesh's vertices.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PaintReport {
    /// Vertices coloured from the grid (seen).
    pub seen: usize,
    /// Vertices coloured from the nearest seen vertex of their part.
    pub carried: usize,
    /// Vertices of parts without a seen vertex ([`UNSEEN_GREY`]).
    pub grey: usize,
}

/// Colours every vertex of `mesh` from `colors` (see the module docs). `to_grid` maps a
/// vertex position to the grid's continuous coordinates, in which voxel `(i, j, k)`
/// is centred at `(i + ½, j + ½, k + ½)`. Returns, per vertex, whether it was seen,
/// with the counts.
pub fn paint(
    mesh: &mut Mesh,
    colors: &Grid<Option<[u8; 3]>>,
    to_grid: impl Fn([f32; 3]) -> [f32; 3],
) -> (Vec<bool>, PaintReport) {
    let n = mesh.positions.len();
    let mut out: Vec<Option<[f32; 3]>> = mesh
        .positions
        .iter()
        .map(|&p| sample(colors, to_grid(p)))
        .collect();
    let seen: Vec<bool> = out.iter().map(Option::is_some).collect();
    let mut report = PaintReport {
        seen: seen.iter().filter(|&&s| s).count(),
        ..Default::default()
    };
    // Multi-source Dijkstra over the edges from the seen vertices.
    let (start, adj) = adjacency(mesh);
    let mut dist = vec![f32::INFINITY; n];
    let mut heap = BinaryHeap::new();
    for (v, s) in seen.iter().enumerate() {
        if *s {
            dist[v] = 0.0;
            heap.push(Reverse((0u32, v as u32)));
        }
    }
    while let Some(Reverse((d, v))) = heap.pop() {
        let (v, d) = (v as usize, f32::from_bits(d));
        if d > dist[v] {
            continue;
        }
        let c = out[v];
        for &w in &adj[start[v]..start[v + 1]] {
            let w = w as usize;
            let nd = d + crate::vec3::norm(crate::vec3::sub(mesh.positions[w], mesh.positions[v]));
            if nd < dist[w] {
                dist[w] = nd;
                out[w] = c;
                // Non-negative f32s order like their bits.
                heap.push(Reverse((nd.to_bits(), w as u32)));
            }
        }
    }
    mesh.colors = out
        .iter()
        .zip(&seen)
        .map(|(c, &s)| match c {
            Some(c) => {
                if !s {
                    report.carried += 1;
                }
                c.map(|v| v.round().clamp(0.0, 255.0) as u8)
            }
            None => {
                report.grey += 1;
                UNSEEN_GREY
            }
        })
        .collect();
    (seen, report)
}

/// The colour at continuous grid coordinates `p`, trilinear over the coloured voxels
/// among the eight around it; `None` when they carry less than [`MIN_SEEN_WEIGHT`].
fn sample(colors: &Grid<Option<[u8; 3]>>, p: [f32; 3]) -> Option<[f32; 3]> {
    if !p.iter().all(|v| v.is_finite()) {
        return None;
    }
    let u = p.map(|v| v - 0.5);
    let base = u.map(|v| v.floor());
    let f = [u[0] - base[0], u[1] - base[1], u[2] - base[2]];
    let mut sum = [0f32; 3];
    let mut weight = 0f32;
    for corner in 0..8 {
        let d = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
        let w: f32 = (0..3)
            .map(|a| if d[a] == 1 { f[a] } else { 1.0 - f[a] })
            .product();
        if w <= 0.0 {
            continue;
        }
        let idx = [0, 1, 2].map(|a| base[a] as isize + d[a] as isize);
        if let Some(Some(c)) = colors.get_checked(idx[0], idx[1], idx[2]) {
            for a in 0..3 {
                sum[a] += w * f32::from(c[a]);
            }
            weight += w;
        }
    }
    (weight >= MIN_SEEN_WEIGHT).then(|| sum.map(|s| s / weight))
}

/// The vertex adjacency of the triangles, compressed (neighbours of `v` are
/// `adj[start[v]..start[v + 1]]`, with repeats).
fn adjacency(mesh: &Mesh) -> (Vec<usize>, Vec<u32>) {
    let n = mesh.positions.len();
    let mut count = vec![0usize; n + 1];
    for t in &mesh.triangles {
        for &v in t {
            count[v as usize] += 2;
        }
    }
    let mut start = vec![0usize; n + 1];
    for v in 0..n {
        start[v + 1] = start[v] + count[v];
    }
    let mut fill = start.clone();
    let mut adj = vec![0u32; start[n]];
    for t in &mesh.triangles {
        for k in 0..3 {
            let v = t[k] as usize;
            for o in [t[(k + 1) % 3], t[(k + 2) % 3]] {
                adj[fill[v]] = o;
                fill[v] += 1;
            }
        }
    }
    (start, adj)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two separate squares (two triangles each) at voxel centres, the second 10 up.
    fn two_squares() -> Mesh {
        let mut m = Mesh::new();
        for y in [0.5, 10.5] {
            let b = m.positions.len() as u32;
            for p in [[0.5, y, 0.5], [4.5, y, 0.5], [4.5, y, 4.5], [0.5, y, 4.5]] {
                m.push_vertex(p);
            }
            m.push_triangle(b, b + 1, b + 2);
            m.push_triangle(b, b + 2, b + 3);
        }
        m
    }

    #[test]
    fn seen_vertices_interpolate_others_carry_along_their_part_or_go_grey() {
        // Only the voxel at the lower square's first corner is coloured; the upper
        // square lies right above it (10 voxels up), unconnected.
        let mut g: Grid<Option<[u8; 3]>> = Grid::new([16, 16, 16], None);
        *g.get_mut(0, 0, 0) = Some([200, 100, 0]);
        let mut m = two_squares();
        let (seen, r) = paint(&mut m, &g, |p| p);
        assert_eq!(
            r,
            PaintReport {
                seen: 1,
                carried: 3,
                grey: 4
            }
        );
        assert_eq!(
            seen,
            [true, false, false, false, false, false, false, false]
        );
        assert_eq!(m.colors[..4], [[200, 100, 0]; 4]);
        assert_eq!(m.colors[4..], [UNSEEN_GREY; 4]);
        m.validate().unwrap();
        // Two seen corners: each unseen vertex takes the nearer one along the edges.
        *g.get_mut(4, 0, 4) = Some([0, 0, 250]);
        let mut m = two_squares();
        let (_, r) = paint(&mut m, &g, |p| p);
        assert_eq!((r.seen, r.carried, r.grey), (2, 2, 4));
        assert_eq!(m.colors[2], [0, 0, 250]);
        // Vertices 1 and 3 are as far from both: Dijkstra settles ties in a fixed
        // order, and either colour is a seen one.
        for v in [1, 3] {
            assert!(m.colors[v] == [200, 100, 0] || m.colors[v] == [0, 0, 250]);
        }
    }

    #[test]
    fn trilinear_between_coloured_voxels() {
        let mut g: Grid<Option<[u8; 3]>> = Grid::new([4, 4, 4], None);
        *g.get_mut(1, 1, 1) = Some([0, 0, 0]);
        *g.get_mut(2, 1, 1) = Some([200, 40, 0]);
        // Halfway between the two centres (1.5 and 2.5 in x): the mean of the two,
        // the uncoloured neighbours' weight dropped.
        assert_eq!(sample(&g, [2.0, 1.5, 1.5]), Some([100.0, 20.0, 0.0]));
        // A quarter of the way: 3:1.
        let c = sample(&g, [1.75, 1.5, 1.5]).unwrap();
        assert!((c[0] - 50.0).abs() < 1e-4, "{c:?}");
        // Far from both: not seen.
        assert_eq!(sample(&g, [3.5, 3.5, 3.5]), None);
        assert_eq!(sample(&g, [f32::NAN, 1.0, 1.0]), None);
    }
}
