//! The one integration-test binary. Each module covers one area.

mod analysis;
mod bad_input;
mod batch;
mod calibrate;
mod cell;
mod cemhyd3d;
mod clinker;
mod common;
mod export;
mod fuzz;
mod generate;
mod layout;
mod mix;
mod pack;
mod pack_method;
mod periodicity;
mod psd;
mod render;
mod robust;
mod shape;
mod shape_engine;
mod spheres;
mod vcctl;
