//! Studies made of many jobs: [`batch`] runs a plan of generation or packing jobs
//! (resumable, sliceable for job arrays) and writes their manifest.

pub mod batch;
