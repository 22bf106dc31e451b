//! Timing of the exact truncated distance field (`cargo bench --bench distance`).
//!
//! Builds a ~20k-triangle object-frame mesh (a subdivided icosphere resting on a
//! table made of boxes), then times `exact_df` at 32³, 64³ and 128³ and
//! `exact_df_levels` for all three: warm-up runs, then timed runs, reporting the median,
//! minimum and maximum in milliseconds.

use std::collections::HashMap;
use std::hint::black_box;
use std::time::Instant;

use shapecomplete::geometry::{exact_df, exact_df_levels};
use shapecomplete::mesh::Mesh;
use shapecomplete::shapes::primitives::cuboid;

const WARMUP: usize = 3;
const RUNS: usize = 15;

/// An icosphere with `levels` midpoint subdivisions (20·4^levels triangles).
fn icosphere(centre: [f32; 3], radius: f32, levels: usize) -> Mesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut pos: Vec<[f32; 3]> = vec![
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let normalize = |p: [f32; 3]| {
        let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        [p[0] / l, p[1] / l, p[2] / l]
    };
    for p in &mut pos {
        *p = normalize(*p);
    }
    for _ in 0..levels {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut next = Vec::with_capacity(tris.len() * 4);
        for &[a, b, c] in &tris {
            let mut m = |u: u32, v: u32| {
                *mid.entry((u.min(v), u.max(v))).or_insert_with(|| {
                    let (p, q) = (pos[u as usize], pos[v as usize]);
                    pos.push(normalize([
                        (p[0] + q[0]) / 2.0,
                        (p[1] + q[1]) / 2.0,
                        (p[2] + q[2]) / 2.0,
                    ]));
                    (pos.len() - 1) as u32
                })
            };
            let (ab, bc, ca) = (m(a, b), m(b, c), m(c, a));
            next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        tris = next;
    }
    Mesh {
        positions: pos
            .iter()
            .map(|p| {
                [
                    centre[0] + radius * p[0],
                    centre[1] + radius * p[1],
                    centre[2] + radius * p[2],
                ]
            })
            .collect(),
        triangles: tris,
        normals: Vec::new(),
        colors: Vec::new(),
    }
}

/// A ball on a table, spanning the object frame's 26-voxel extent ([3, 29]).
fn scene() -> Mesh {
    let mut mesh = icosphere([16.0, 17.5, 16.0], 6.5, 5);
    mesh.append(&cuboid([3.0, 9.5, 6.0], [29.0, 11.0, 26.0]));
    for (x, z) in [(4.0, 7.0), (26.8, 7.0), (4.0, 23.8), (26.8, 23.8)] {
        mesh.append(&cuboid([x, 3.0, z], [x + 1.2, 9.5, z + 1.2]));
    }
    mesh
}

/// Process CPU time (user + system, all threads) in milliseconds, where Linux's
/// `/proc/self/stat` is available (its times are in 1/100 s).
fn cpu_ms() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14, 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks * 10.0)
}

struct Timing {
    /// Sorted wall times of the timed runs.
    wall_ms: Vec<f64>,
    /// Mean CPU time per timed run, all threads together.
    cpu_ms: Option<f64>,
}

fn time_ms(mut f: impl FnMut()) -> Timing {
    for _ in 0..WARMUP {
        f();
    }
    let cpu0 = cpu_ms();
    let mut wall_ms: Vec<f64> = (0..RUNS)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    let cpu = cpu0.zip(cpu_ms()).map(|(a, b)| (b - a) / RUNS as f64);
    wall_ms.sort_by(f64::total_cmp);
    Timing {
        wall_ms,
        cpu_ms: cpu,
    }
}

fn report(label: &str, t: &Timing) {
    let ms = &t.wall_ms;
    let cpu = t
        .cpu_ms
        .map(|c| format!("   cpu {c:>7.1} ms/run"))
        .unwrap_or_default();
    println!(
        "{label:<28} median {:>8.2} ms   min {:>8.2} ms   max {:>8.2} ms   ({} runs){cpu}",
        ms[ms.len() / 2],
        ms[0],
        ms[ms.len() - 1],
        ms.len()
    );
}

fn main() {
    let mesh = scene();
    mesh.validate().expect("bench mesh is valid");
    println!(
        "mesh: {} triangles, {} vertices; rayon threads: {}",
        mesh.triangle_count(),
        mesh.vertex_count(),
        rayon::current_num_threads()
    );
    for dim in [32usize, 64, 128] {
        let grid = exact_df(&mesh, dim).expect("valid mesh");
        let near = grid.data().iter().filter(|&&v| v < 3.0).count();
        let ms = time_ms(|| {
            black_box(exact_df(black_box(&mesh), dim).expect("valid mesh"));
        });
        report(&format!("exact_df {dim}³ ({near} near)"), &ms);
    }
    let ms = time_ms(|| {
        black_box(exact_df_levels(black_box(&mesh), &[32, 64, 128]).expect("valid mesh"));
    });
    report("exact_df_levels 32/64/128", &ms);
}
