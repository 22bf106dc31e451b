//! The object's points among everything the frames saw: the connected cluster nearest
//! the centre of the views.
//!
//! Points are binned in cubic cells of three times the typical sample spacing (1–10
//! cm); occupied cells that touch (26-neighbourhood) are connected, which bridges the
//! gaps of the sampling lattice but not a few centimetres of empty space. Among
//! the clusters holding at least 0.5 % of the points (and 16), the one with a cell
//! nearest the centre of the views is the object; its bounds ignore 0.5 % of its points
//! at each end of every axis (flying pixels).

use std::collections::HashMap;

/// Fraction of a cluster's points ignored at each end of every axis for its bounds.
pub const TRIM: f64 = 0.005;

/// The bounds `(lo, hi)` of the cluster nearest `centre` (see the module docs).
/// `points` must not be empty.
pub fn object_bounds(points: &[[f32; 3]], centre: [f32; 3], spacing: f32) -> ([f32; 3], [f32; 3]) {
    let cell = (3.0 * spacing).clamp(0.01, 0.1);
    let key = |p: &[f32; 3]| -> [i32; 3] {
        [
            (p[0] / cell).floor() as i32,
            (p[1] / cell).floor() as i32,
            (p[2] / cell).floor() as i32,
        ]
    };
    let mut ids: HashMap<[i32; 3], usize> = HashMap::new();
    let mut keys: Vec<[i32; 3]> = Vec::new();
    let mut point_cell = Vec::with_capacity(points.len());
    for p in points {
        let k = key(p);
        let id = *ids.entry(k).or_insert_with(|| {
            keys.push(k);
            keys.len() - 1
        });
        point_cell.push(id);
    }
    let mut parent: Vec<usize> = (0..keys.len()).collect();
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for (id, k) in keys.iter().enumerate() {
        // Half of the 26-neighbourhood (the other half finds this cell).
        for dz in 0..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if (dz, dy) == (0, -1)
                        || (dz, dy, dx) == (0, 0, -1)
                        || (dz, dy, dx) == (0, 0, 0)
                    {
                        continue;
                    }
                    if let Some(&o) = ids.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                        let (a, b) = (find(&mut parent, id), find(&mut parent, o));
                        if a != b {
                            parent[a.max(b)] = a.min(b);
                        }
                    }
                }
            }
        }
    }
    let roots: Vec<usize> = (0..keys.len()).map(|i| find(&mut parent, i)).collect();
    let mut size: HashMap<usize, usize> = HashMap::new();
    for &c in &point_cell {
        *size.entry(roots[c]).or_default() += 1;
    }
    let mut nearest: HashMap<usize, f32> = HashMap::new();
    for (id, k) in keys.iter().enumerate() {
        let c = [
            (k[0] as f32 + 0.5) * cell - centre[0],
            (k[1] as f32 + 0.5) * cell - centre[1],
            (k[2] as f32 + 0.5) * cell - centre[2],
        ];
        let d = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        let e = nearest.entry(roots[id]).or_insert(f32::INFINITY);
        *e = e.min(d);
    }
    let min_size = ((points.len() as f64 * 0.005) as usize).max(16);
    let best = size
        .iter()
        .filter(|(_, s)| **s >= min_size)
        .min_by(|a, b| nearest[a.0].total_cmp(&nearest[b.0]).then(b.1.cmp(a.1)))
        .or_else(|| size.iter().max_by_key(|(_, s)| **s))
        .map(|(r, _)| *r)
        .expect("at least one point");
    let mut axes: [Vec<f32>; 3] = Default::default();
    for (p, &c) in points.iter().zip(&point_cell) {
        if roots[c] == best {
            for a in 0..3 {
                axes[a].push(p[a]);
            }
        }
    }
    let mut lo = [0.0f32; 3];
    let mut hi = [0.0f32; 3];
    for a in 0..3 {
        let v = &mut axes[a];
        let last = v.len() - 1;
        let k = ((v.len() as f64) * TRIM) as usize;
        lo[a] = *v.select_nth_unstable_by(k, f32::total_cmp).1;
        hi[a] = *v.select_nth_unstable_by(last - k, f32::total_cmp).1;
    }
    (lo, hi)
}
