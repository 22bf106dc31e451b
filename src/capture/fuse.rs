//! The fusion of the capture stage: every prepared frame fused into one TSDF volume per
//! level in the object's cube (its floor readings dropped and their rays carved as
//! free space; empty pixels free or unknown as decided), the volumes turned into a
//! [`PartialScan`] with its finer observations, and [`CaptureFusion`], the
//! frame-by-frame capture of the gRPC stream. Imports
//! `scan` (TSDF volumes, depth frames), `pipeline` (`PartialScan`) and `conventions`.

use std::time::Instant;

use rayon::prelude::*;

use super::empty::Readings;
use super::estimate::{sample_points, sample_spacing};
use super::input::{
    CaptureError, CaptureFrame, CaptureSpec, EmptyMode, FloorMode, Prepared, WorldBox, prepare,
};
use super::weak::{WeakRemoval, remove_weak};
use super::{Capture, CaptureTimings, FloorPlane, detect_floor};
use crate::conventions::{COARSE_DIM, LEVELS, ObjectFrame, TRUNCATION, is_known};
use crate::grid::Grid;
use crate::observation::PartialScan;
use crate::scan::fusion::{EmptyPixels, FrameDepths};
use crate::scan::{ColorCamera, ColorImage, ColorVolume, DepthFrame, Intrinsics, TsdfVolume};

/// What [`Volumes::finish`] makes.
pub(super) struct Fused {
    pub scan: PartialScan,
    /// Per level fused: (level, total ms over all frames).
    pub times: Vec<(usize, f64)>,
    /// Per level, what the weak-observation filter removed (empty when kept).
    pub weak: Vec<WeakRemoval>,
    /// The fused colour at the finest level, when the frames carried colour images.
    pub color: Option<Grid<Option<[u8; 3]>>>,
    /// Dropping the floor's readings from the frames (ms, all frames).
    pub floor_drop_ms: f64,
    /// The volumes turned into the scan's grids, with the weak-observation filter (ms).
    pub finish_ms: f64,
}

/// Incremental fusion of prepared frames into the volumes of every level, and their
/// colour into the finest level's voxels.
pub(super) struct Volumes {
    levels: Vec<(usize, TsdfVolume)>,
    fuse_ms: Vec<f64>,
    floor_drop_ms: f64,
    /// Made with the first frame that carries colour.
    color: Option<ColorVolume>,
    color_camera: ColorCamera,
}

impl Volumes {
    /// Volumes at `levels` over the frame's cube; colour images come from
    /// `color_camera` ([`CaptureSpec::color_camera_cv`]).
    pub(super) fn new(
        frame: &ObjectFrame,
        levels: &[usize],
        color_camera: ColorCamera,
    ) -> Result<Self, CaptureError> {
        let (corner, side) = frame.world_cube();
        let levels = levels
            .iter()
            .map(|&l| {
                let mut v = TsdfVolume::new(corner, [side; 3], [l; 3], TRUNCATION)
                    .map_err(|e| CaptureError::spec("box", e.to_string()))?;
                // The finer levels keep parts thinner than a voxel (scan::fine); the
                // 32³ level, the models' input, stays the average they learnt from.
                if l > COARSE_DIM {
                    v.fine_fusion();
                }
                Ok((l, v))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let fuse_ms = vec![0.0; levels.len()];
        Ok(Volumes {
            levels,
            fuse_ms,
            floor_drop_ms: 0.0,
            color: None,
            color_camera,
        })
    }

    /// Fuses one frame, its empty pixels free when `empty` is [`EmptyMode::Free`] (else
    /// unknown); the floor's readings dropped and carved. Returns the readings dropped.
    pub(super) fn integrate(
        &mut self,
        spec: &CaptureSpec,
        empty: EmptyMode,
        index: usize,
        f: &Prepared,
        floor: Option<&FloorPlane>,
    ) -> Result<usize, CaptureError> {
        let intr = &spec.intrinsics;
        let free = empty == EmptyMode::Free;
        let t0 = Instant::now();
        let (frame, mask, removed) = match floor {
            Some(pl) => {
                let (frame, mask, removed) = drop_floor(intr, f, pl, free);
                (std::borrow::Cow::Owned(frame), Some(mask), removed)
            }
            None => (std::borrow::Cow::Borrowed(&f.depth), None, 0),
        };
        self.floor_drop_ms += t0.elapsed().as_secs_f64() * 1e3;
        let empty = match (&mask, free) {
            (Some(m), _) => EmptyPixels::FreeWhere(m),
            (None, false) => EmptyPixels::Unknown,
            (None, true) => EmptyPixels::Free,
        };
        self.fuse(index, &frame, intr, f, empty, f.color.as_ref())?;
        Ok(removed)
    }

    /// Fuses `frame` (taken from `f`'s camera) into every level, and `color` (its
    /// colour image, when it has one) into the finest level's colour (with the floor's
    /// readings dropped, the floor takes no colour). The frame's per-pixel depths are
    /// made once for all levels and counted in the first level's time; the colour's
    /// time counts in the finest level's.
    fn fuse(
        &mut self,
        index: usize,
        frame: &DepthFrame,
        intr: &Intrinsics,
        f: &Prepared,
        empty: EmptyPixels<'_>,
        color: Option<&ColorImage>,
    ) -> Result<(), CaptureError> {
        let depth_error = |e: crate::scan::ScanError| CaptureError::Frame {
            index,
            field: "depth",
            message: e.to_string(),
        };
        let t0 = Instant::now();
        let depths = FrameDepths::new(frame, intr, empty).map_err(depth_error)?;
        self.fuse_ms[0] += t0.elapsed().as_secs_f64() * 1e3;
        let last = self.levels.len() - 1;
        for (slot, (_, vol)) in self.levels.iter_mut().enumerate() {
            let t0 = Instant::now();
            vol.integrate_depths(&depths, &f.pose)
                .map_err(depth_error)?;
            if let (Some(image), true) = (color, slot == last) {
                let cv = self.color.get_or_insert_with(|| ColorVolume::matching(vol));
                cv.integrate(frame, intr, &f.pose, image, &self.color_camera)
                    .map_err(|e| CaptureError::Frame {
                        index,
                        field: "color",
                        message: e.to_string(),
                    })?;
            }
            self.fuse_ms[slot] += t0.elapsed().as_secs_f64() * 1e3;
        }
        Ok(())
    }

    /// The scan of the fused levels, each with its weak observations removed
    /// ([`super::weak`], unless `keep_weak`), with the fusion times and the removals.
    pub(super) fn finish(self, frame: ObjectFrame, keep_weak: bool) -> Result<Fused, CaptureError> {
        let t0 = Instant::now();
        let mut weak = Vec::with_capacity(self.levels.len());
        let mut grid_of = |l: usize, vol: TsdfVolume| {
            let mut g = vol.to_sdf_grid();
            if !keep_weak {
                weak.push(remove_weak(&mut g, l));
            }
            g
        };
        let finest = self.levels.last().map(|(l, _)| *l);
        let mut it = self.levels.into_iter();
        let (l0, coarse) = it.next().expect("32 is always fused");
        let internal =
            |e: crate::observation::ObservationError| CaptureError::Frames(e.to_string());
        let mut color = self.color.map(|c| c.to_grid());
        // The colour of voxels the scan does not keep as observed (weak observations
        // turned unknown, voxels behind the surface) is dropped with them.
        let mut keep_color_of = |g: &Grid<f32>| {
            if let Some(c) = color.as_mut() {
                for (c, &v) in c.data_mut().iter_mut().zip(g.data()) {
                    if !is_known(v) {
                        *c = None;
                    }
                }
            }
        };
        let g0 = grid_of(l0, coarse);
        if finest == Some(l0) {
            keep_color_of(&g0);
        }
        let mut scan = PartialScan::new(g0, Some(frame)).map_err(internal)?;
        let mut times = vec![(LEVELS[0], self.fuse_ms[0])];
        for (slot, (l, vol)) in it.enumerate() {
            let g = grid_of(l, vol);
            if finest == Some(l) {
                keep_color_of(&g);
            }
            scan = scan.with_observation(g).map_err(internal)?;
            times.push((l, self.fuse_ms[slot + 1]));
        }
        Ok(Fused {
            scan,
            times,
            weak,
            color,
            floor_drop_ms: self.floor_drop_ms,
            finish_ms: t0.elapsed().as_secs_f64() * 1e3,
        })
    }
}

/// The frame with its floor readings (and those below the floor) removed, the mask of
/// pixels to carve as free (those, plus empty pixels when `free_empty`), and how many
/// readings were removed.
fn drop_floor(
    intr: &Intrinsics,
    f: &Prepared,
    plane: &FloorPlane,
    free_empty: bool,
) -> (DepthFrame, Vec<bool>, usize) {
    let mut frame = f.depth.clone();
    let w = intr.width;
    let limit = plane.height + plane.tolerance;
    let mut mask = vec![false; frame.depth.len()];
    let src = &f.depth;
    // `Intrinsics::unproject`'s `(u − cx) / fx` per column and `(v − cy) / fy` per row,
    // made once (the same operations, so the same points).
    let columns: Vec<f32> = (0..w).map(|u| (u as f32 - intr.cx) / intr.fx).collect();
    let removed: usize = frame
        .depth
        .par_chunks_mut(w)
        .zip(mask.par_chunks_mut(w))
        .enumerate()
        .map(|(v, (row, mrow))| {
            let mut n = 0;
            let dy = (v as f32 - intr.cy) / intr.fy;
            for u in 0..w {
                match src.metres(u, v) {
                    Some(z) => {
                        let p = f.pose.transform_point([columns[u] * z, dy * z, z]);
                        if p[1] <= limit {
                            row[u] = 0;
                            mrow[u] = true;
                            n += 1;
                        }
                    }
                    None => mrow[u] = free_empty,
                }
            }
            n
        })
        .sum();
    (frame, mask, removed)
}

/// Frame-by-frame capture into a box the client named (the gRPC stream): frames are
/// fused as they arrive and not kept. The floor, with [`FloorMode::Remove`], is
/// detected on the first frame that shows one (restricted to the box's surroundings)
/// and removed from that frame on; frames fused before it keep their floor readings.
/// With [`EmptyMode::Auto`] the empty pixels are decided on all frames at
/// [`CaptureFusion::finish`]: each frame keeps only the mask of its empty pixels (one
/// flag per pixel), and when the capture turns out a segmented object they are carved
/// then (the running average does not depend on the order while the weight cap, 128,
/// is not reached).
pub struct CaptureFusion {
    spec: CaptureSpec,
    frame: ObjectFrame,
    client_box: WorldBox,
    volumes: Volumes,
    floor: Option<FloorPlane>,
    readings: Readings,
    /// With `auto`: each frame's pose and empty pixels, carved at the end if free.
    deferred: Vec<(Prepared, Vec<bool>)>,
    /// Whether the frames carry colour images (the first one decides).
    colored: bool,
    removed: usize,
    frames: usize,
    millis: f64,
}

impl std::fmt::Debug for CaptureFusion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CaptureFusion")
            .field("frames", &self.frames)
            .field("floor", &self.floor)
            .finish_non_exhaustive()
    }
}

impl CaptureFusion {
    /// An empty fusion. The spec must name the box.
    pub fn new(spec: CaptureSpec) -> Result<Self, CaptureError> {
        spec.validate()?;
        let b = spec
            .world_box
            .ok_or_else(|| CaptureError::spec("box", "required for frame-by-frame fusion"))?;
        let client_box = b.map(|p| spec.up.to_y_up(p));
        let frame = ObjectFrame::from_grid_box(client_box.origin, client_box.size)
            .ok_or_else(|| CaptureError::spec("box", "does not describe a box"))?;
        let volumes = Volumes::new(&frame, &spec.levels, spec.color_camera_cv())?;
        let readings = Readings::new(Some(&client_box), &frame);
        Ok(CaptureFusion {
            spec,
            frame,
            client_box,
            volumes,
            floor: None,
            readings,
            deferred: Vec::new(),
            colored: false,
            removed: 0,
            frames: 0,
            millis: 0.0,
        })
    }

    /// Frames fused so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Fuses one frame (errors carry the index it would have).
    pub fn add(&mut self, f: &CaptureFrame) -> Result<(), CaptureError> {
        let t0 = Instant::now();
        if self.frames > 0 && self.colored != f.color.is_some() {
            let (has, lacks) = if self.colored {
                ("the first frame carries", "this one does not")
            } else {
                ("the first frame carries none", "this one does")
            };
            return Err(CaptureError::Frame {
                index: self.frames,
                field: "color",
                message: format!(
                    "{has} a colour image and {lacks}; give one for every frame or for none"
                ),
            });
        }
        self.colored = f.color.is_some();
        let p = prepare(&self.spec, self.frames, f)?;
        let pts = sample_points(&self.spec.intrinsics, &p);
        self.readings.count(&pts);
        if self.spec.floor == FloorMode::Remove && self.floor.is_none() {
            let spacing = sample_spacing(&self.spec.intrinsics, std::slice::from_ref(&p), &pts);
            self.floor = detect_floor(
                &pts,
                &[p.pose.translation()],
                Some(&self.client_box),
                spacing,
            );
        }
        self.removed += self.volumes.integrate(
            &self.spec,
            self.spec.empty,
            self.frames,
            &p,
            self.floor.as_ref(),
        )?;
        if self.spec.empty == EmptyMode::Auto {
            let (w, h) = (p.depth.width, p.depth.height);
            let mask: Vec<bool> = (0..w * h)
                .map(|i| p.depth.metres(i % w, i / w).is_none())
                .collect();
            let pose_only = Prepared {
                depth: DepthFrame {
                    depth: Vec::new(),
                    ..p.depth
                },
                pose: p.pose,
                color: None,
            };
            self.deferred.push((pose_only, mask));
        }
        self.frames += 1;
        self.millis += t0.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }

    /// The capture. Fails when no frame was added.
    pub fn finish(mut self) -> Result<Capture, CaptureError> {
        if self.frames == 0 {
            return Err(CaptureError::Frames(
                "at least one depth frame is needed".into(),
            ));
        }
        if self.spec.color_camera.is_some() && !self.colored {
            return Err(super::input::no_color_for_camera());
        }
        let t0 = Instant::now();
        let empty = self.readings.decide(self.spec.empty, self.floor.is_some());
        if self.spec.empty == EmptyMode::Auto && empty.applied == EmptyMode::Free {
            let intr = self.spec.intrinsics;
            for (i, (p, mask)) in std::mem::take(&mut self.deferred).into_iter().enumerate() {
                let none = DepthFrame {
                    depth: vec![0; intr.pixel_count()],
                    ..p.depth.clone()
                };
                self.volumes
                    .fuse(i, &none, &intr, &p, EmptyPixels::FreeWhere(&mask), None)?;
            }
        }
        let Fused {
            scan,
            times: fuse,
            weak,
            color,
            floor_drop_ms,
            finish_ms,
        } = self.volumes.finish(self.frame, self.spec.keep_weak)?;
        let known_voxels = scan.known_voxels();
        Ok(Capture {
            scan,
            color,
            weak,
            frames: self.frames,
            known_voxels,
            floor: self.floor.map(|pl| pl.report(self.spec.up, self.removed)),
            estimated_box: None,
            empty,
            up: self.spec.up,
            timings: CaptureTimings {
                estimate: 0.0,
                fuse,
                floor_drop: floor_drop_ms,
                finish: finish_ms,
                total: self.millis + t0.elapsed().as_secs_f64() * 1e3,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::Pose;

    #[test]
    fn floor_drop_unprojects_every_reading_as_the_camera_does() {
        // A tilted camera over a ramp of readings: every pixel's world height decides.
        let intr = Intrinsics {
            width: 96,
            height: 72,
            fx: 80.0,
            fy: 81.5,
            cx: 47.3,
            cy: 35.9,
        };
        let pose = Pose::look_at([0.3, 1.1, 1.4], [0.0, 0.1, 0.0], [0.0, 1.0, 0.0]).unwrap();
        let raw: Vec<u16> = (0..intr.pixel_count())
            .map(|p| {
                if p % 17 == 0 {
                    0
                } else {
                    900 + (p % 1300) as u16
                }
            })
            .collect();
        let depth = DepthFrame::new(intr.width, intr.height, raw, 1000.0, 2.0).unwrap();
        let f = Prepared {
            depth,
            pose,
            color: None,
        };
        let plane = FloorPlane {
            height: 0.05,
            tolerance: 0.02,
        };
        for free_empty in [false, true] {
            let (frame, mask, removed) = drop_floor(&intr, &f, &plane, free_empty);
            let mut n = 0;
            for v in 0..intr.height {
                for u in 0..intr.width {
                    let p = v * intr.width + u;
                    let (want_raw, want_mask) = match f.depth.metres(u, v) {
                        Some(z) => {
                            let q = pose.transform_point(intr.unproject(u as f32, v as f32, z));
                            if q[1] <= plane.height + plane.tolerance {
                                n += 1;
                                (0, true)
                            } else {
                                (f.depth.depth[p], false)
                            }
                        }
                        None => (f.depth.depth[p], free_empty),
                    };
                    assert_eq!((frame.depth[p], mask[p]), (want_raw, want_mask), "{u},{v}");
                }
            }
            assert_eq!(removed, n);
            assert!(n > 500 && n < intr.pixel_count() - 500, "{n}");
        }
    }
}
