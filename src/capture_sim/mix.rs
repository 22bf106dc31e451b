//! The capture conditions of `dataset --capture-mix`: the standard mix
//! ([`standard_mix`]) and one scan's conditions drawn from a mix ([`draw_conditions`]),
//! deterministic from the stream it is given.

use super::{BoxChoice, Conditions};
use crate::capture::EmptyMode;
use crate::dataset::{BoxKind, CameraKind, CaptureMix, EmptyKind, NoiseKind, ScanConditions};
use crate::rng::Rng;
use crate::scan::{Intrinsics, NoiseModel, ScanOptions};

/// The mix the training pairs are made from: the object alone or on a floor (half
/// each); empty pixels sent as auto, unknown or free (a third each); the box given,
/// loose or estimated (40 / 30 / 30 %); exact, Kinect-like or phone-LiDAR-like depth
/// (20 / 40 / 40 %); 640×480 or 256×192 cameras (half each); 1–6 views on the
/// trajectories of [`crate::scan::trajectory`] (random azimuths and elevations); a
/// random heading about gravity half of the time; objects of 0.5–2 m. Fused at 32³ only
/// (the 32³ TSDF is the same whatever finer levels are fused with it, see
/// `capture::tests::fine_levels_are_in_their_own_voxels`).
pub fn standard_mix() -> CaptureMix {
    CaptureMix {
        views: [1, 6],
        floor: 0.5,
        random_heading: 0.5,
        object_size_m: [0.5, 2.0],
        loose_scale: [1.1, 1.6],
        loose_shift: 0.15,
        cameras: vec![(CameraKind::Kinect640, 1.0), (CameraKind::Phone256, 1.0)],
        noise: vec![
            (NoiseKind::None, 0.2),
            (NoiseKind::Kinect, 0.4),
            (NoiseKind::PhoneLidar, 0.4),
        ],
        boxes: vec![
            (BoxKind::Given, 0.4),
            (BoxKind::Loose, 0.3),
            (BoxKind::Estimated, 0.3),
        ],
        empty_pixels: vec![
            (EmptyKind::Auto, 1.0),
            (EmptyKind::Unknown, 1.0),
            (EmptyKind::Free, 1.0),
        ],
        levels: vec![32],
    }
}

/// A phone's LiDAR depth map: 256×192, f = 212 px (ARKit's intrinsics of the 1920×1440
/// image scaled to the depth map).
pub fn phone_intrinsics() -> Intrinsics {
    Intrinsics {
        width: 256,
        height: 192,
        fx: 212.0,
        fy: 212.0,
        cx: 127.5,
        cy: 95.5,
    }
}

fn pick<T: Copy>(rng: &mut Rng, choices: &[(T, f32)]) -> T {
    let total: f32 = choices.iter().map(|c| c.1).sum();
    let mut x = rng.range(0.0, total);
    for &(v, w) in choices {
        if x < w {
            return v;
        }
        x -= w;
    }
    choices
        .iter()
        .rev()
        .find(|c| c.1 > 0.0)
        .expect("a positive weight")
        .0
}

/// One scan's conditions drawn from `mix` with `rng` (the order of the draws is part of
/// the dataset's determinism), with their record (its `floor_removed`,
/// `empty_applied` and `redraws` are the caller's to fill in).
pub fn draw_conditions(mix: &CaptureMix, rng: &mut Rng) -> (Conditions, ScanConditions) {
    let views = rng.int(mix.views[0] as i64, mix.views[1] as i64) as usize;
    let camera = pick(rng, &mix.cameras);
    let noise = pick(rng, &mix.noise);
    let floor = rng.chance(mix.floor);
    let boxed = pick(rng, &mix.boxes);
    let empty = pick(rng, &mix.empty_pixels);
    let yaw_degrees = if rng.chance(mix.random_heading) {
        rng.range(0.0, 360.0) % 360.0
    } else {
        0.0
    };
    let side = rng.range(mix.object_size_m[0], mix.object_size_m[1]);
    let choice = match boxed {
        BoxKind::Given => BoxChoice::Given,
        BoxKind::Estimated => BoxChoice::Estimated,
        BoxKind::Loose => {
            let scale = rng.range(mix.loose_scale[0], mix.loose_scale[1]);
            // The object (26 of the cube's 32 voxels) stays inside the loose box.
            let room = (0.5 * scale - 13.0 / 32.0).max(0.0) * side;
            let limit = (mix.loose_shift * side).min(room);
            let shift = std::array::from_fn(|_| rng.range(-limit, limit));
            BoxChoice::Loose { scale, shift }
        }
    };
    let scan = ScanOptions {
        views,
        seed: rng.next_u64(),
        resolution: 32,
        noise: match noise {
            NoiseKind::None => None,
            NoiseKind::Kinect => Some(NoiseModel::kinect()),
            NoiseKind::PhoneLidar => Some(NoiseModel::phone_lidar()),
        },
        world_size_m: side,
        intrinsics: match camera {
            CameraKind::Kinect640 => Intrinsics::kinect(),
            CameraKind::Phone256 => phone_intrinsics(),
        },
        keep_frames: true,
        fraction_samples: 1,
        floor,
        ..Default::default()
    };
    let conditions = Conditions {
        scan,
        yaw_degrees,
        boxed: choice,
        empty: match empty {
            EmptyKind::Auto => EmptyMode::Auto,
            EmptyKind::Unknown => EmptyMode::Unknown,
            EmptyKind::Free => EmptyMode::Free,
        },
        levels: mix.levels.clone(),
    };
    let record = ScanConditions {
        views,
        camera,
        noise,
        floor,
        floor_removed: false,
        boxed,
        empty_pixels: empty,
        empty_applied: empty,
        yaw_degrees,
        object_size_m: side,
        redraws: 0,
    };
    (conditions, record)
}
