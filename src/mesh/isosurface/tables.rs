//! The marching-cubes case table, computed at compile time ([`build_case_table`]; the
//! rule is in the module docs of [`crate::mesh::isosurface`]), and the cell's edge
//! numbering ([`EDGE_CORNERS`]). Imports: nothing of the crate.

/// The two corners of each cell edge (corner `c` is at offset `(c&1, c>>1&1, c>>2&1)`).
pub const EDGE_CORNERS: [[u8; 2]; 12] = [
    [0, 1],
    [2, 3],
    [4, 5],
    [6, 7],
    [0, 2],
    [1, 3],
    [4, 6],
    [5, 7],
    [0, 4],
    [1, 5],
    [2, 6],
    [3, 7],
];

/// Most triangles any case produces.
pub const MAX_CASE_TRIANGLES: usize = 5;

/// The triangles of one cube configuration, as cell-edge triples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CaseTriangles {
    /// Number of triangles used in `edges`.
    pub count: u8,
    /// Edge triples, wound counter-clockwise seen from outside (from higher values).
    pub edges: [[u8; 3]; MAX_CASE_TRIANGLES],
}

/// The marching-cubes case table: index = bit `c` set when corner `c` is inside.
pub const CASE_TABLE: [CaseTriangles; 256] = build_case_table();

/// The edge index of the edge joining corners `a` and `b` (which differ in one bit).
pub(super) const fn edge_of(a: usize, b: usize) -> usize {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    let d = lo ^ hi;
    if d == 1 {
        lo >> 1
    } else if d == 2 {
        4 + ((lo & 1) | ((lo >> 2) << 1))
    } else {
        8 + (lo & 3)
    }
}

const fn corner_inside(case: usize, corner: usize) -> bool {
    (case >> corner) & 1 == 1
}

/// Whether edges `e1` and `e2` lie on a common face of the cell.
pub(super) const fn share_face(e1: usize, e2: usize) -> bool {
    let c = [
        EDGE_CORNERS[e1][0],
        EDGE_CORNERS[e1][1],
        EDGE_CORNERS[e2][0],
        EDGE_CORNERS[e2][1],
    ];
    let mut axis = 0;
    while axis < 3 {
        let b = (c[0] >> axis) & 1;
        if (c[1] >> axis) & 1 == b && (c[2] >> axis) & 1 == b && (c[3] >> axis) & 1 == b {
            return true;
        }
        axis += 1;
    }
    false
}

/// Whether fanning polygon `poly[..n]` from vertex `root` keeps every diagonal off the
/// cell's faces.
const fn fan_root_ok(poly: &[usize; 12], n: usize, root: usize) -> bool {
    let mut k = 2;
    while k + 1 < n {
        if share_face(poly[root], poly[(root + k) % n]) {
            return false;
        }
        k += 1;
    }
    true
}

/// Builds the case table (see the module docs): per face, directed contour segments
/// around each run of inside corners; chain them into polygons; fan each polygon.
pub const fn build_case_table() -> [CaseTriangles; 256] {
    let empty = CaseTriangles {
        count: 0,
        edges: [[0; 3]; MAX_CASE_TRIANGLES],
    };
    let mut table = [empty; 256];
    let mut case = 0;
    while case < 256 {
        // next[e] = the edge the contour goes to after edge e (12 = none).
        let mut next = [12usize; 12];
        let mut axis = 0;
        while axis < 3 {
            let u = (axis + 1) % 3;
            let v = (axis + 2) % 3;
            let mut side = 0;
            while side < 2 {
                // Face corners counter-clockwise seen from outside (normal ±e_axis).
                let uv: [[usize; 2]; 4] = if side == 1 {
                    [[0, 0], [1, 0], [1, 1], [0, 1]]
                } else {
                    [[0, 0], [0, 1], [1, 1], [1, 0]]
                };
                let mut ring = [0usize; 4];
                let mut i = 0;
                while i < 4 {
                    ring[i] = (side << axis) | (uv[i][0] << u) | (uv[i][1] << v);
                    i += 1;
                }
                // For each entering edge (outside → inside), find the exiting edge of
                // the same run of inside corners.
                let mut i = 0;
                while i < 4 {
                    let a = ring[i];
                    let b = ring[(i + 1) % 4];
                    if !corner_inside(case, a) && corner_inside(case, b) {
                        let mut j = (i + 1) % 4;
                        while corner_inside(case, ring[(j + 1) % 4]) {
                            j = (j + 1) % 4;
                        }
                        let entering = edge_of(a, b);
                        let exiting = edge_of(ring[j], ring[(j + 1) % 4]);
                        next[entering] = exiting;
                    }
                    i += 1;
                }
                side += 1;
            }
            axis += 1;
        }
        // Chain the segments into polygons and fan them.
        let mut done = [false; 12];
        let mut count = 0usize;
        let mut start = 0;
        while start < 12 {
            if next[start] < 12 && !done[start] {
                let mut poly = [0usize; 12];
                let mut n = 0;
                let mut e = start;
                while !done[e] {
                    done[e] = true;
                    poly[n] = e;
                    n += 1;
                    e = next[e];
                    assert!(e < 12, "open contour");
                }
                assert!(e == start && n >= 3, "contour is not a closed polygon");
                // Fan from a root whose diagonals never join two edges of one cube face:
                // such a diagonal would lie in the face, and the neighbour cube could
                // use the same chord (a non-manifold edge).
                let mut root = 0;
                while root < n && !fan_root_ok(&poly, n, root) {
                    root += 1;
                }
                assert!(root < n, "no fan root keeps diagonals off the faces");
                let mut k = 1;
                while k + 1 < n {
                    assert!(
                        count < MAX_CASE_TRIANGLES,
                        "case needs more triangles than MAX_CASE_TRIANGLES"
                    );
                    table[case].edges[count] = [
                        poly[root] as u8,
                        poly[(root + k) % n] as u8,
                        poly[(root + k + 1) % n] as u8,
                    ];
                    count += 1;
                    k += 1;
                }
            }
            start += 1;
        }
        table[case].count = count as u8;
        case += 1;
    }
    table
}
