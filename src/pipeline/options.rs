//! What a completion computes and returns ([`CompletionOptions`], checked by
//! `validate`) and which classes the retrieval may take neighbours from
//! ([`ClassFilter`]).

use super::*;
use crate::conventions::LEVELS;
use crate::mesh::simplify::{BudgetError, Simplification};

/// What to compute and return.
#[derive(Debug, Clone, PartialEq)]
pub struct CompletionOptions {
    /// Resolution of the final DF and mesh: 32 (EPN only), 64 or 128.
    pub resolution: usize,
    /// Also return the mesh of the coarse (32³) EPN result.
    pub include_coarse: bool,
    /// Also return the meshes of the retrieved neighbours (their ids always come back).
    pub include_neighbours: bool,
    /// Also return the observed surface of the input.
    pub include_input: bool,
    /// Also return the final unsigned DF and its signed field ([`Completion::df`],
    /// [`Completion::sdf`]; the paper's ℓ1, stage files, a re-mesh at another level):
    /// two 128³ grids (16 MiB) a wire answer does not carry.
    pub include_df: bool,
    /// Neighbours to retrieve (the paper uses 3).
    pub k: usize,
    /// Simplify the final mesh to at most this many triangles
    /// ([`crate::mesh::simplify`]; `MIN_TRIANGLES..=MAX_TRIANGLES` there). `None`: the
    /// marching-cubes mesh as it is (every returned mesh is put in GPU order either way).
    pub max_triangles: Option<usize>,
    /// The simplification's error bound, relative to the mesh's extent; only with
    /// `max_triangles`. Given, it wins over the budget (the answer may stay above it);
    /// `None`: `max_triangles` is a cap ([`crate::mesh::simplify::Simplification::cap`]).
    pub max_simplify_error: Option<f32>,
}

impl Default for CompletionOptions {
    fn default() -> Self {
        Self {
            resolution: 128,
            include_coarse: false,
            include_neighbours: false,
            include_input: false,
            include_df: false,
            k: 3,
            max_triangles: None,
            max_simplify_error: None,
        }
    }
}

/// The retrieval's class filter unless a completer is given another: `predicted` and
/// `mass:0.8` measured alike on the validation split and better than `any` (the table in
/// [`crate::synthesis`]); the mass rule also admits a close second class.
pub const DEFAULT_CLASS_FILTER: ClassFilter = ClassFilter::Mass(0.8);

/// Largest `k` a request may ask for.
pub const MAX_K: usize = 10;

impl CompletionOptions {
    /// Checks the options; the message names the field.
    pub fn validate(&self) -> Result<(), PipelineError> {
        if !LEVELS.contains(&self.resolution) {
            return Err(PipelineError::InvalidInput(format!(
                "resolution: must be one of {LEVELS:?}, got {}",
                self.resolution
            )));
        }
        if self.k == 0 || self.k > MAX_K {
            return Err(PipelineError::InvalidInput(format!(
                "k: must be between 1 and {MAX_K}, got {}",
                self.k
            )));
        }
        self.simplification()?;
        Ok(())
    }

    /// The checked simplification budget of the final mesh, if one was asked for.
    pub fn simplification(&self) -> Result<Option<Simplification>, PipelineError> {
        let Some(max_triangles) = self.max_triangles else {
            if let Some(e) = self.max_simplify_error {
                return Err(PipelineError::InvalidInput(format!(
                    "max_simplify_error: only applies with max_triangles, got {e} without it"
                )));
            }
            return Ok(None);
        };
        // A bound the caller set wins over the budget; without one the budget is a cap.
        match self.max_simplify_error {
            Some(max_error) => Simplification::new(max_triangles, max_error),
            None => Simplification::cap(max_triangles),
        }
        .map(Some)
        .map_err(|e| {
            let field = match e {
                BudgetError::MaxTriangles(_) => "max_triangles",
                BudgetError::MaxError(_) => "max_simplify_error",
            };
            PipelineError::InvalidInput(format!("{field}: {e}"))
        })
    }
}

/// Which database classes the neighbours may come from (docs/design.md §5a: "neighbours
/// come from the predicted class").
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClassFilter {
    /// The nearest shapes of any class (the paper's retrieval).
    Any,
    /// Only shapes of the most probable class.
    Predicted,
    /// Only shapes of the most probable classes that together hold at least this share
    /// of the probability (in `(0, 1]`).
    Mass(f32),
}

impl ClassFilter {
    /// The class indices allowed for these class probabilities (all of them for
    /// [`ClassFilter::Any`]).
    pub fn allowed(&self, probs: &[f32]) -> Vec<usize> {
        let mut order: Vec<usize> = (0..probs.len()).collect();
        order.sort_by(|&a, &b| probs[b].total_cmp(&probs[a]).then(a.cmp(&b)));
        match *self {
            ClassFilter::Any => (0..probs.len()).collect(),
            ClassFilter::Predicted => order.into_iter().take(1).collect(),
            ClassFilter::Mass(m) => {
                let mut sum = 0.0;
                let mut out = Vec::new();
                for c in order {
                    out.push(c);
                    sum += probs[c];
                    if sum >= m {
                        break;
                    }
                }
                out
            }
        }
    }
}

impl std::str::FromStr for ClassFilter {
    type Err = String;

    /// `any`, `predicted` or `mass:P` (e.g. `mass:0.8`).
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "any" => Ok(ClassFilter::Any),
            "predicted" => Ok(ClassFilter::Predicted),
            _ => match s.strip_prefix("mass:").map(str::parse::<f32>) {
                Some(Ok(m)) if m > 0.0 && m <= 1.0 => Ok(ClassFilter::Mass(m)),
                _ => Err(format!(
                    "retrieval class filter: expected any, predicted or mass:P with P in (0, 1], got {s:?}"
                )),
            },
        }
    }
}
