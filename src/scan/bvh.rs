//! A bounding-volume hierarchy over triangles for first-hit ray casting.
//!
//! Built with binned surface-area heuristic splits; nodes are stored depth-first
//! (the left child directly follows its parent). Triangles are intersected with the
//! Möller–Trumbore test on **both sides** (no back-face culling), with a tiny
//! barycentric tolerance so rays through shared edges do not slip between triangles.
//! Traversal visits the nearer child first and shrinks the search range with every
//! hit. [`Bvh::cast_packet`] traverses 16 rays with a common origin together (a 4×4
//! pixel tile), testing boxes and triangles for all lanes in simple loops the compiler
//! vectorises; for depth images it is about twice as fast as parry3d's `TriMesh` (see
//! `benches/scan.rs`). The tests check the results against parry3d.

use crate::vec3::{V3, cross, dot, sub};

/// Most triangles in a leaf built by the SAH (more only when a split is impossible).
const MAX_LEAF: usize = 8;
/// Cost of one traversal step relative to one triangle test (SAH).
const TRAVERSAL_COST: f32 = 2.0;
/// SAH bins per split.
const BINS: usize = 16;
/// Deepest level built (the traversal stack holds one entry per level).
const MAX_DEPTH: usize = 60;
/// Barycentric tolerance of the triangle test.
const EDGE_EPS: f32 = 1e-6;

#[derive(Clone, Copy, Debug)]
struct Node {
    min: V3,
    max: V3,
    /// Leaf: index of the first triangle; interior: index of the right child.
    index: u32,
    /// Leaf: number of triangles; interior: 0.
    count: u32,
}

#[derive(Clone, Copy, Debug)]
struct Tri {
    v0: V3,
    e1: V3,
    e2: V3,
}

/// First-hit ray casting over a triangle soup.
#[derive(Debug, Clone)]
pub(crate) struct Bvh {
    nodes: Vec<Node>,
    tris: Vec<Tri>,
}

#[derive(Clone, Copy)]
struct Aabb {
    min: V3,
    max: V3,
}

impl Aabb {
    const EMPTY: Aabb = Aabb {
        min: [f32::INFINITY; 3],
        max: [f32::NEG_INFINITY; 3],
    };

    #[inline]
    fn grow(&mut self, p: V3) {
        for a in 0..3 {
            self.min[a] = self.min[a].min(p[a]);
            self.max[a] = self.max[a].max(p[a]);
        }
    }

    #[inline]
    fn merge(&mut self, o: &Aabb) {
        for a in 0..3 {
            self.min[a] = self.min[a].min(o.min[a]);
            self.max[a] = self.max[a].max(o.max[a]);
        }
    }

    #[inline]
    fn half_area(&self) -> f32 {
        let d = sub(self.max, self.min);
        if d[0] < 0.0 {
            return 0.0;
        }
        d[0] * d[1] + d[1] * d[2] + d[2] * d[0]
    }
}

impl Bvh {
    /// Builds the hierarchy over `triangles` (corner indices into `positions`, all in
    /// range). Returns `None` when there are no triangles.
    pub(crate) fn build(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Option<Bvh> {
        if triangles.is_empty() {
            return None;
        }
        let corners = |t: &[u32; 3]| {
            [
                positions[t[0] as usize],
                positions[t[1] as usize],
                positions[t[2] as usize],
            ]
        };
        let mut boxes = Vec::with_capacity(triangles.len());
        let mut centroids = Vec::with_capacity(triangles.len());
        for t in triangles {
            let c = corners(t);
            let mut b = Aabb::EMPTY;
            c.iter().for_each(|&p| b.grow(p));
            boxes.push(b);
            centroids.push([
                (b.min[0] + b.max[0]) * 0.5,
                (b.min[1] + b.max[1]) * 0.5,
                (b.min[2] + b.max[2]) * 0.5,
            ]);
        }
        let mut order: Vec<u32> = (0..triangles.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * triangles.len() / MAX_LEAF + 1);
        let mut b = Builder {
            boxes: &boxes,
            centroids: &centroids,
            order: &mut order,
            nodes: &mut nodes,
        };
        b.build(0, triangles.len(), 0);
        let tris = order
            .iter()
            .map(|&i| {
                let [a, b, c] = corners(&triangles[i as usize]);
                Tri {
                    v0: a,
                    e1: sub(b, a),
                    e2: sub(c, a),
                }
            })
            .collect();
        Some(Bvh { nodes, tris })
    }

    /// The smallest `t` in `[0, t_max]` where `origin + t·dir` hits a triangle.
    #[inline]
    pub(crate) fn cast(&self, origin: V3, dir: V3, t_max: f32) -> Option<f32> {
        // Zero direction components become tiny ones for the box tests, so that the
        // slabs never see 0·∞ (boxes are padded, see `Builder::build`).
        let safe = |x: f32| if x == 0.0 { 1e-20f32.copysign(x) } else { x };
        let inv = [1.0 / safe(dir[0]), 1.0 / safe(dir[1]), 1.0 / safe(dir[2])];
        let mut best = t_max;
        let mut found = false;
        let mut stack = [0u32; MAX_DEPTH + 4];
        let mut sp = 0usize;
        let root = &self.nodes[0];
        slab(root, origin, inv, best)?;
        let mut node = 0usize;
        loop {
            let n = &self.nodes[node];
            if n.count > 0 {
                let first = n.index as usize;
                for tri in &self.tris[first..first + n.count as usize] {
                    if let Some(t) = intersect(tri, origin, dir, best) {
                        best = t;
                        found = true;
                    }
                }
            } else {
                let left = node + 1;
                let right = n.index as usize;
                let tl = slab(&self.nodes[left], origin, inv, best);
                let tr = slab(&self.nodes[right], origin, inv, best);
                match (tl, tr) {
                    (Some(a), Some(b)) => {
                        let (near, far) = if a <= b { (left, right) } else { (right, left) };
                        stack[sp] = far as u32;
                        sp += 1;
                        node = near;
                        continue;
                    }
                    (Some(_), None) => {
                        node = left;
                        continue;
                    }
                    (None, Some(_)) => {
                        node = right;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            // Pop the next node that can still hold a nearer hit.
            loop {
                if sp == 0 {
                    return found.then_some(best);
                }
                sp -= 1;
                let cand = stack[sp] as usize;
                if slab(&self.nodes[cand], origin, inv, best).is_some() {
                    node = cand;
                    break;
                }
            }
        }
    }
}

/// Rays per packet in [`Bvh::cast_packet`].
pub(crate) const PACKET: usize = 16;

/// A packet of rays with a common origin, in structure-of-arrays layout.
#[derive(Clone, Copy)]
pub(crate) struct Packet {
    pub(crate) dx: [f32; PACKET],
    pub(crate) dy: [f32; PACKET],
    pub(crate) dz: [f32; PACKET],
}

impl Bvh {
    /// First hits of [`PACKET`] rays `origin + t·dir_l` with `t ∈ [0, t_max)`: `out[l]`
    /// is the hit's `t` or `f32::INFINITY`. The same answers as [`Bvh::cast`] per ray;
    /// faster for coherent rays (neighbouring pixels), which visit nearly the same nodes.
    pub(crate) fn cast_packet(&self, origin: V3, p: &Packet, t_max: f32, out: &mut [f32; PACKET]) {
        let safe = |x: f32| if x == 0.0 { 1e-20f32.copysign(x) } else { x };
        let mut inv = [[0.0f32; PACKET]; 3];
        for l in 0..PACKET {
            inv[0][l] = 1.0 / safe(p.dx[l]);
            inv[1][l] = 1.0 / safe(p.dy[l]);
            inv[2][l] = 1.0 / safe(p.dz[l]);
        }
        let mut best = [t_max; PACKET];
        let mut stack = [0u32; MAX_DEPTH + 4];
        let mut sp = 0usize;
        let mut node = 0usize;
        if packet_slab(&self.nodes[0], origin, &inv, &best).is_none() {
            *out = [f32::INFINITY; PACKET];
            return;
        }
        loop {
            let n = &self.nodes[node];
            if n.count > 0 {
                let first = n.index as usize;
                for tri in &self.tris[first..first + n.count as usize] {
                    intersect_packet(tri, origin, p, &mut best);
                }
            } else {
                let left = node + 1;
                let right = n.index as usize;
                let tl = packet_slab(&self.nodes[left], origin, &inv, &best);
                let tr = packet_slab(&self.nodes[right], origin, &inv, &best);
                match (tl, tr) {
                    (Some(a), Some(b)) => {
                        let (near, far) = if a <= b { (left, right) } else { (right, left) };
                        stack[sp] = far as u32;
                        sp += 1;
                        node = near;
                        continue;
                    }
                    (Some(_), None) => {
                        node = left;
                        continue;
                    }
                    (None, Some(_)) => {
                        node = right;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            loop {
                if sp == 0 {
                    for l in 0..PACKET {
                        out[l] = if best[l] < t_max {
                            best[l]
                        } else {
                            f32::INFINITY
                        };
                    }
                    return;
                }
                sp -= 1;
                let cand = stack[sp] as usize;
                if packet_slab(&self.nodes[cand], origin, &inv, &best).is_some() {
                    node = cand;
                    break;
                }
            }
        }
    }
}

/// Smallest entry distance over the rays of a packet that enter a node's box before
/// their current best hit; `None` when none does.
#[inline(always)]
fn packet_slab(n: &Node, o: V3, inv: &[[f32; PACKET]; 3], best: &[f32; PACKET]) -> Option<f32> {
    let lo = sub(n.min, o);
    let hi = sub(n.max, o);
    let mut entry = f32::INFINITY;
    for l in 0..PACKET {
        let (ax, bx) = (lo[0] * inv[0][l], hi[0] * inv[0][l]);
        let (ay, by) = (lo[1] * inv[1][l], hi[1] * inv[1][l]);
        let (az, bz) = (lo[2] * inv[2][l], hi[2] * inv[2][l]);
        let t0 = ax.min(bx).max(ay.min(by)).max(az.min(bz)).max(0.0);
        let t1 = ax.max(bx).min(ay.max(by)).min(az.max(bz)).min(best[l]);
        let e = if t0 <= t1 { t0 } else { f32::INFINITY };
        entry = entry.min(e);
    }
    (entry < f32::INFINITY).then_some(entry)
}

/// Möller–Trumbore for every ray of a packet, updating the best hits.
#[inline(always)]
fn intersect_packet(tri: &Tri, o: V3, p: &Packet, best: &mut [f32; PACKET]) {
    let s = sub(o, tri.v0);
    let q = cross(s, tri.e1);
    let t_num = dot(tri.e2, q);
    for l in 0..PACKET {
        let d = [p.dx[l], p.dy[l], p.dz[l]];
        let pv = cross(d, tri.e2);
        let det = dot(tri.e1, pv);
        let inv_det = 1.0 / det;
        let u = dot(s, pv) * inv_det;
        let v = dot(d, q) * inv_det;
        let t = t_num * inv_det;
        let ok = det != 0.0
            && det.is_finite()
            && (-EDGE_EPS..=1.0 + EDGE_EPS).contains(&u)
            && v >= -EDGE_EPS
            && u + v <= 1.0 + EDGE_EPS
            && t >= 0.0
            && t < best[l];
        if ok {
            best[l] = t;
        }
    }
}

/// Entry distance of the ray into a node's box, if it enters before `t_max`.
#[inline(always)]
fn slab(n: &Node, o: V3, inv: V3, t_max: f32) -> Option<f32> {
    let mut t0 = 0.0f32;
    let mut t1 = t_max;
    for a in 0..3 {
        let ta = (n.min[a] - o[a]) * inv[a];
        let tb = (n.max[a] - o[a]) * inv[a];
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    (t0 <= t1).then_some(t0)
}

/// Möller–Trumbore, both sides; a hit in `[0, t_max)`.
#[inline(always)]
fn intersect(tri: &Tri, o: V3, d: V3, t_max: f32) -> Option<f32> {
    let p = cross(d, tri.e2);
    let det = dot(tri.e1, p);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv_det = 1.0 / det;
    let s = sub(o, tri.v0);
    let u = dot(s, p) * inv_det;
    if !(-EDGE_EPS..=1.0 + EDGE_EPS).contains(&u) {
        return None;
    }
    let q = cross(s, tri.e1);
    let v = dot(d, q) * inv_det;
    if v < -EDGE_EPS || u + v > 1.0 + EDGE_EPS {
        return None;
    }
    let t = dot(tri.e2, q) * inv_det;
    (t >= 0.0 && t < t_max).then_some(t)
}

struct Builder<'a> {
    boxes: &'a [Aabb],
    centroids: &'a [V3],
    order: &'a mut [u32],
    nodes: &'a mut Vec<Node>,
}

impl Builder<'_> {
    /// Builds the subtree over `order[start..end]`, returns its node index.
    fn build(&mut self, start: usize, end: usize, depth: usize) -> usize {
        let idx = self.nodes.len();
        let mut bounds = Aabb::EMPTY;
        let mut cb = Aabb::EMPTY;
        for &i in &self.order[start..end] {
            bounds.merge(&self.boxes[i as usize]);
            cb.grow(self.centroids[i as usize]);
        }
        // Pad the box a little, so a ray starting exactly on a face plane and parallel
        // to it still enters.
        let (mut lo, mut hi) = (bounds.min, bounds.max);
        for a in 0..3 {
            let pad = 1e-6 * ((hi[a] - lo[a]) + lo[a].abs().max(hi[a].abs())) + 1e-30;
            lo[a] -= pad;
            hi[a] += pad;
        }
        self.nodes.push(Node {
            min: lo,
            max: hi,
            index: start as u32,
            count: (end - start) as u32,
        });
        let n = end - start;
        if n <= 1 || depth >= MAX_DEPTH {
            return idx;
        }
        let ext = sub(cb.max, cb.min);
        let axis = if ext[0] >= ext[1] && ext[0] >= ext[2] {
            0
        } else if ext[1] >= ext[2] {
            1
        } else {
            2
        };
        let mid = if ext[axis] > 0.0 {
            // Binned SAH.
            let scale = BINS as f32 / ext[axis];
            let bin_of = |c: &V3| (((c[axis] - cb.min[axis]) * scale) as usize).min(BINS - 1);
            let mut bins = [(Aabb::EMPTY, 0usize); BINS];
            for &i in &self.order[start..end] {
                let b = &mut bins[bin_of(&self.centroids[i as usize])];
                b.0.merge(&self.boxes[i as usize]);
                b.1 += 1;
            }
            let mut right_cost = [0.0f32; BINS];
            let mut acc = Aabb::EMPTY;
            let mut cnt = 0;
            for k in (1..BINS).rev() {
                acc.merge(&bins[k].0);
                cnt += bins[k].1;
                right_cost[k] = acc.half_area() * cnt as f32;
            }
            let mut best = (f32::INFINITY, 0usize);
            let mut acc = Aabb::EMPTY;
            let mut cnt = 0;
            for k in 0..BINS - 1 {
                acc.merge(&bins[k].0);
                cnt += bins[k].1;
                let cost = acc.half_area() * cnt as f32 + right_cost[k + 1];
                if cnt > 0 && cnt < n && cost < best.0 {
                    best = (cost, k);
                }
            }
            // SAH in units of one triangle test: a split costs one traversal step plus
            // the children's area-weighted triangle counts.
            let split_cost = TRAVERSAL_COST + best.0 / bounds.half_area().max(f32::MIN_POSITIVE);
            if n <= MAX_LEAF && !(split_cost < n as f32) {
                return idx;
            }
            if best.0.is_finite() {
                let split = best.1;
                let centroids = self.centroids;
                partition(&mut self.order[start..end], |&i| {
                    bin_of(&centroids[i as usize]) <= split
                }) + start
            } else {
                start + n / 2
            }
        } else if n <= MAX_LEAF {
            return idx;
        } else {
            // All centroids coincide: split the list in half.
            start + n / 2
        };
        self.build(start, mid, depth + 1);
        let right = self.build(mid, end, depth + 1);
        self.nodes[idx].index = right as u32;
        self.nodes[idx].count = 0;
        idx
    }
}

/// Moves the elements satisfying `pred` to the front; returns how many there are.
fn partition(v: &mut [u32], pred: impl Fn(&u32) -> bool) -> usize {
    let mut k = 0;
    for i in 0..v.len() {
        if pred(&v[i]) {
            v.swap(i, k);
            k += 1;
        }
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use parry3d::math::Vector;
    use parry3d::query::{Ray, RayCast};
    use parry3d::shape::TriMesh;

    /// A random triangle soup plus a closed sphere-ish mesh.
    fn scene(rng: &mut Rng) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let mut pos = Vec::new();
        let mut tris = Vec::new();
        for _ in 0..400 {
            let c = [
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            ];
            let b = pos.len() as u32;
            for _ in 0..3 {
                pos.push([
                    c[0] + rng.range(-0.2, 0.2),
                    c[1] + rng.range(-0.2, 0.2),
                    c[2] + rng.range(-0.2, 0.2),
                ]);
            }
            tris.push([b, b + 1, b + 2]);
        }
        // A UV sphere of radius 0.5 (shared vertices: edge-crossing rays).
        let (rings, segs) = (20u32, 30u32);
        let b = pos.len() as u32;
        for r in 0..=rings {
            let th = std::f32::consts::PI * r as f32 / rings as f32;
            for s in 0..segs {
                let ph = 2.0 * std::f32::consts::PI * s as f32 / segs as f32;
                pos.push([
                    0.5 * th.sin() * ph.cos() + 2.0,
                    0.5 * th.cos(),
                    0.5 * th.sin() * ph.sin(),
                ]);
            }
        }
        for r in 0..rings {
            for s in 0..segs {
                let a = b + r * segs + s;
                let bb = b + r * segs + (s + 1) % segs;
                tris.push([a, a + segs, bb]);
                tris.push([bb, a + segs, bb + segs]);
            }
        }
        (pos, tris)
    }

    #[test]
    fn agrees_with_parry_on_random_rays() {
        let mut rng = Rng::new(17);
        let (pos, tris) = scene(&mut rng);
        let bvh = Bvh::build(&pos, &tris).unwrap();
        let parry = TriMesh::new(
            pos.iter().map(|p| Vector::new(p[0], p[1], p[2])).collect(),
            tris.clone(),
        )
        .unwrap();
        let (mut hits, mut disagreements) = (0, 0);
        for _ in 0..20_000 {
            let o = [
                rng.range(-3.0, 4.0),
                rng.range(-3.0, 3.0),
                rng.range(-3.0, 3.0),
            ];
            let target = [
                rng.range(-1.0, 2.5),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            ];
            let d = sub(target, o);
            let ours = bvh.cast(o, d, 10.0);
            let theirs = parry.cast_local_ray(
                &Ray::new(Vector::new(o[0], o[1], o[2]), Vector::new(d[0], d[1], d[2])),
                10.0,
                false,
            );
            match (ours, theirs) {
                (Some(a), Some(b)) => {
                    hits += 1;
                    if (a - b).abs() > 1e-4 {
                        disagreements += 1;
                    }
                }
                (None, None) => {}
                _ => disagreements += 1,
            }
        }
        // Rays grazing an edge may differ in rare cases; nothing else.
        assert!(hits > 5000, "{hits}");
        assert!(disagreements <= 3, "{disagreements} of {hits}");
    }

    #[test]
    fn packets_match_single_rays() {
        let mut rng = Rng::new(5);
        let (pos, tris) = scene(&mut rng);
        let bvh = Bvh::build(&pos, &tris).unwrap();
        let mut hits = 0;
        for _ in 0..500 {
            let o = [
                rng.range(-3.0, 4.0),
                rng.range(-3.0, 3.0),
                rng.range(-3.0, 3.0),
            ];
            // A coherent bundle around a random direction, plus one axis-aligned ray.
            let base = sub(
                [
                    rng.range(-1.0, 2.5),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                ],
                o,
            );
            let mut p = Packet {
                dx: [0.0; PACKET],
                dy: [0.0; PACKET],
                dz: [0.0; PACKET],
            };
            for l in 0..PACKET {
                p.dx[l] = base[0] + rng.range(-0.05, 0.05);
                p.dy[l] = base[1] + rng.range(-0.05, 0.05);
                p.dz[l] = base[2] + rng.range(-0.05, 0.05);
            }
            p.dx[3] = 0.0;
            p.dy[3] = 0.0;
            let mut out = [0.0; PACKET];
            bvh.cast_packet(o, &p, 10.0, &mut out);
            for l in 0..PACKET {
                let single = bvh.cast(o, [p.dx[l], p.dy[l], p.dz[l]], 10.0);
                assert_eq!(single.unwrap_or(f32::INFINITY), out[l], "lane {l}");
                hits += single.is_some() as usize;
            }
        }
        assert!(hits > 1000, "{hits}");
    }

    #[test]
    fn both_sides_range_and_edges() {
        let pos = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ];
        let tris = vec![[0, 1, 2], [1, 3, 2]];
        let bvh = Bvh::build(&pos, &tris).unwrap();
        // From both sides.
        assert_eq!(
            bvh.cast([0.25, 0.25, 1.0], [0.0, 0.0, -1.0], 10.0),
            Some(1.0)
        );
        assert_eq!(
            bvh.cast([0.25, 0.25, -2.0], [0.0, 0.0, 1.0], 10.0),
            Some(2.0)
        );
        // t is in units of |dir|; the range is respected.
        assert_eq!(
            bvh.cast([0.25, 0.25, -2.0], [0.0, 0.0, 4.0], 10.0),
            Some(0.5)
        );
        assert_eq!(bvh.cast([0.25, 0.25, -2.0], [0.0, 0.0, 1.0], 1.5), None);
        // Pointing away.
        assert_eq!(bvh.cast([0.25, 0.25, 1.0], [0.0, 0.0, 1.0], 10.0), None);
        // Exactly through the shared diagonal edge and a shared vertex.
        assert_eq!(bvh.cast([0.5, 0.5, 1.0], [0.0, 0.0, -1.0], 10.0), Some(1.0));
        assert_eq!(bvh.cast([1.0, 0.0, 1.0], [0.0, 0.0, -1.0], 10.0), Some(1.0));
        // Outside.
        assert_eq!(bvh.cast([1.5, 0.5, 1.0], [0.0, 0.0, -1.0], 10.0), None);
        // Parallel to the plane, in the plane.
        assert_eq!(bvh.cast([-1.0, 0.5, 0.0], [1.0, 0.0, 0.0], 10.0), None);
        assert!(Bvh::build(&pos, &[]).is_none());
    }

    #[test]
    fn many_identical_triangles_still_build() {
        // Degenerate input: every centroid equal, plus zero-area triangles.
        let pos = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [2.0, 2.0, 2.0],
        ];
        let mut tris = vec![[0u32, 1, 2]; 1000];
        tris.extend(std::iter::repeat_n([3u32, 3, 3], 50));
        let bvh = Bvh::build(&pos, &tris).unwrap();
        assert_eq!(bvh.cast([0.2, 0.2, 1.0], [0.0, 0.0, -1.0], 10.0), Some(1.0));
        assert_eq!(bvh.cast([2.0, 2.0, 3.0], [0.0, 0.0, -1.0], 10.0), None);
    }
}
