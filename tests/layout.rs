//! The written map of the code agrees with the code: every path in the README's layout
//! exists and every file under `src/` is named there; every module a `mod.rs` (or
//! `lib.rs`) lists in its `//! - [`name`]` bullets is one it declares, and a file with such
//! a list names every module it declares; the README's relative links resolve, anchors
//! included; the schema migrations name source files that exist. Reads files only (no
//! build of anything), so it takes milliseconds.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(rel: &str) -> String {
    fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The README's `## Layout` code block, as (path, module names listed under it) entries:
/// a line that does not start with a space starts an entry with its first word; an
/// indented line that starts with `(` opens the list of that folder's modules, which may
/// go on over further indented lines up to the `)`.
fn readme_layout() -> Vec<(String, Vec<String>)> {
    let readme = read("README.md");
    let section = readme
        .split("\n## Layout\n")
        .nth(1)
        .expect("README has a `## Layout` section");
    let block = section
        .split("```\n")
        .nth(1)
        .expect("the layout section has a code block");
    let mut entries: Vec<(String, Vec<String>)> = Vec::new();
    let mut open = false;
    for line in block.lines() {
        if !line.starts_with(' ') {
            if let Some(first) = line.split_whitespace().next() {
                entries.push((first.to_string(), Vec::new()));
            }
            open = false;
            continue;
        }
        let mut text = line.trim();
        if let Some(rest) = text.strip_prefix('(') {
            open = true;
            text = rest;
        }
        if !open {
            continue;
        }
        let (names, closed) = match text.split_once(')') {
            Some((names, _)) => (names, true),
            None => (text, false),
        };
        let entry = entries.last_mut().expect("a module list after a path");
        entry.1.extend(names.split_whitespace().map(str::to_string));
        open = !closed;
    }
    entries
}

/// The `.rs` files and folders directly in `dir` (names, `mod.rs` left out).
fn modules_on_disk(dir: &Path) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for e in fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().into_string().unwrap();
        if e.file_type().unwrap().is_dir() {
            out.insert(name);
        } else if let Some(stem) = name.strip_suffix(".rs")
            && stem != "mod"
        {
            out.insert(stem.to_string());
        }
    }
    out
}

/// The modules a file declares (`mod x;`, `pub mod x;`, `pub(crate) mod x;`).
fn declared_modules(text: &str) -> BTreeSet<String> {
    text.lines()
        .filter_map(|l| {
            let l = l.trim();
            let rest = l
                .strip_prefix("pub mod ")
                .or_else(|| l.strip_prefix("mod "))
                .or_else(|| l.strip_prefix("pub(crate) mod "))
                .or_else(|| l.strip_prefix("pub(super) mod "))?;
            rest.strip_suffix(';').map(str::to_string)
        })
        .collect()
}

/// The first name of each `//! - [`name`]` bullet of a module's header.
fn doc_list(text: &str) -> Vec<String> {
    text.lines()
        .take_while(|l| l.starts_with("//!") || l.trim().is_empty())
        .filter_map(|l| {
            let rest = l.strip_prefix("//! - [`")?;
            Some(rest[..rest.find('`')?].to_string())
        })
        .collect()
}

/// Every folder under `src/`, `src/` included.
fn src_folders() -> Vec<PathBuf> {
    let mut out = vec![root().join("src")];
    let mut i = 0;
    while i < out.len() {
        let mut subs: Vec<PathBuf> = fs::read_dir(&out[i])
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_dir())
            .collect();
        subs.sort();
        out.extend(subs);
        i += 1;
    }
    out
}

fn rel(p: &Path) -> String {
    p.strip_prefix(root()).unwrap().display().to_string()
}

#[test]
fn every_path_in_the_readme_layout_exists_and_names_its_modules() {
    for (path, modules) in readme_layout() {
        let p = root().join(&path);
        assert!(
            p.exists(),
            "README layout names `{path}`, which does not exist"
        );
        if !modules.is_empty() {
            let on_disk = modules_on_disk(&p);
            for m in &modules {
                assert!(
                    on_disk.contains(m),
                    "README layout lists module `{m}` in `{path}`, which has no {m}.rs or {m}/"
                );
            }
        }
    }
}

#[test]
fn every_file_and_folder_under_src_is_named_in_the_readme_layout() {
    let layout = readme_layout();
    let paths: BTreeSet<&str> = layout.iter().map(|(p, _)| p.as_str()).collect();
    for dir in src_folders() {
        let d = format!("{}/", rel(&dir));
        let listed: BTreeSet<&str> = layout
            .iter()
            .filter(|(p, _)| *p == d)
            .flat_map(|(_, m)| m.iter().map(String::as_str))
            .collect();
        for m in modules_on_disk(&dir) {
            let as_file = format!("{d}{m}.rs");
            let as_dir = format!("{d}{m}/");
            assert!(
                listed.contains(m.as_str())
                    || paths.contains(as_file.as_str())
                    || paths.contains(as_dir.as_str()),
                "`{d}{m}` is not named in the README's layout (neither in `{d}`'s module list nor as a path)"
            );
        }
    }
    // The repository's own folders, too (generated and hidden ones aside, `.ci/` included).
    for e in fs::read_dir(root()).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().into_string().unwrap();
        let skip = ["target", "runs", ".git"].contains(&name.as_str())
            || (name.starts_with('.') && name != ".ci");
        if e.file_type().unwrap().is_dir() && !skip {
            let prefix = format!("{name}/");
            assert!(
                paths.iter().any(|p| p.starts_with(&prefix)),
                "folder `{name}/` is not named in the README's layout"
            );
        }
    }
}

#[test]
fn module_lists_in_headers_name_the_declared_modules() {
    let mut lists = 0;
    for dir in src_folders() {
        let file = if dir == root().join("src") {
            dir.join("lib.rs")
        } else {
            dir.join("mod.rs")
        };
        let Ok(text) = fs::read_to_string(&file) else {
            continue;
        };
        let declared = declared_modules(&text);
        let listed = doc_list(&text);
        // A bullet list is a module list when it names a declared module (io's lists
        // functions).
        if !listed.iter().any(|m| declared.contains(m)) {
            continue;
        }
        lists += 1;
        for m in &listed {
            assert!(
                declared.contains(m),
                "{} lists module `{m}`, which it does not declare",
                rel(&file)
            );
        }
        let text_names = text
            .lines()
            .take_while(|l| l.starts_with("//!") || l.trim().is_empty())
            .collect::<Vec<_>>()
            .join("\n");
        for m in &declared {
            assert!(
                text_names.contains(&format!("[`{m}`]")) || text_names.contains(&format!("`{m}`")),
                "{} declares module `{m}` but its module list does not name it",
                rel(&file)
            );
        }
    }
    assert!(
        lists >= 2,
        "found {lists} module lists (campaign, sim at least)"
    );
}

/// GitHub's anchor of a heading: lower case, punctuation other than `-` and `_` dropped,
/// spaces to `-`.
fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || *c == '-' || *c == '_' || *c == ' ')
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

#[test]
fn the_readmes_relative_links_resolve() {
    let readme = read("README.md");
    let mut n = 0;
    for (i, _) in readme.match_indices("](") {
        let rest = &readme[i + 2..];
        let target = &rest[..rest.find(')').unwrap()];
        if target.starts_with("http") {
            continue;
        }
        n += 1;
        let (file, frag) = target.split_once('#').unwrap_or((target, ""));
        let p = root().join(file);
        assert!(p.exists(), "README links to `{file}`, which does not exist");
        if !frag.is_empty() {
            let text = fs::read_to_string(&p).unwrap();
            let anchors: BTreeSet<String> = text
                .lines()
                .filter_map(|l| l.strip_prefix('#'))
                .map(|l| anchor(l.trim_start_matches('#')))
                .collect();
            assert!(
                anchors.contains(frag),
                "README links to `{file}#{frag}`, a heading that does not exist there"
            );
        }
    }
    assert!(n > 10, "only {n} links found");
}

#[test]
fn schema_migrations_name_source_files_that_exist() {
    for e in fs::read_dir(root().join("schema")).unwrap() {
        let p = e.unwrap().path();
        let text = fs::read_to_string(&p).unwrap();
        for word in text.split(|c: char| c.is_whitespace() || c == ',' || c == '(' || c == ')') {
            let word = word.trim_end_matches(['.', ';', ':']);
            if word.starts_with("src/") {
                assert!(
                    root().join(word).exists(),
                    "{} names `{word}`, which does not exist",
                    rel(&p)
                );
            }
        }
    }
}
