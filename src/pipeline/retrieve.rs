//! Stage 3, retrieval: the embedding of the coarse prediction and its k nearest
//! database shapes among the classes the [`ClassFilter`] allows.

use super::*;
use crate::grid::Grid;

impl Completer {
    /// The retrieval key of a complete 32³ DF: the classifier's embedding of it.
    pub fn embed_complete(&self, df: &Grid<f32>) -> Result<Vec<f32>, PipelineError> {
        Ok(self.classifier.classify(df, true)?.1)
    }

    /// Stage 3: the `k` database shapes nearest to an embedding (meshes not filled in),
    /// of any class.
    pub fn retrieve(&self, embedding: &[f32], k: usize) -> Result<Vec<Neighbour>, PipelineError> {
        self.retrieve_filtered(embedding, k, &[], ClassFilter::Any)
    }

    /// Stage 3 with the class filter: the `k` nearest shapes among the classes `filter`
    /// allows for `class_probs` (the classifier's class order). When the database holds
    /// fewer than `k` shapes of those classes, the nearest of the others fill up.
    pub fn retrieve_filtered(
        &self,
        embedding: &[f32],
        k: usize,
        class_probs: &[f32],
        filter: ClassFilter,
    ) -> Result<Vec<Neighbour>, PipelineError> {
        let db = self.require_database()?;
        let hits = if filter == ClassFilter::Any || class_probs.len() != self.classes.len() {
            db.nearest(embedding, k)?
        } else {
            let allowed: Vec<&str> = filter
                .allowed(class_probs)
                .into_iter()
                .map(|c| self.classes[c].as_str())
                .collect();
            let all = db.nearest(embedding, db.len())?;
            let (mut keep, rest): (Vec<_>, Vec<_>) = all.into_iter().partition(|h| {
                db.entry(h.index)
                    .is_some_and(|e| allowed.contains(&e.class.as_str()))
            });
            keep.truncate(k);
            let missing = k.saturating_sub(keep.len());
            keep.extend(rest.into_iter().take(missing));
            keep
        };
        hits.into_iter()
            .map(|h| {
                let e = db.entry(h.index).ok_or_else(|| {
                    PipelineError::Internal(format!("database hit {} out of range", h.index))
                })?;
                Ok(Neighbour {
                    index: h.index,
                    id: e.id.clone(),
                    class: e.class.clone(),
                    distance: h.distance,
                    mesh: None,
                })
            })
            .collect()
    }
}
