//! Benchmarks of the scanner: `cargo bench --bench scan`.
//!
//! Each case runs a few warm-up iterations, then at least 10 timed runs, and prints
//! the median (plus min and max).

use std::hint::black_box;
use std::time::{Duration, Instant};

use shapecomplete::mesh::Mesh;
use shapecomplete::scan::trajectory::observed_fraction_with;
use shapecomplete::scan::{
    Camera, DepthRenderer, Intrinsics, Pose, ScanOptions, TsdfVolume, VisibilityOptions,
    virtual_scan,
};

/// A bumpy sphere in the object frame (centre 16, radius ≈ 11) with
/// `2 · rings · segments` triangles.
fn bumpy_sphere(rings: usize, segments: usize) -> Mesh {
    let mut m = Mesh::new();
    for r in 0..=rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..segments {
            let phi = 2.0 * std::f32::consts::PI * s as f32 / segments as f32;
            let radius = 11.0 + 1.0 * (5.0 * theta).sin() * (4.0 * phi).cos();
            m.push_vertex([
                16.0 + radius * theta.sin() * phi.cos(),
                16.0 + radius * theta.cos(),
                16.0 + radius * theta.sin() * phi.sin(),
            ]);
        }
    }
    for r in 0..rings {
        for s in 0..segments {
            let a = (r * segments + s) as u32;
            let b = (r * segments + (s + 1) % segments) as u32;
            let c = a + segments as u32;
            let d = b + segments as u32;
            m.push_triangle(a, c, b);
            m.push_triangle(b, c, d);
        }
    }
    m
}

fn bench<T>(name: &str, warmup: usize, runs: usize, mut f: impl FnMut() -> T) -> Duration {
    for _ in 0..warmup {
        black_box(f());
    }
    let mut times: Vec<Duration> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            black_box(f());
            t.elapsed()
        })
        .collect();
    times.sort();
    let median = times[times.len() / 2];
    println!(
        "{name:<44} median {:>9.3} ms   (min {:.3}, max {:.3}, {runs} runs)",
        median.as_secs_f64() * 1e3,
        times[0].as_secs_f64() * 1e3,
        times[times.len() - 1].as_secs_f64() * 1e3
    );
    median
}

fn main() {
    println!("rayon threads: {}", rayon::current_num_threads());
    let object = bumpy_sphere(100, 100);
    let opts = ScanOptions::default();
    let mut world = object.clone();
    world.transform(|p| opts.object_to_world(p));
    println!("mesh: {} triangles", world.triangle_count());

    let intr = Intrinsics::kinect();
    // About where the scanner's trajectory puts the camera for this object (≈ 1 m).
    let pose = Pose::look_at([0.53, 0.47, 0.7], [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
    let t = Instant::now();
    let renderer = DepthRenderer::new(&world).unwrap();
    println!(
        "build ray-casting BVH (own, SAH): {:.3} ms",
        t.elapsed().as_secs_f64() * 1e3
    );

    bench("render 640x480 depth frame (20k triangles)", 2, 10, || {
        renderer.render(&intr, &pose, 1000.0, 10.0).unwrap()
    });
    // The same rays through parry3d's TriMesh BVH, for comparison.
    let parry = parry3d::shape::TriMesh::new(
        world
            .positions
            .iter()
            .map(|p| parry3d::math::Vector::new(p[0], p[1], p[2]))
            .collect(),
        world.triangles.clone(),
    )
    .unwrap();
    bench(
        "render 640x480 with parry3d TriMesh (reference)",
        1,
        10,
        || {
            use parry3d::query::RayCast;
            use rayon::prelude::*;
            let o = pose.translation();
            let origin = parry3d::math::Vector::new(o[0], o[1], o[2]);
            let mut z = vec![f32::INFINITY; intr.pixel_count()];
            z.par_chunks_mut(intr.width)
                .enumerate()
                .for_each(|(v, row)| {
                    for (u, px) in row.iter_mut().enumerate() {
                        let d = pose.transform_vector([
                            (u as f32 - intr.cx) / intr.fx,
                            (v as f32 - intr.cy) / intr.fy,
                            1.0,
                        ]);
                        let ray = parry3d::query::Ray::new(
                            origin,
                            parry3d::math::Vector::new(d[0], d[1], d[2]),
                        );
                        if let Some(t) = parry.cast_local_ray(&ray, 10.0, false) {
                            *px = t;
                        }
                    }
                });
            z
        },
    );
    let frame = renderer.render(&intr, &pose, 1000.0, 10.0).unwrap();
    println!("  valid pixels: {}", frame.valid_pixels());

    let cams = [Camera {
        intrinsics: intr,
        pose,
    }];
    let vis = VisibilityOptions {
        samples: 20_000,
        ..Default::default()
    };
    bench("observed_fraction, 20k samples, 1 camera", 1, 10, || {
        observed_fraction_with(&renderer, &world, &cams, &vis).unwrap()
    });

    let (origin, size) = opts.world_box();
    for dim in [32usize, 64, 128] {
        let mut vol = TsdfVolume::new(origin, size, [dim; 3], 3.0).unwrap();
        let runs = if dim == 128 { 20 } else { 50 };
        bench(
            &format!("fuse one 640x480 frame into {dim}^3"),
            3,
            runs,
            || vol.integrate(&frame, &intr, &pose).unwrap(),
        );
        bench(&format!("to_sdf_grid {dim}^3"), 2, 10, || vol.to_sdf_grid());
    }

    for views in [1usize, 6] {
        let o = ScanOptions {
            views,
            seed: 1,
            resolution: 32,
            ..ScanOptions::default()
        };
        let m = bench(
            &format!("virtual_scan views={views} at 32^3"),
            1,
            10,
            || virtual_scan(&object, &o).unwrap(),
        );
        println!("  => {:.2} scans/s", 1.0 / m.as_secs_f64());
    }
}
