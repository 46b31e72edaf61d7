//! The walking experiment and the physics simulator service (issue 3).

pub mod stride;
pub mod walk;

#[cfg(feature = "service")]
pub mod service;
