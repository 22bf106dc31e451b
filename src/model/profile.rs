//! Where a model's plan spends its time: every node of the optimized plan timed on its
//! own over a number of runs (`shapecomplete bench-models --profile`). The plan is the
//! one the service runs; only the evaluation of each node is wrapped in a clock.

use std::sync::Arc;
use std::time::Instant;

use tract_onnx::prelude::*;
use tract_onnx::tract_core;

use super::{ClassifierModel, EpnModel, INPUT_SHAPE, ModelError, check_input, tensors, tract_err};

/// One node of a plan and the time it took.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NodeTime {
    /// The node's name in the plan (the ONNX node's name, or tract's for a node its
    /// optimisation made).
    pub node: String,
    /// The operator tract runs for it (e.g. `Conv`, `DeconvSum`, `OptMatMul`).
    pub op: String,
    /// Median time of the node over the runs, milliseconds.
    pub median_ms: f64,
}

/// A plan's profile: its nodes, slowest first, and the median total of the runs.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Profile {
    /// Profiled runs.
    pub runs: usize,
    /// Median of the summed node times of a run, milliseconds.
    pub total_ms: f64,
    /// The nodes that ran, slowest first.
    pub nodes: Vec<NodeTime>,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

fn profile_plan(
    plan: &Arc<TypedRunnableModel>,
    inputs: TVec<TValue>,
    runs: usize,
) -> Result<Profile, ModelError> {
    if runs == 0 {
        return Err(ModelError::Tract("a profile needs at least one run".into()));
    }
    let nodes = plan.model().nodes();
    let mut times: Vec<Vec<f64>> = vec![Vec::with_capacity(runs); nodes.len()];
    let mut totals = Vec::with_capacity(runs);
    let mut state = plan.spawn().map_err(tract_err)?;
    for _ in 0..runs {
        let mut total = 0.0;
        state
            .run_plan_with_eval(inputs.clone(), |ctx, op_state, node, input| {
                let t = Instant::now();
                let out = tract_core::plan::eval(ctx, op_state, node, input);
                let ms = t.elapsed().as_secs_f64() * 1e3;
                times[node.id].push(ms);
                total += ms;
                out
            })
            .map_err(tract_err)?;
        totals.push(total);
    }
    let mut out: Vec<NodeTime> = nodes
        .iter()
        .zip(times.iter_mut())
        .filter(|(_, t)| !t.is_empty())
        .map(|(n, t)| NodeTime {
            node: n.name.clone(),
            op: n.op().name().to_string(),
            median_ms: median(t),
        })
        .collect();
    out.sort_by(|a, b| b.median_ms.total_cmp(&a.median_ms));
    Ok(Profile {
        runs,
        total_ms: median(&mut totals),
        nodes: out,
    })
}

impl EpnModel {
    /// Profiles the plan on one encoded input and class vector (checked as
    /// [`predict_log`](Self::predict_log) checks them) over `runs` runs.
    pub fn profile(
        &self,
        input: &[f32],
        class_probs: &[f32],
        runs: usize,
    ) -> Result<Profile, ModelError> {
        profile_plan(&self.plan, self.input_tensors(input, class_probs)?, runs)
    }
}

impl ClassifierModel {
    /// Profiles the plan on one encoded input over `runs` runs.
    pub fn profile(&self, input: &[f32], runs: usize) -> Result<Profile, ModelError> {
        check_input(input)?;
        profile_plan(&self.plan, tensors(&[(&INPUT_SHAPE, input)])?, runs)
    }
}
