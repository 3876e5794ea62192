//! The one integration-test binary. Each module covers one area.

mod clinker;
mod common;
mod render;
mod spheres;
