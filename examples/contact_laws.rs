//! Writes docs/figures/contact_laws.svg: the LJ force P(r) and the pseudo-normal force
//! P_m(r) of SPEC 5 (paper Fig. 3b, c), in nN against the wall distance in nm.
//! Also prints the constants and the P, P_m table of docs/contact.md.
//! Run: `cargo run --release --example contact_laws`.
use turfsim::contact::law::LjLaw;
use turfsim::io::svg::{Plot, Series, Style};
use turfsim::model::ModelParams;

fn main() -> std::io::Result<()> {
    let law = LjLaw::new(&ModelParams::default());
    let rs: Vec<f64> = (0..=400)
        .map(|k| 1.25e-3 + k as f64 * (2.8e-3 - 1.25e-3) / 400.0)
        .collect();
    let nm = |r: f64| r * 1e3;
    let p = Plot {
        title: "LJ force P(r) and pseudo-normal force P_m(r) (Fig. 3)".into(),
        xlabel: "wall distance r (nm)".into(),
        ylabel: "force (nN), P > 0 attracts".into(),
        series: vec![
            Series {
                label: "P(r), cut at r2".into(),
                points: rs
                    .iter()
                    .map(|&r| (nm(r), law.eval(r).force * 1e-3))
                    .collect(),
                style: Style::Line,
                ..Default::default()
            },
            Series {
                label: "P_m(r)".into(),
                points: rs
                    .iter()
                    .map(|&r| (nm(r), law.pseudo_normal(r) * 1e-3))
                    .collect(),
                style: Style::Dashed,
                ..Default::default()
            },
        ],
        ..Default::default()
    };
    std::fs::create_dir_all("docs/figures")?;
    std::fs::write("docs/figures/contact_laws.svg", p.render())?;
    println!("docs/figures/contact_laws.svg");
    let node_mass = ModelParams::default().mass_per_length_fg_per_um * 0.1;
    let dt = ModelParams::default().time_step_us;
    println!(
        "r_min = {:.4} nm: P(r_min) = {:.4e} pN, P'(r_min) = {:.4e} pN/um, omega dt = {:.2} \
         (100 nm node, dt = {dt:e} us)",
        nm(law.r_min),
        law.eval(law.r_min).force,
        law.raw_slope(law.r_min),
        (law.raw_slope(law.r_min) / node_mass).sqrt() * dt
    );
    println!("| r (nm) | P(r) (pN) | P_m(r) (pN) |\n|---|---|---|");
    let named = [
        (-0.005e-3, ""),
        (0.0, ""),
        (0.5e-3, ""),
        (1.0e-3, ""),
        (law.r_min, " = r_min"),
        (1.2e-3, ""),
        (law.r_eq(), " = r_eq"),
        (1.4e-3, ""),
        (law.r0, " = r0"),
        (1.5e-3, ""),
        (law.r1, " = r1"),
        (1.8e-3, ""),
        (2.0e-3, ""),
        (2.3e-3, ""),
        (law.r2 * (1.0 - 4e-5), ""),
        (law.r2, " = r2"),
    ];
    for (r, name) in named {
        if name.is_empty() && r == law.r_min {
            continue; // printed once, as r_min
        }
        let e = law.eval(r);
        let branch = if r < law.r_min {
            " (linear branch)"
        } else {
            ""
        };
        println!(
            "| {:.4}{name} | {:.5e}{branch} | {:.0} |",
            nm(r),
            e.force,
            law.pseudo_normal(r)
        );
    }
    Ok(())
}
