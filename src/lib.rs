//! turfsim: nano-scale mechanics of carbon-nanotube turfs (Torabi, Radhakrishnan and
//! Mesarovic), as inextensible elastica finite elements with van der Waals contact and
//! friction, run as checkpointable research campaigns.
//!
//! Physics modules (`model`, `integrate`, `validate`, and later `contact`, `turf`, `sim`,
//! `analysis`) never import storage or command-line code; `io` and `campaign` sit on top.
#![warn(missing_docs)]

pub mod cli;
pub mod integrate;
pub mod model;
pub mod sim;
pub mod validate;
