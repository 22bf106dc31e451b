//! Tests of the simulated captures: the mix's draws and the boxes sent.

use super::*;
use crate::dataset::{BoxKind, CameraKind, NoiseKind};
use crate::rng::Rng;

#[test]
fn draws_follow_the_mix_and_are_deterministic() {
    let mix = standard_mix();
    mix.validate().unwrap();
    let n = 2000;
    let draws: Vec<_> = (0..n)
        .map(|i| draw_conditions(&mix, &mut Rng::derive(7, &[i])))
        .collect();
    let share = |f: &dyn Fn(&crate::dataset::ScanConditions) -> bool| {
        draws.iter().filter(|(_, r)| f(r)).count() as f32 / n as f32
    };
    let near = |got: f32, want: f32| (got - want).abs() < 0.04;
    assert!(near(share(&|r| r.floor), 0.5));
    assert!(near(share(&|r| r.boxed == BoxKind::Loose), 0.3));
    assert!(near(share(&|r| r.noise == NoiseKind::None), 0.2));
    assert!(near(share(&|r| r.camera == CameraKind::Phone256), 0.5));
    assert!(near(share(&|r| r.yaw_degrees != 0.0), 0.5));
    for v in 1..=6 {
        assert!(near(share(&|r| r.views == v), 1.0 / 6.0), "views {v}");
    }
    for (c, r) in &draws {
        assert_eq!(
            (c.scan.views, c.yaw_degrees, c.scan.floor),
            (r.views, r.yaw_degrees, r.floor)
        );
        assert!((0.5..=2.0).contains(&c.scan.world_size_m));
        if let BoxChoice::Loose { scale, shift } = c.boxed {
            // The object (26 of 32 voxels of its cube) stays inside the loose box.
            let side = c.scan.world_size_m;
            for s in shift {
                assert!(s.abs() + 13.0 / 32.0 * side <= 0.5 * scale * side + 1e-5);
            }
        }
    }
    let again = draw_conditions(&mix, &mut Rng::derive(7, &[3]));
    assert_eq!(again, draws[3]);
    let mut bad = mix.clone();
    bad.views = [0, 2];
    assert!(bad.validate().unwrap_err().starts_with("capture.views"));
}

#[test]
fn the_boxes_sent_hold_the_object() {
    let mesh = crate::shapes::generate("table", 3).unwrap();
    let mut c = Conditions::new(ScanOptions {
        views: 1,
        intrinsics: phone_intrinsics(),
        fraction_samples: 1,
        world_size_m: 1.5,
        ..Default::default()
    });
    let given = render(&mesh, &c).unwrap();
    let b = given.spec.world_box.unwrap();
    assert_eq!((b.origin, b.size), ([-0.75; 3], [1.5; 3]));
    assert_eq!(given.frames.len(), 1);
    c.boxed = BoxChoice::Loose {
        scale: 1.4,
        shift: [0.1, -0.1, 0.05],
    };
    c.yaw_degrees = 30.0;
    let loose = render(&mesh, &c).unwrap();
    let b = loose.spec.world_box.unwrap();
    assert!((b.size[0] - 2.1).abs() < 1e-5, "{b:?}");
    let (lo, hi) = loose.world_mesh.bounds().unwrap();
    for a in 0..3 {
        assert!(
            lo[a] >= b.origin[a] && hi[a] <= b.max()[a],
            "{b:?} {lo:?} {hi:?}"
        );
    }
    // Turned and fitted again: its bounds still span 26 of the cube's 32 voxels.
    let (lo, hi) = loose.mesh.bounds().unwrap();
    let ext = (0..3).map(|a| hi[a] - lo[a]).fold(0.0f32, f32::max);
    assert!((ext - 26.0).abs() < 1e-3, "{ext}");
    c.boxed = BoxChoice::Estimated;
    assert!(render(&mesh, &c).unwrap().spec.world_box.is_none());
}
