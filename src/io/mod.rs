//! Readers and writers, one module per file format. Each module's doc describes its
//! format; the full specification is in `formats/<name>.md`.

pub mod atomic;
pub mod correlation;
pub mod legacy_vtk;
pub mod npy;
pub mod output_set;
pub mod particles;
pub mod pfc;
pub mod psd_table;
pub mod raw_mhd;
pub mod text;
pub mod tiff;
pub mod vcctl;
pub mod vti;
pub mod vtk_xml;
pub mod vtp;
