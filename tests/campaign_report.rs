//! The whole pipeline with the real physics on tiny turfs: plan, run, report; the report is
//! byte-identical when made twice, and names every job and its result hashes.

use std::collections::BTreeMap;
use std::path::Path;

mod common;
use common::{PhysicsCampaign, turfsim_physics};

fn campaign() -> String {
    PhysicsCampaign {
        name: "tiny",
        densities: "[50, 100]",
        relax_time_us: "0.002",
        compress_speed: Some("3.0"),
        every_steps: 2000,
        wants: r#"["table1", "fit18", "sigma_b"]"#,
    }
    .toml()
}

fn read_dir(p: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(p)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

/// Plan and run the campaign `file` in `dir` (2 workers), report it twice (into `a` and
/// `b`), and check the two reports are byte-identical; returns the first one's files.
fn run_and_report_twice(dir: &Path, file: &str) -> BTreeMap<String, Vec<u8>> {
    turfsim_physics(dir, &["campaign", "plan", file]);
    turfsim_physics(dir, &["campaign", "run", file, "--workers", "2"]);
    turfsim_physics(dir, &["campaign", "report", file, "--out", "a"]);
    turfsim_physics(dir, &["campaign", "report", file, "--out", "b"]);
    let a = read_dir(&dir.join("a"));
    assert_eq!(
        a,
        read_dir(&dir.join("b")),
        "two reports of the same ledger differ"
    );
    a
}

#[test]
fn physics_campaign_runs_and_its_report_is_byte_identical_twice() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), campaign()).unwrap();
    let a = run_and_report_twice(dir.path(), "tiny.toml");
    let status = turfsim_physics(dir.path(), &["campaign", "status", "tiny.toml", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&status).unwrap();
    assert_eq!(v["jobs"]["done"], 2, "{status}");
    let md = String::from_utf8(a["report.md"].clone()).unwrap();
    for needle in [
        "campaign hash",
        "code version",
        "Table 1",
        "Fits of eq. (18)",
        "sigma_b",
        "compress: `",
    ] {
        assert!(md.contains(needle), "report lacks {needle:?}:\n{md}");
    }
    for f in [
        "table1.csv",
        "jobs.csv",
        "fits.csv",
        "fig_stress_strain.svg",
    ] {
        assert!(a.contains_key(f), "missing {f}");
    }
    figures_carry_units_and_the_papers_values(&a);
    every_csv_row_has_its_headers_columns(&a);
    report_html_is_the_markdown_with_its_figures_inline(&a);
    e_of_the_mean_curve_is_the_mean_of_per_job_e(&a);
    lambda_and_local_strain_are_reported(&a);
    // Fig. 9a per cone angle: its table row and its fits.csv rows.
    let md = String::from_utf8(a["report.md"].clone()).unwrap();
    assert!(md.contains("### Fig. 9a tested"), "{md}");
    assert!(md.contains("\n| pi/3 | 2 | "), "{md}");
    let fits = String::from_utf8(a["fits.csv"].clone()).unwrap();
    for row in [
        "\"sigma_b (MPa) = a + b l, alpha = pi/3\"",
        "\"ln sigma_b (MPa) = ln c + p ln l, alpha = pi/3\"",
    ] {
        assert!(fits.contains(row), "{fits}");
    }
    // Every job id of the ledger is in the header.
    let db = dir.path().join("runs/tiny/ledger.sqlite");
    let store = turfsim::campaign::Store::open_existing(&db).unwrap();
    for j in store.campaign_jobs("tiny").unwrap() {
        assert!(md.contains(&j.id), "job {} not in the report", j.id);
        assert!(j.final_hash.is_some(), "job {} has no final hash", j.id);
    }
    // The observables recorded with each job (what an [ensemble] decides on) are the
    // report's own numbers for that job (the same measurement, on the final state).
    drop(store);
    let conn = rusqlite::Connection::open(&db).unwrap();
    let csv = String::from_utf8(a["compression_jobs.csv"].clone()).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let mut compared = 0;
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let job = cells[col("job")];
        for (obs, column) in [
            ("modulus", "E_MPa"),
            ("first_peak", "peak_stress_MPa"),
            ("sigma_b", "sigma_b_MPa"),
            ("wavelength", "lambda_mean_um"),
        ] {
            let recorded: Option<f64> = conn
                .query_row(
                    "SELECT value FROM job_observables WHERE job_id = ?1 AND name = ?2",
                    [job, obs],
                    |r| r.get(0),
                )
                .unwrap();
            let reported: f64 = cells[col(column)].parse().unwrap_or(f64::NAN);
            match recorded {
                None => assert!(
                    reported.is_nan(),
                    "{job} {obs}: none recorded, {reported} reported"
                ),
                Some(v) => {
                    // The CSV prints 7 significant digits.
                    assert!(
                        (v - reported).abs() <= 1e-6 * v.abs().max(1e-30),
                        "{job} {obs}: recorded {v}, reported {reported}"
                    );
                }
            }
            compared += 1;
        }
    }
    assert_eq!(compared, 2 * 4, "two jobs, four observables each");
}

/// Issue 27 items 3 and 8: the lambda and buckling sections, their CSVs (the local strain
/// of every band of every snapshot of both jobs), the heat maps per job and per grid
/// point, and (19) fitted to each lambda in `fits.csv`.
fn lambda_and_local_strain_are_reported(files: &BTreeMap<String, Vec<u8>>) {
    let md = String::from_utf8(files["report.md"].clone()).unwrap();
    for needle in [
        "### lambda about buckling",
        "### Where the turf buckles",
        "first minimum, relaxed turf",
        "vertical tangent at strain 0.1",
    ] {
        assert!(md.contains(needle), "report lacks {needle:?}");
    }
    for f in ["lambda_jobs.csv", "local_strain.csv", "buckling_jobs.csv"] {
        assert!(files.contains_key(f), "missing {f}");
    }
    let csv = String::from_utf8(files["local_strain.csv"].clone()).unwrap();
    let jobs: std::collections::BTreeSet<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(jobs.len(), 2, "{csv}");
    let heat_maps = files
        .keys()
        .filter(|k| k.starts_with("fig_local_strain_"))
        .count();
    // Two jobs and two grid points.
    assert_eq!(heat_maps, 4, "{:?}", files.keys().collect::<Vec<_>>());
    assert!(
        files
            .keys()
            .any(|k| k.starts_with("fig_turf_local_strain_"))
    );
    let fits = String::from_utf8(files["fits.csv"].clone()).unwrap();
    assert!(
        fits.contains("\"lambda sqrt(l) = a + b gamma / K, lambda first minimum, relaxed turf\""),
        "{fits}"
    );
}

/// The report's "E of the ensemble-mean curve" table: E of the mean curve (a slope of the
/// averaged curves) equals the mean of per-job E (an average of slopes) at every point, and
/// `ensemble_curves.csv` has its columns with units.
fn e_of_the_mean_curve_is_the_mean_of_per_job_e(files: &BTreeMap<String, Vec<u8>>) {
    let md = String::from_utf8(files["report.md"].clone()).unwrap();
    let section = md
        .split("### E of the ensemble-mean curve")
        .nth(1)
        .expect("the section")
        .split("\n### ")
        .next()
        .unwrap();
    let mut rows = 0;
    for line in section.lines().filter(|l| l.starts_with("| rho_S")) {
        let cells: Vec<&str> = line.split(" | ").collect();
        let lead = |c: &str| c.split_whitespace().next().unwrap().to_string();
        let (of_mean, per_job) = (lead(cells[1]), lead(cells[2]));
        // Both printed with 2 decimals ("-" where no E is defined).
        assert_eq!(of_mean, per_job, "{line}");
        rows += 1;
    }
    assert_eq!(rows, 2, "{section}");
    let csv = String::from_utf8(files["ensemble_curves.csv"].clone()).unwrap();
    assert!(csv.starts_with(
        "rho_s_per_um2,alpha_deg,strain,stress_mean_MPa,stress_lo95_MPa,stress_hi95_MPa,n,stress_per_l_mean_MPa_um2,"
    ));
    assert!(csv.lines().count() > 10, "{csv}");
}

/// The cells of one CSV line (a quoted cell may hold commas).
fn csv_cells(line: &str) -> usize {
    let (mut n, mut quoted) = (1, false);
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => n += 1,
            _ => {}
        }
    }
    n
}

/// Every row of every CSV of a report has as many cells as its header (rows of different
/// kinds share `fits.csv`).
fn every_csv_row_has_its_headers_columns(files: &BTreeMap<String, Vec<u8>>) {
    for (name, bytes) in files.iter().filter(|(n, _)| n.ends_with(".csv")) {
        let text = String::from_utf8(bytes.clone()).unwrap();
        let mut lines = text.lines();
        let head = csv_cells(lines.next().unwrap());
        for (i, line) in lines.enumerate() {
            assert_eq!(csv_cells(line), head, "{name} line {}: {line}", i + 2);
        }
    }
}

/// A campaign with `[[variant]]` tables, real physics: the main tables are the reference's,
/// a Variants section and its CSVs list every variant at every point, every job is in the
/// header, and the report is byte-identical when made twice.
#[test]
fn a_variants_report_has_every_variant_and_is_byte_identical_twice() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = PhysicsCampaign {
        name: "var",
        densities: "[50, 100]",
        relax_time_us: "0.002",
        compress_speed: None,
        every_steps: 2000,
        wants: r#"["table1", "fit18"]"#,
    }
    .toml();
    text.push_str(
        "\n[[variant]]\nname = \"reference\"\n\n[[variant]]\nname = \"no_friction\"\n\
         model = { friction_mu = 0.0 }\n\n[[variant]]\nname = \"cone\"\n\
         turf = { walk_angles = \"uniform_cone\" }\n",
    );
    std::fs::write(dir.path().join("var.toml"), &text).unwrap();
    let a = run_and_report_twice(dir.path(), "var.toml");
    let md = String::from_utf8(a["report.md"].clone()).unwrap();
    assert!(
        md.contains("## Variants: relaxed turfs against the reference \"reference\""),
        "{md}"
    );
    for v in ["no_friction", "cone"] {
        assert!(md.contains(&format!("| {v} |")), "no row for {v}:\n{md}");
    }
    // variants.csv: one row per point and variant (2 densities x 3 variants).
    let csv = String::from_utf8(a["variants.csv"].clone()).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 2 * 3, "{csv}");
    for v in ["reference", "no_friction", "cone"] {
        assert_eq!(
            rows.iter()
                .filter(|r| r.split(',').nth(2) == Some(v))
                .count(),
            2,
            "{v}: {csv}"
        );
    }
    assert!(a.contains_key("variants_fit18.csv"));
    // Table 1 holds the reference's two points only.
    let t1 = String::from_utf8(a["table1.csv"].clone()).unwrap();
    assert_eq!(t1.lines().count(), 1 + 2, "{t1}");
    let db = dir.path().join("runs/var/ledger.sqlite");
    let store = turfsim::campaign::Store::open_existing(&db).unwrap();
    let jobs = store.campaign_jobs("var").unwrap();
    assert_eq!(jobs.len(), 6);
    for j in &jobs {
        assert!(md.contains(&j.id), "job {} not in the report", j.id);
    }
    drop(store);

    // The same file without variants, planned into the same ledger, shares the reference's
    // jobs (nothing to run) and reports them as a plain campaign; FILE says which to report.
    let plain =
        text[..text.find("[[variant]]").unwrap()].replace("name = \"var\"", "name = \"plain\"");
    std::fs::write(dir.path().join("plain.toml"), &plain).unwrap();
    let db_arg = ["--db", db.to_str().unwrap()];
    let with_db = |args: &[&str]| -> String {
        let mut v = args.to_vec();
        v.extend(db_arg);
        turfsim_physics(dir.path(), &v)
    };
    let planned = with_db(&["campaign", "plan", "plain.toml"]);
    assert!(!planned.contains("new "), "{planned}");
    with_db(&["campaign", "run", "plain.toml"]);
    with_db(&["campaign", "report", "plain.toml", "--out", "p"]);
    with_db(&["campaign", "report", "var.toml", "--out", "a2"]);
    assert_eq!(
        a,
        read_dir(&dir.path().join("a2")),
        "the variants report is unchanged"
    );
    let p = read_dir(&dir.path().join("p"));
    let pmd = String::from_utf8(p["report.md"].clone()).unwrap();
    assert!(!pmd.contains("## Variants"), "{pmd}");
    assert!(!p.contains_key("variants.csv"));
    assert_eq!(p["table1.csv"], a["table1.csv"], "the reference's Table 1");
    for j in jobs.iter().filter(|j| j.params.variant == "reference") {
        assert!(pmd.contains(&j.id), "job {} not in the plain report", j.id);
    }
    // Without FILE, a ledger of two campaigns is ambiguous.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .current_dir(dir.path())
        .args(["campaign", "report"])
        .args(db_arg)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("several campaigns (plain, var)"), "{err}");
}

/// Issue 29 item 7: `report.html` is `report.md` as one self-contained page. It parses
/// without errors; it has report.md's headings in order, then "Figures" with one heading per
/// SVG file; each pipe table of report.md is a <table> with as many rows; every SVG file is
/// inline exactly once (its text as in the file); nothing points outside the page; the
/// header's lines (campaign hash, code and model version, analysis version) are there.
fn report_html_is_the_markdown_with_its_figures_inline(files: &BTreeMap<String, Vec<u8>>) {
    use scraper::{Html, Selector};
    let md = String::from_utf8(files["report.md"].clone()).unwrap();
    let page = String::from_utf8(files["report.html"].clone()).unwrap();
    assert!(md.contains("\n- [report.html](report.html)\n"), "{md}");
    let doc = Html::parse_document(&page);
    assert!(doc.errors.is_empty(), "{:?}", doc.errors);
    let sel = |s: &str| Selector::parse(s).unwrap();
    fn text(e: scraper::ElementRef) -> String {
        e.text().collect()
    }
    // The Markdown's headings and pipe tables (it has no code blocks).
    assert!(!md.contains("```"));
    let md_headings: Vec<String> = md
        .lines()
        .filter(|l| l.starts_with('#'))
        .map(|l| l.trim_start_matches('#').trim().replace('`', ""))
        .collect();
    let mut md_tables: Vec<usize> = Vec::new();
    let mut in_table = false;
    for l in md.lines() {
        match (l.starts_with('|'), in_table) {
            (true, true) => *md_tables.last_mut().unwrap() += 1,
            (true, false) => md_tables.push(0), // the delimiter row is no row
            _ => {}
        }
        in_table = l.starts_with('|');
    }
    assert!(md_tables.len() >= 10, "{md_tables:?}");
    let headings: Vec<String> = doc
        .select(&sel("h1, h2, h3, h4, h5, h6"))
        .map(text)
        .collect();
    let svgs: Vec<String> = files
        .keys()
        .filter(|n| n.ends_with(".svg"))
        .cloned()
        .collect();
    assert!(svgs.len() >= 10, "{svgs:?}");
    let (ours, figures) = headings.split_at(md_headings.len());
    assert_eq!(ours, md_headings.as_slice());
    assert_eq!(figures[0], "Figures");
    assert_eq!(&figures[1..], svgs.as_slice());
    let tables: Vec<usize> = doc
        .select(&sel("table"))
        .map(|t| t.select(&sel("tr")).count())
        .collect();
    assert_eq!(tables, md_tables);
    // Every SVG inline once, in its own figure, with the file's text.
    assert_eq!(doc.select(&sel("svg")).count(), svgs.len());
    for name in &svgs {
        let figure = sel(&format!("figure[id=\"fig-{name}\"]"));
        let figs: Vec<_> = doc.select(&figure).collect();
        assert_eq!(figs.len(), 1, "{name}");
        let inline: Vec<_> = figs[0].select(&sel("svg")).collect();
        assert_eq!(inline.len(), 1, "{name}");
        let file = Html::parse_fragment(std::str::from_utf8(&files[name]).unwrap());
        let svg = file.select(&sel("svg")).next().unwrap();
        assert_eq!(text(inline[0]), text(svg), "{name}");
        assert_eq!(
            inline[0].descendants().count(),
            svg.descendants().count(),
            "{name}"
        );
    }
    // Nothing outside the page: no element that loads or links anything but an anchor of
    // the page (the figures' clip paths included), no url() but those.
    for tag in [
        "script", "link", "img", "iframe", "object", "embed", "image", "use",
    ] {
        assert_eq!(doc.select(&sel(tag)).count(), 0, "<{tag}>");
    }
    let ids: Vec<&str> = doc
        .select(&sel("[id]"))
        .filter_map(|e| e.value().id())
        .collect();
    let mut refs = 0;
    for e in doc.select(&sel("*")) {
        for (attr, value) in e.value().attrs() {
            if ["src", "href", "xlink:href", "action", "data", "poster"].contains(&attr) {
                let anchor = value.strip_prefix('#');
                assert!(
                    anchor.is_some_and(|a| ids.contains(&a)),
                    "{attr}={value:?} is not an anchor of the page"
                );
                refs += 1;
            }
        }
    }
    assert_eq!(
        refs,
        svgs.len(),
        "one link to each figure, from the files list"
    );
    for (at, _) in page.match_indices("url(") {
        assert!(page[at..].starts_with("url(#"), "{}", &page[at..at + 40]);
    }
    assert!(!page.contains("@import"));
    // The header's provenance, each line an item of the page's first list.
    let header: Vec<String> = doc
        .select(&sel("ul"))
        .next()
        .unwrap()
        .select(&sel("li"))
        .map(text)
        .collect();
    let md_header: Vec<String> = md
        .lines()
        .skip(2)
        .take_while(|l| l.starts_with("- "))
        .map(|l| l[2..].replace(['`', '*'], ""))
        .collect();
    assert_eq!(header, md_header);
    for needle in [
        "campaign hash: ",
        "code version: turfsim 0.1.0 (turfsim-model/",
        "analysis version: turfsim-analysis/",
    ] {
        assert!(
            header.iter().any(|l| l.starts_with(needle)),
            "{needle}: {header:?}"
        );
    }
}

/// The report's figures: a unit on every axis, and the paper's values beside ours where the
/// paper has them (this campaign: rho_S = 50 and 100 at pi/3, two cells of Table 1).
fn figures_carry_units_and_the_papers_values(files: &BTreeMap<String, Vec<u8>>) {
    let text = |f: &str| String::from_utf8(files[f].clone()).unwrap();
    let mut plots = 0;
    for (name, bytes) in files {
        let svg = String::from_utf8_lossy(bytes);
        // Plots with axes: the y label is the rotated text, the x label the one at the
        // page's foot (y = 410).
        let Some(y) = svg.lines().find(|l| l.contains("rotate(-90")) else {
            continue;
        };
        let x = svg
            .lines()
            .find(|l| l.contains(r#"y="410.0" text-anchor="middle""#));
        for label in [Some(y), x] {
            let label = label.unwrap_or_else(|| panic!("{name}: no x label"));
            assert!(label.ends_with(")</text>"), "{name}: no unit in {label}");
        }
        plots += 1;
    }
    assert!(plots >= 10, "{plots} plots");
    // Table 1: one open circle per cell the paper has, before and after relaxation.
    for f in ["fig_table1_before.svg", "fig_table1_after.svg"] {
        assert_eq!(text(f).matches(r#"r="4" fill="none""#).count(), 2, "{f}");
    }
    // Fig. 6 and 13: the paper's (18) and (19) lines, dashed, beside our least squares.
    for (f, eq) in [
        ("fig6a_tortuosity.svg", "paper (18)"),
        ("fig6b_density.svg", "paper (18)"),
        ("fig6c_connectivity.svg", "paper (18)"),
        ("fig_lambda_fit.svg", "paper (19)"),
    ] {
        let svg = text(f);
        assert!(svg.contains(eq) && svg.contains("stroke-dasharray"), "{f}");
    }
    // The paper's E and sigma / E ranges, shaded.
    for (f, label) in [
        ("fig_modulus_vs_l.svg", "paper at rho_S = 100 (Tab. 2)"),
        ("fig_sigma_b_over_E.svg", "paper sigma / E (Sec. 4.2.1)"),
    ] {
        let svg = text(f);
        assert!(svg.contains(label) && svg.contains("<polygon"), "{f}");
    }
}

/// The recorded sigma_b observable of job `id`.
fn sigma_b_of(conn: &rusqlite::Connection, id: &str) -> Option<f64> {
    conn.query_row(
        "SELECT value FROM job_observables WHERE job_id = ?1 AND name = 'sigma_b'",
        [id],
        |r| r.get(0),
    )
    .unwrap()
}

/// Reanalysis without re-running (issue 27): `campaign report` re-measures the recorded
/// observables of a job recorded under another analysis version from its final checkpoint
/// and leaves a job recorded under this version alone; a ledger of another model is reported
/// read-only, labelled with its model, never migrated, and running it stays refused.
#[test]
fn report_remeasures_only_jobs_of_another_analysis_version_and_reads_other_models() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("tiny.toml"), campaign()).unwrap();
    turfsim_physics(d, &["campaign", "plan", "tiny.toml"]);
    turfsim_physics(d, &["campaign", "run", "tiny.toml", "--workers", "2"]);
    let db = d.join("runs/tiny/ledger.sqlite");
    let conn = rusqlite::Connection::open(&db).unwrap();
    let versions = |c: &rusqlite::Connection| -> Vec<(String, Option<String>)> {
        let mut q = c
            .prepare("SELECT id, analysis_version FROM jobs ORDER BY seq")
            .unwrap();
        q.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap()
    };
    let v = versions(&conn);
    assert_eq!(v.len(), 2);
    let current = turfsim::analysis::ANALYSIS_VERSION;
    assert!(
        v.iter().all(|(_, x)| x.as_deref() == Some(current)),
        "{v:?}"
    );
    // Job a: recorded before analysis versions (NULL), with a value no analysis gives;
    // job b: this version, with another such value.
    let (a, b) = (v[0].0.clone(), v[1].0.clone());
    let set = |id: &str, value: f64| {
        conn.execute(
            "UPDATE job_observables SET value = ?2 WHERE job_id = ?1 AND name = 'sigma_b'",
            rusqlite::params![id, value],
        )
        .unwrap()
    };
    assert_eq!(set(&a, 12345.0), 1);
    assert_eq!(set(&b, 777.0), 1);
    conn.execute(
        "UPDATE jobs SET analysis_version = NULL WHERE id = ?1",
        [&a],
    )
    .unwrap();
    turfsim_physics(d, &["campaign", "report", "tiny.toml", "--out", "r1"]);
    let md = std::fs::read_to_string(d.join("r1/report.md")).unwrap();
    assert!(
        md.contains(&format!("- analysis version: {current}")),
        "{md}"
    );
    assert!(
        md.contains("the recorded observables of 1 job(s) (recorded under turfsim-analysis/1) were re-measured"),
        "{md}"
    );
    let sigma_b = |id: &str| sigma_b_of(&conn, id);
    // a: re-measured, the report's own number for it; b: untouched.
    let csv = std::fs::read_to_string(d.join("r1/compression_jobs.csv")).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = head.iter().position(|h| *h == "sigma_b_MPa").unwrap();
    let reported: f64 = csv
        .lines()
        .find(|l| l.starts_with(&a))
        .unwrap()
        .split(',')
        .nth(col)
        .unwrap()
        .parse()
        .unwrap();
    let got = sigma_b(&a).unwrap();
    assert!(
        (got - reported).abs() <= 1e-6 * reported.abs(),
        "{got} {reported}"
    );
    assert_eq!(sigma_b(&b), Some(777.0));
    assert!(
        versions(&conn)
            .iter()
            .all(|(_, x)| x.as_deref() == Some(current))
    );
    // Reported again: nothing to re-measure, the header says nothing about it.
    turfsim_physics(d, &["campaign", "report", "tiny.toml", "--out", "r2"]);
    let md2 = std::fs::read_to_string(d.join("r2/report.md")).unwrap();
    assert!(!md2.contains("- reanalysis:"), "{md2}");
    assert_eq!(sigma_b(&b), Some(777.0));

    // A ledger of another model at the previous schema (the model-4 paper grid's case).
    conn.execute(
        "UPDATE jobs SET canonical = replace(canonical, ?1, 'turfsim-model/4')",
        [turfsim::campaign::identity::MODEL_VERSION],
    )
    .unwrap();
    conn.execute_batch(
        "DROP INDEX job_stages_by_stage; ALTER TABLE job_stages DROP COLUMN reused_from;
         ALTER TABLE job_stages DROP COLUMN stage_id; DROP TABLE stages; DROP TABLE series;
         ALTER TABLE jobs DROP COLUMN analysis_version; PRAGMA user_version = 5;",
    )
    .unwrap();
    drop(conn);
    turfsim_physics(d, &["campaign", "report", "tiny.toml", "--out", "r3"]);
    let md3 = std::fs::read_to_string(d.join("r3/report.md")).unwrap();
    assert!(
        md3.contains("- **model version of the ledger's jobs: turfsim-model/4**"),
        "{md3}"
    );
    assert!(md3.contains("(turfsim-model/4, turfsim-analysis/"), "{md3}");
    // Read only: not migrated, nothing recorded.
    let conn = rusqlite::Connection::open(&db).unwrap();
    let v: u32 = conn
        .pragma_query_value(None, "user_version", |r| r.get(0))
        .unwrap();
    assert_eq!(v, 5);
    assert_eq!(sigma_b_of(&conn, &b), Some(777.0));
    drop(conn);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .current_dir(d)
        .args(["campaign", "run", "tiny.toml"])
        .env_remove("TURFSIM_EXECUTOR")
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("turfsim-model/4"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `campaign compare A B` on two small ledgers: the grid points both have, and for each
/// observable the Welch difference of the values the two reports list per job.
#[test]
fn compare_gives_the_welch_difference_of_the_reports_values_at_shared_points() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let toml = |name: &'static str, densities: &'static str, speed: &'static str| {
        PhysicsCampaign {
            name,
            densities,
            relax_time_us: "0.002",
            compress_speed: Some(speed),
            every_steps: 2000,
            wants: r#"["sigma_b"]"#,
        }
        .toml()
        .replace("realizations = 1", "realizations = 2")
    };
    std::fs::write(d.join("a.toml"), toml("ca", "[50, 100]", "3.0")).unwrap();
    std::fs::write(d.join("b.toml"), toml("cb", "[50]", "4.0")).unwrap();
    for f in ["a.toml", "b.toml"] {
        turfsim_physics(d, &["campaign", "plan", f]);
        turfsim_physics(d, &["campaign", "run", f, "--workers", "2"]);
    }
    turfsim_physics(d, &["campaign", "report", "a.toml", "--out", "ra"]);
    turfsim_physics(d, &["campaign", "report", "b.toml", "--out", "rb"]);
    let (la, lb) = ("runs/ca/ledger.sqlite", "runs/cb/ledger.sqlite");
    let out = turfsim_physics(d, &["campaign", "compare", la, lb, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["a"]["campaign"], "ca");
    assert_eq!(v["b"]["jobs"], 2);
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 1, "only rho_S = 50 is in both: {out}");
    assert_eq!(points[0]["rho_s_per_um2"], 50.0);
    // The per-job values of the two reports, at that point.
    let column = |report: &str, name: &str| -> Vec<f64> {
        let csv = std::fs::read_to_string(d.join(report).join("compression_jobs.csv")).unwrap();
        let mut lines = csv.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let (c, r) = (
            head.iter().position(|h| *h == name).unwrap(),
            head.iter().position(|h| *h == "rho_s_per_um2").unwrap(),
        );
        lines
            .map(|l| l.split(',').collect::<Vec<_>>())
            .filter(|cells| cells[r] == "50")
            .map(|cells| cells[c].parse::<f64>().unwrap_or(f64::NAN))
            .collect()
    };
    let mut compared = 0;
    for (obs, col) in [
        ("E", "E_MPa"),
        ("E_steepest_window", "E_steepest_window_MPa"),
        ("first_peak", "peak_stress_MPa"),
        ("load_drop", "load_drop"),
        ("lambda", "lambda_mean_um"),
    ] {
        let d = points[0]["differences"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["observable"] == obs)
            .unwrap();
        let (a, b) = (column("ra", col), column("rb", col));
        let w = turfsim::analysis::ensemble::welch_interval(&b, &a);
        let num = |k: &str| d[k].as_f64().unwrap_or(f64::NAN);
        let n = |x: &[f64]| x.iter().filter(|v| v.is_finite()).count();
        assert_eq!(d["n_a"].as_u64().unwrap() as usize, n(&a), "{obs}");
        assert_eq!(d["n_b"].as_u64().unwrap() as usize, n(&b), "{obs}");
        // The CSVs print 7 significant digits.
        for (got, want) in [
            (num("difference"), w.mean),
            (num("lo"), w.lo),
            (num("hi"), w.hi),
        ] {
            if want.is_nan() {
                assert!(got.is_nan(), "{obs}: {got}");
            } else {
                assert!(
                    (got - want).abs() <= 1e-5 * want.abs().max(1e-3),
                    "{obs}: {got} {want}"
                );
            }
        }
        compared += w.lo.is_finite() as usize;
    }
    assert!(
        compared >= 3,
        "too few observables with an interval to compare"
    );
    // The text output: one table for the shared point.
    let md = turfsim_physics(d, &["campaign", "compare", la, lb]);
    assert!(md.contains("#### rho_S = 50 /um^2"), "{md}");
    assert!(!md.contains("rho_S = 100"), "{md}");
}
