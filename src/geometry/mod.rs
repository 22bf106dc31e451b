//! Geometry on triangle meshes in the object frame (see [`crate::conventions`]).
//!
//! * [`distance`]: exact point–triangle distances and the exact truncated unsigned
//!   distance field of a mesh on the grid of any pyramid level (its per-plane sweep in
//!   `sweep.rs`, its point–triangle kernel in `triangle.rs`).

pub mod distance;
mod sweep;
#[cfg(test)]
mod tests;
mod triangle;

pub use distance::{
    ExactDfError, MAX_DF_DIM, exact_df, exact_df_levels, point_triangle_distance_sq,
};
