//! Writes docs/figures/contact_laws.svg: the LJ force P(r) and the pseudo-normal force
//! P_m(r) of SPEC 5 (paper Fig. 3b, c), in nN against the wall distance in nm.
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
            },
            Series {
                label: "P_m(r)".into(),
                points: rs
                    .iter()
                    .map(|&r| (nm(r), law.pseudo_normal(r) * 1e-3))
                    .collect(),
                style: Style::Dashed,
            },
        ],
    };
    std::fs::create_dir_all("docs/figures")?;
    std::fs::write("docs/figures/contact_laws.svg", p.render())?;
    println!("docs/figures/contact_laws.svg");
    Ok(())
}
