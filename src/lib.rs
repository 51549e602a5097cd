//! turfsim: nano-scale mechanics of carbon-nanotube turfs (Torabi, Radhakrishnan and
//! Mesarovic), as inextensible elastica finite elements with van der Waals contact and
//! friction, run as checkpointable research campaigns.
//!
//! Physics modules (`model`, `numerics`, `detmath`, `integrate`, `contact`, `turf`, `sim`, `analysis`,
//! `validate`) never import storage or command-line code; `io`, `campaign`, `report` (what
//! a campaign's finished jobs give: tables, fits, figures) and `cli` sit on top.
#![warn(missing_docs)]
// Index loops mirror the element equations (a, b over shape functions, m over multiplier
// nodes) and read better than iterator chains; `!(x <= tol)` is deliberate: it is true for NaN.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

/// `println!` that never panics: a failed write to standard output (`> /dev/full`) is
/// remembered by [`io::stdout`] and the command ends with an error instead.
macro_rules! outln {
    () => {
        $crate::io::stdout::write(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::io::stdout::write(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` that never panics (see [`outln!`]).
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::io::stdout::write(format_args!($($arg)*))
    };
}

pub mod analysis;
pub mod campaign;
pub mod cli;
pub mod contact;
pub mod detmath;
pub mod integrate;
pub mod io;
pub mod model;
pub mod numerics;
pub mod report;
pub mod sim;
pub mod turf;
pub mod validate;
