pub mod error;
pub mod fluid;
pub mod scene;
