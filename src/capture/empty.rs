//! The empty-pixel policy of a capture resolved ([`EmptyDecision`]): what pixels
//! without a reading meant for this capture, and why.
//!
//! `auto` (the default, [`EmptyMode::Auto`]) looks at where the readings are. The
//! sampled readings of every frame (the lattice of about [`super::SAMPLES_PER_FRAME`]
//! per frame that the floor and box estimation use) are counted against the object's
//! box: the client's box as given, or without one the grid cube fitted around the
//! estimated object (its bounds plus the 3-voxel margin), in both cases grown on every
//! side by [`BOX_TOLERANCE_VOXELS`] voxels of the 32³ grid (sensor noise and flying
//! pixels at the silhouette). The capture is a **segmented object** (a depth map
//! masked to the object, or a render of it alone), and its empty pixels are carved as
//! free space, when no floor was found and at most [`MAX_BACKGROUND_SHARE`] of the
//! readings lie outside the grown box. Otherwise the frames saw a background (a floor,
//! walls, other objects), so a pixel without a reading is a dropout of the sensor
//! (absorption, specular or dark surfaces, range) and says nothing: unknown.
//!
//! With `floor: keep` and no box the estimated box spans the kept floor, so every
//! reading lies inside it and `auto` carves: send a box, or `unknown`, there.
//!
//! An explicit `unknown` or `free` is applied as given; the share is measured either
//! way and reported, so a client can see what a capture looked like.

use super::input::{EmptyMode, WorldBox};
use crate::conventions::{COARSE_DIM, ObjectFrame};

/// The object's box is grown by this many voxels of the 32³ grid on every side before
/// readings are counted as outside it.
pub const BOX_TOLERANCE_VOXELS: f32 = 2.0;

/// Largest share of the sampled readings outside the grown box for which `auto` still
/// takes the capture for a segmented object (noise, stray pixels).
pub const MAX_BACKGROUND_SHARE: f32 = 0.01;

/// What a capture did with its pixels without a reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmptyDecision {
    /// The policy asked for.
    pub requested: EmptyMode,
    /// The policy applied: [`EmptyMode::Unknown`] or [`EmptyMode::Free`], never `Auto`.
    pub applied: EmptyMode,
    /// Share of the sampled readings outside the object's box grown by
    /// [`BOX_TOLERANCE_VOXELS`] (0 when there were none).
    pub background_share: f32,
    /// Sampled readings counted.
    pub readings: usize,
    /// Whether a floor was found (a background by itself).
    pub floor: bool,
}

/// Sampled readings inside and outside the grown box, over frames.
#[derive(Debug, Clone, Copy)]
pub(super) struct Readings {
    lo: [f32; 3],
    hi: [f32; 3],
    inside: usize,
    outside: usize,
}

impl Readings {
    /// Counting against `object_box` (y-up world; the client's) or, without one, the
    /// grid cube of `frame`; grown by the tolerance in voxels of that grid.
    pub(super) fn new(object_box: Option<&WorldBox>, frame: &ObjectFrame) -> Self {
        let (corner, side) = frame.world_cube();
        let (lo, hi) = match object_box {
            Some(b) => (b.origin, b.max()),
            None => (corner, corner.map(|c| c + side)),
        };
        let grow = BOX_TOLERANCE_VOXELS * side / COARSE_DIM as f32;
        Readings {
            lo: lo.map(|v| v - grow),
            hi: hi.map(|v| v + grow),
            inside: 0,
            outside: 0,
        }
    }

    /// Counts sampled readings (y-up world).
    pub(super) fn count(&mut self, points: &[[f32; 3]]) {
        let out = points
            .iter()
            .filter(|p| (0..3).any(|a| !(p[a] >= self.lo[a] && p[a] <= self.hi[a])))
            .count();
        self.outside += out;
        self.inside += points.len() - out;
    }

    /// The decision for `requested` (see the module docs).
    pub(super) fn decide(&self, requested: EmptyMode, floor: bool) -> EmptyDecision {
        let readings = self.inside + self.outside;
        let background_share = if readings == 0 {
            0.0
        } else {
            self.outside as f32 / readings as f32
        };
        let applied = match requested {
            EmptyMode::Auto if !floor && background_share <= MAX_BACKGROUND_SHARE => {
                EmptyMode::Free
            }
            EmptyMode::Auto => EmptyMode::Unknown,
            explicit => explicit,
        };
        EmptyDecision {
            requested,
            applied,
            background_share,
            readings,
            floor,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_is_free_inside_the_box_and_unknown_with_a_background_or_a_floor() {
        let b = WorldBox {
            origin: [0.0; 3],
            size: [1.0; 3],
        };
        let frame = ObjectFrame::from_grid_box(b.origin, b.size).unwrap();
        let mut r = Readings::new(Some(&b), &frame);
        // 1000 readings inside, 5 just past a face but within 2/32 m, 5 far outside.
        let inside: Vec<[f32; 3]> = (0..1000).map(|i| [0.5, i as f32 / 1000.0, 0.5]).collect();
        r.count(&inside);
        r.count(&[[1.05, 0.5, 0.5]; 5]);
        r.count(&[[3.0, 0.5, 0.5]; 5]);
        let d = r.decide(EmptyMode::Auto, false);
        assert_eq!(d.applied, EmptyMode::Free);
        assert_eq!(d.readings, 1010);
        assert!((d.background_share - 5.0 / 1010.0).abs() < 1e-6, "{d:?}");
        assert_eq!(r.decide(EmptyMode::Auto, true).applied, EmptyMode::Unknown);
        // Explicit values are applied as given, with the share still measured.
        let u = r.decide(EmptyMode::Unknown, false);
        assert_eq!(
            (u.applied, u.background_share),
            (EmptyMode::Unknown, d.background_share)
        );
        assert_eq!(r.decide(EmptyMode::Free, true).applied, EmptyMode::Free);
        // 2 % outside: a background.
        r.count(&[[0.5, -2.0, 0.5]; 20]);
        let d = r.decide(EmptyMode::Auto, false);
        assert!(d.background_share > MAX_BACKGROUND_SHARE, "{d:?}");
        assert_eq!(d.applied, EmptyMode::Unknown);
        // No readings at all: nothing outside.
        let none = Readings::new(None, &frame).decide(EmptyMode::Auto, false);
        assert_eq!((none.applied, none.readings), (EmptyMode::Free, 0));
    }
}
