//! Training-pair generation throughput: `cargo bench --bench pairs`.
//!
//! A pair is one partial scan (.sdf) and the exact DF (.df) of the same procedural shape
//! at 32³, made the way `shapecomplete-train dataset` makes them (trajectory of
//! `datagen::trajectory_views(t)` views). Prints, per stage, the median over every class
//! × several seeds (after a warm-up) on one thread, and the throughput of the whole pair
//! on all cores.

use std::time::Instant;

use rayon::prelude::*;
use shapecomplete::conventions::CLASSES;
use shapecomplete::{datagen, geometry, scan, shapes};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn pair(class: &str, seed: u64, traj: usize) -> [f64; 3] {
    let t0 = Instant::now();
    let mesh = shapes::generate(class, seed).expect("shape");
    let t1 = Instant::now();
    let df = geometry::exact_df(&mesh, 32).expect("df");
    let t2 = Instant::now();
    let opts = scan::ScanOptions {
        views: datagen::trajectory_views(traj),
        seed: seed * 31 + traj as u64,
        ..Default::default()
    };
    let s = scan::virtual_scan(&mesh, &opts).expect("scan");
    let t3 = Instant::now();
    std::hint::black_box((df, s));
    [
        (t1 - t0).as_secs_f64() * 1e3,
        (t2 - t1).as_secs_f64() * 1e3,
        (t3 - t2).as_secs_f64() * 1e3,
    ]
}

fn main() {
    let seeds_per_class = 3u64;
    // Warm-up.
    pair("chair", 999, 2);
    let jobs: Vec<(&str, u64, usize)> = CLASSES
        .iter()
        .flat_map(|c| (0..seeds_per_class).map(move |s| (*c, s, (s as usize * 2) % 6)))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let times: Vec<[f64; 3]> =
        pool.install(|| jobs.iter().map(|&(c, s, t)| pair(c, s, t)).collect());
    let col = |i: usize| median(&mut times.iter().map(|t| t[i]).collect::<Vec<_>>());
    let (g, d, s) = (col(0), col(1), col(2));
    let mut total: Vec<f64> = times.iter().map(|t| t[0] + t[1] + t[2]).collect();
    let tot = median(&mut total);
    println!(
        "pairs at 32³, {} shapes (8 classes × {seeds_per_class}), one thread, median ms:",
        jobs.len()
    );
    println!("  generate shape   {g:8.2}");
    println!("  exact DF 32³     {d:8.2}");
    println!("  virtual scan     {s:8.2}");
    println!(
        "  whole pair       {tot:8.2}  ({:.1} pairs/s on one thread)",
        1e3 / tot
    );
    let t = Instant::now();
    let n = jobs.len() * 2;
    (0..n).into_par_iter().for_each(|i| {
        let (c, s, tr) = jobs[i % jobs.len()];
        pair(c, s + 100, tr);
    });
    let secs = t.elapsed().as_secs_f64();
    println!(
        "  all cores ({} threads): {n} pairs in {secs:.2} s = {:.1} pairs/s",
        rayon::current_num_threads(),
        n as f64 / secs
    );
}
