use super::*;
use crate::geometry::exact_df_levels;
use crate::shapes;

fn pyramid(class: &str, seed: u64) -> Pyramid {
    let m = shapes::generate(class, seed).unwrap();
    let l = exact_df_levels(&m, &[32, 64, 128]).unwrap();
    let [a, b, c]: [Grid<f32>; 3] = l.try_into().unwrap();
    Pyramid::new([a, b, c]).unwrap()
}

/// Mean |a − b| over the voxels where either is below `band`.
fn band_l1(a: &Grid<f32>, b: &Grid<f32>, band: f32) -> f32 {
    let (mut s, mut n) = (0.0f64, 0usize);
    for (&x, &y) in a.data().iter().zip(b.data()) {
        if x < band || y < band {
            s += (x - y).abs() as f64;
            n += 1;
        }
    }
    (s / n as f64) as f32
}

#[test]
fn debug_oracle() {
    let p = pyramid("chair", 77);
    let up = p.level(32).unwrap().resample_distance([64; 3], TRUNCATION);
    let base = band_l1(&up, p.level(64).unwrap(), 2.5);
    for r in [0usize, 1, 2] {
        let mut o = SynthesisOptions::default();
        o.level64.window_radius = r;
        o.level64.iterations = 1;
        let (g, s) = synthesize_level(p.level(32).unwrap(), &[&p], 64, &o).unwrap();
        let e = band_l1(&g, p.level(64).unwrap(), 2.5);
        eprintln!("r={r}: base {base:.3} synth {e:.3} {s:?}");
    }
}
