//! Storage and output: figures (and, from the io branch, HDF5 scenes and checkpoints).

pub mod svg;
