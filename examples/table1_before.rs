//! Paper Table 1 "(before)": mean curvature of generated (unrelaxed) turfs, 50 tubes,
//! seeds given on the command line (default 1 2), printed as Markdown.
//!
//! `cargo run --release --example table1_before [-- SEED ...] [--vertical]`

use turfsim::model::ModelParams;
use turfsim::turf::{BaseTangent, TurfSpec};
use turfsim::validate::table1::{TABLE1_TUBES, table1_markdown, table1_with};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut seeds: Vec<u64> = args.iter().filter_map(|a| a.parse().ok()).collect();
    if seeds.is_empty() {
        seeds = vec![1, 2];
    }
    let mut spec = TurfSpec::new(TABLE1_TUBES, 50.0, 1.0, 0);
    if args.iter().any(|a| a == "--vertical") {
        spec.base_tangent = BaseTangent::Vertical;
    }
    let t0 = std::time::Instant::now();
    let rows = table1_with(&spec, &ModelParams::default(), &seeds).expect("generation failed");
    println!(
        "base tangent {:?}, seeds {:?}, {} tubes, w = {} um\n",
        spec.base_tangent, seeds, TABLE1_TUBES, spec.walk_step_um
    );
    print!("{}", table1_markdown(&rows));
    eprintln!("elapsed {:.1} s", t0.elapsed().as_secs_f64());
}
