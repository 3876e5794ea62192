//! PSD options shared by every command that takes a size distribution: the library's
//! [`cempack::pipeline::PsdOptions`].

pub type PsdArgs = cempack::pipeline::PsdOptions;
