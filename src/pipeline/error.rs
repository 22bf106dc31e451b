//! The pipeline's one error type: [`PipelineError`].

use crate::database::DatabaseError;
use crate::model::ModelError;
use crate::synthesis::SynthesisError;

/// Errors of a completion. [`PipelineError::InvalidInput`] is the caller's fault (a 4xx
/// on the wire); everything else is the service's.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The request is malformed: the message names what is wrong.
    #[error("{0}")]
    InvalidInput(String),
    /// A model failed to load or run.
    #[error("model: {0}")]
    Model(#[from] ModelError),
    /// The shape database failed to open or read.
    #[error("database: {0}")]
    Database(#[from] DatabaseError),
    /// The synthesis failed.
    #[error("synthesis: {0}")]
    Synthesis(#[from] SynthesisError),
    /// Anything else that went wrong inside the pipeline.
    #[error("{0}")]
    Internal(String),
}

impl From<crate::observation::ObservationError> for PipelineError {
    /// A malformed scan is the caller's fault; a level the observation cannot give is
    /// the pipeline's.
    fn from(e: crate::observation::ObservationError) -> Self {
        match e {
            crate::observation::ObservationError::Invalid(m) => PipelineError::InvalidInput(m),
            other => PipelineError::Internal(other.to_string()),
        }
    }
}

impl From<crate::heading::HeadingError> for PipelineError {
    fn from(e: crate::heading::HeadingError) -> Self {
        use crate::heading::HeadingError as H;
        match e {
            H::InvalidInput(m) => PipelineError::InvalidInput(m),
            H::Model(m) => PipelineError::Model(m),
            H::Observation(o) => o.into(),
            H::Internal(m) => PipelineError::Internal(m),
        }
    }
}

impl From<crate::surface::SurfaceError> for PipelineError {
    /// The pipeline hands the surface stage DFs and observations of its own making: a
    /// mismatch is the pipeline's fault.
    fn from(e: crate::surface::SurfaceError) -> Self {
        PipelineError::Internal(format!("surface: {e}"))
    }
}
