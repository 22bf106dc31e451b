//! One completion of a [`PartialScan`]: heading, classify, predict, retrieve,
//! synthesize, mesh and optimize in order, each stage timed
//! ([`Completer::complete_with_progress`]), and the optimize stage's mesh finishing.

use std::time::Instant;

use super::*;
use crate::conventions::{COARSE_DIM, ISO_LEVEL, ObjectFrame};
use crate::mesh::Mesh;
use crate::mesh::isosurface::marching_cubes_in_frame;
use crate::mesh::simplify::{Simplification, SimplifyReport, optimize};
use crate::observation::{PartialScan, observed_level, observed_surface};
use crate::surface::signed_field;

impl Completer {
    /// Completes a scan, calling `progress` after each stage with its timing.
    pub fn complete_with_progress(
        &self,
        scan: &PartialScan,
        opts: &CompletionOptions,
        progress: &mut dyn FnMut(&StageTiming),
    ) -> Result<Completion, PipelineError> {
        opts.validate()?;
        let simplification = opts.simplification()?;
        if opts.resolution > COARSE_DIM {
            self.require_database()?;
        }
        let mut timings = Vec::with_capacity(Stage::ALL.len());
        let mut done = |t: StageTiming, timings: &mut Vec<StageTiming>| {
            progress(&t);
            timings.push(t);
        };
        let since = |stage: Stage, t0: Instant| StageTiming {
            stage,
            millis: t0.elapsed().as_secs_f64() * 1e3,
        };

        // The heading stage: complete in the canonical frame, turn the answer back.
        let original = scan;
        let t0 = Instant::now();
        let turned = crate::heading::canonicalize(
            self.heading_models(),
            scan,
            self.heading,
            &self.heading_search,
        )?;
        if turned.is_some() {
            done(since(Stage::Heading, t0), &mut timings);
        }
        let scan = turned.as_ref().map_or(scan, |c| &c.scan);

        // The search classified the turned scan already (the same grid, the same plan):
        // its answer is the classify stage's, unless that averages over shifts.
        let t0 = Instant::now();
        let probs = match &turned {
            Some(c) if !self.class_tta => c.probabilities.clone(),
            _ if self.class_tta => self.classify_averaged(scan.sdf())?,
            _ => self.classify(scan.sdf())?.0,
        };
        done(since(Stage::Classify, t0), &mut timings);

        let t0 = Instant::now();
        let coarse_df = self.predict(scan.sdf(), &probs)?;
        done(since(Stage::Predict, t0), &mut timings);

        let mut neighbours = Vec::new();
        if self.database.is_some() {
            let t0 = Instant::now();
            let key = self.embed_complete(&coarse_df)?;
            neighbours = self.retrieve_filtered(&key, opts.k, &probs, self.retrieval)?;
            done(since(Stage::Retrieve, t0), &mut timings);
        }

        let (df, synth_timings, synth_observed) = self.synthesize_levels(
            &coarse_df,
            &neighbours,
            opts.resolution,
            Some(scan),
            &self.synthesis,
        )?;
        for t in synth_timings {
            done(t, &mut timings);
        }

        // The neighbours' meshes are made in the completion's frame (the heading stage
        // turns them back exactly).
        let t0 = Instant::now();
        let turned_frame = scan.frame().copied();
        if opts.include_neighbours
            && let Some(db) = &self.database
        {
            for n in &mut neighbours {
                let g = db.level(n.index, opts.resolution)?;
                n.mesh = Some(to_frame(
                    marching_cubes_in_frame(&g, ISO_LEVEL),
                    turned_frame.as_ref(),
                ));
            }
        }
        let mut mesh_ms = t0.elapsed().as_secs_f64() * 1e3;

        let best = crate::metrics::argmax(&probs).unwrap_or(0);
        let mut df = df;
        let mut coarse_df = coarse_df;
        // After a turn: the DFs turned back and held to the original observation, which
        // signs the answer in the scan's frame.
        let mut scan_observed = None;
        if let Some(c) = &turned {
            let t0 = Instant::now();
            let answer = crate::heading::TurnedAnswer {
                resolution: opts.resolution,
                df: &df,
                coarse_df: &mut coarse_df,
                neighbour_meshes: neighbours
                    .iter_mut()
                    .filter_map(|n| n.mesh.as_mut())
                    .collect(),
                observed: synth_observed.as_ref(),
            };
            let (back, observed) = crate::heading::restore(
                answer,
                original,
                &c.transform,
                self.synthesis.observed_tolerance,
            )?;
            df = back;
            scan_observed = Some(observed);
            done(since(Stage::HeadingRestore, t0), &mut timings);
        }

        // The answer's surface: the completed DF signed, meshed at its zero level, in
        // the scan's frame, with the synthesis's own observation of the level (the
        // original's, from the restore, after a turn).
        let t0 = Instant::now();
        let frame = original.frame().copied();
        let observed = match scan_observed.or(synth_observed.filter(|_| turned.is_none())) {
            Some(o) => o,
            None => observed_level(original, opts.resolution)?,
        };
        let signed = signed_field(&df, Some(&observed), &self.surface)?;
        let mesh = to_frame(signed.mesh(), frame.as_ref());
        let coarse_mesh = if opts.include_coarse {
            let observed = observed_level(original, COARSE_DIM)?;
            let coarse = signed_field(&coarse_df, Some(&observed), &self.surface)?;
            Some(to_frame(coarse.mesh(), frame.as_ref()))
        } else {
            None
        };
        let input_mesh = opts
            .include_input
            .then(|| to_frame(observed_surface(original.sdf()), frame.as_ref()));
        mesh_ms += t0.elapsed().as_secs_f64() * 1e3;
        done(
            StageTiming {
                stage: Stage::Mesh,
                millis: mesh_ms,
            },
            &mut timings,
        );
        let (df, sdf) = if opts.include_df {
            (Some(df), Some(signed.sdf))
        } else {
            (None, None)
        };

        let mut completion = Completion {
            resolution: opts.resolution,
            mesh,
            df,
            sdf,
            surface: signed.report,
            coarse_df,
            coarse_mesh,
            input_mesh,
            class_probabilities: self
                .classes
                .iter()
                .cloned()
                .zip(probs.iter().copied())
                .collect(),
            class: self.classes[best].clone(),
            neighbours,
            timings: Vec::new(),
            simplification: None,
        };
        let t0 = Instant::now();
        finish_meshes(&mut completion, simplification.as_ref())?;
        done(since(Stage::Optimize, t0), &mut timings);
        completion.timings = timings;
        Ok(completion)
    }
}

/// The last stage ([`Stage::Optimize`]): the final mesh simplified to `budget` when
/// there is one, and every returned mesh put in GPU order
/// ([`crate::mesh::simplify::optimize`]).
pub(super) fn finish_meshes(
    completion: &mut Completion,
    budget: Option<&Simplification>,
) -> Result<(), PipelineError> {
    use rayon::prelude::*;
    // The final mesh and the others at once (each ordered by pieces on all cores too).
    let extra = [&mut completion.coarse_mesh, &mut completion.input_mesh];
    let neighbours = completion.neighbours.iter_mut().map(|n| &mut n.mesh);
    let mut others: Vec<&mut Mesh> = extra.into_iter().chain(neighbours).flatten().collect();
    let (finished, ()) = rayon::join(
        || finish_mesh(&completion.mesh, budget),
        || others.par_iter_mut().for_each(|m| **m = optimize(m)),
    );
    let (mesh, report) = finished?;
    completion.mesh = mesh;
    completion.simplification = report;
    Ok(())
}

/// A final mesh as [`Stage::Optimize`] returns it: simplified to `budget` (with the
/// report) when there is one, else only put in GPU order.
pub fn finish_mesh(
    mesh: &Mesh,
    budget: Option<&Simplification>,
) -> Result<(Mesh, Option<SimplifyReport>), PipelineError> {
    match budget {
        Some(b) => {
            let (mesh, report) = crate::mesh::simplify::simplify(mesh, b)
                .map_err(|e| PipelineError::Internal(format!("simplifying the mesh: {e}")))?;
            Ok((mesh, Some(report)))
        }
        None => Ok((optimize(mesh), None)),
    }
}

/// Maps an object-frame mesh into world units (uniform scale: normals unchanged).
pub(super) fn to_frame(mut mesh: Mesh, frame: Option<&ObjectFrame>) -> Mesh {
    if let Some(f) = frame {
        for p in &mut mesh.positions {
            *p = f.to_world(*p);
        }
    }
    mesh
}
