//! The written map of the code agrees with the code: every path in the README's layout
//! exists and every file under `src/` is named there; every module a `mod.rs` (or
//! `lib.rs`) lists in its `//! - [`name`]` bullets is one it declares, and a file with such
//! a list names every module it declares; the README's relative links resolve, anchors
//! included; the schema migrations name source files that exist; SQL is written and run
//! in `src/campaign/store/` only (no statement, no rusqlite, no connection elsewhere in
//! `src/`). Reads files only (no build of anything), so it takes milliseconds.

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

/// A string literal's contents `lit` kept in `strings`, and `""` in its place in `code`
/// (with the line ends it spans, so that lines keep their numbers).
fn push_literal(code: &mut String, strings: &mut Vec<String>, lit: &[char]) {
    strings.push(lit.iter().collect());
    code.push_str("\"\"");
    code.extend(lit.iter().filter(|&&ch| ch == '\n'));
}

/// A Rust source file split into its code (comments left out, every string literal
/// replaced by `""`, line ends kept) and the contents of its string literals (escapes
/// left as written).
fn split_source(text: &str) -> (String, Vec<String>) {
    let c: Vec<char> = text.chars().collect();
    let (mut code, mut strings) = (String::new(), Vec::new());
    let mut i = 0;
    while i < c.len() {
        let at = |k: usize| c.get(k).copied().unwrap_or('\0');
        if c[i] == '/' && at(i + 1) == '/' {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if c[i] == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            loop {
                if i >= c.len() {
                    break;
                } else if c[i] == '\n' {
                    code.push('\n');
                    i += 1;
                } else if c[i] == '/' && at(i + 1) == '*' {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && at(i + 1) == '/' {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if c[i] == 'r'
            && (at(i + 1) == '"' || at(i + 1) == '#')
            && !(i > 0 && (c[i - 1].is_alphanumeric() || c[i - 1] == '_'))
            && {
                let mut k = i + 1;
                while at(k) == '#' {
                    k += 1;
                }
                at(k) == '"'
            }
        {
            // A raw string: r"..." or r#"..."#, any number of #.
            let mut k = i + 1;
            let mut hashes = 0;
            while c[k] == '#' {
                hashes += 1;
                k += 1;
            }
            let start = k + 1;
            let mut j = start;
            while j < c.len() && !(c[j] == '"' && (1..=hashes).all(|h| at(j + h) == '#')) {
                j += 1;
            }
            push_literal(&mut code, &mut strings, &c[start..j.min(c.len())]);
            i = j + 1 + hashes;
        } else if c[i] == '"' {
            let mut j = i + 1;
            while j < c.len() && c[j] != '"' {
                j += if c[j] == '\\' { 2 } else { 1 };
            }
            push_literal(&mut code, &mut strings, &c[i + 1..j.min(c.len())]);
            i = j + 1;
        } else if c[i] == '\'' && (at(i + 1) == '\\' || at(i + 2) == '\'') {
            // A char literal ('"', '\'', '\n'); a lifetime ('a) is code.
            let mut j = if at(i + 1) == '\\' { i + 3 } else { i + 2 };
            while j < c.len() && c[j] != '\'' {
                j += 1;
            }
            code.push_str("' '");
            i = j + 1;
        } else {
            code.push(c[i]);
            i += 1;
        }
    }
    (code, strings)
}

/// Whether a string literal is (or begins) an SQL statement: its first word, after white
/// space and escaped line ends, is a statement's keyword (in upper case, as this project
/// writes SQL), followed by what follows it in a statement.
fn is_sql(literal: &str) -> bool {
    let s = literal.replace("\\n", " ").replace("\\\n", " ");
    let words: Vec<&str> = s.split_whitespace().take(3).collect();
    match words.as_slice() {
        ["SELECT", ..] | ["PRAGMA", ..] | ["BEGIN", ..] | ["COMMIT", ..] | ["ROLLBACK", ..] => true,
        ["INSERT" | "REPLACE", "INTO" | "OR", ..] | ["DELETE", "FROM", ..] => true,
        ["UPDATE", _, "SET"] => true,
        ["CREATE" | "DROP" | "ALTER", kind, ..] => {
            ["TABLE", "INDEX", "UNIQUE", "VIEW", "TRIGGER"].contains(kind)
        }
        ["WITH", _, "AS" | "(", ..] => true,
        _ => false,
    }
}

/// What in `code` (a file's code, from [`split_source`]) works the database directly:
/// the rusqlite crate named, the store's connection (`.conn`) or rusqlite's statement
/// methods (`query_row`, `query_map`, `execute_batch`, `prepare_cached`,
/// `last_insert_rowid`) used, or `execute`/`prepare` called on a connection or transaction
/// (a receiver named `conn`, `tx`, `db` or ending in `_tx`/`_conn`; the scene engine's own
/// `self.prepare(scene)` is not one).
fn database_uses(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let ident = |ch: char| ch.is_alphanumeric() || ch == '_';
    // The identifiers of the code with their byte offsets.
    let mut words: Vec<(usize, &str)> = Vec::new();
    let mut start = None;
    for (at, ch) in code.char_indices().chain([(code.len(), ' ')]) {
        match (ident(ch), start) {
            (true, None) => start = Some(at),
            (false, Some(s)) => {
                words.push((s, &code[s..at]));
                start = None;
            }
            _ => {}
        }
    }
    for (k, &(at, w)) in words.iter().enumerate() {
        let before = code[..at].trim_end();
        let after = code[at + w.len()..].trim_start();
        let method = before.ends_with('.') && after.starts_with('(');
        let receiver = k
            .checked_sub(1)
            .map(|p| words[p].1)
            .filter(|_| before.ends_with('.'))
            .unwrap_or("");
        let on_connection = ["conn", "tx", "db", "connection", "transaction"].contains(&receiver)
            || receiver.ends_with("_tx")
            || receiver.ends_with("_conn");
        let hit = match w {
            "rusqlite" => true,
            "conn" => before.ends_with('.'),
            "query_row" | "query_map" | "execute_batch" | "prepare_cached"
            | "last_insert_rowid" => method,
            "execute" | "prepare" => method && on_connection,
            _ => false,
        };
        if hit {
            let line = code[..at].matches('\n').count() + 1;
            out.push(format!("line {line}: `{w}`"));
        }
    }
    out
}

/// Every `.rs` file under `src/`, sorted.
fn src_files() -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = src_folders()
        .iter()
        .flat_map(|d| fs::read_dir(d).unwrap().map(|e| e.unwrap().path()))
        .filter(|p| p.extension().is_some_and(|x| x == "rs"))
        .collect();
    out.sort();
    out
}

#[test]
fn the_source_scanner_finds_sql_and_connections_and_nothing_in_comments() {
    let (code, strings) = split_source(
        "// tx.execute(\"SELECT 1\")\n/* rusqlite /* nested */ */ let q = \"\n  UPDATE jobs SET a = 1\";\n\
         let c = '\"'; fn f<'a>(x: &'a str) {} let r = r#\"DELETE FROM t \"quoted\"\"#;\n\
         conn.execute(\"x\", []); self.prepare(scene); store.conn.query_row(\"q\");",
    );
    let sql: Vec<&String> = strings.iter().filter(|s| is_sql(s)).collect();
    assert_eq!(sql.len(), 2, "{strings:?}");
    let uses = database_uses(&code);
    assert_eq!(
        uses,
        ["line 5: `execute`", "line 5: `conn`", "line 5: `query_row`"],
        "{code}"
    );
    for not_sql in [
        "Select a job",
        "update the ledger",
        "SELECTED",
        "UPDATE it",
        "with a",
    ] {
        assert!(!is_sql(not_sql), "{not_sql}");
    }
}

#[test]
fn sql_is_written_and_run_in_campaign_store_only() {
    let store = root().join("src/campaign/store");
    let (mut in_store, mut outside) = (0, Vec::new());
    for p in src_files() {
        let (code, strings) = split_source(&fs::read_to_string(&p).unwrap());
        let statements = strings.iter().filter(|s| is_sql(s)).count();
        if p.starts_with(&store) {
            in_store += statements;
            continue;
        }
        if statements > 0 {
            outside.push(format!("{}: {statements} SQL statement(s)", rel(&p)));
        }
        for u in database_uses(&code) {
            outside.push(format!("{}: {u}", rel(&p)));
        }
    }
    assert!(
        outside.is_empty(),
        "the ledger is worked outside src/campaign/store/ (move the statement into a store \
         function and call that):\n{}",
        outside.join("\n")
    );
    // The scanner sees the statements where they are (it is not blind).
    assert!(
        in_store > 100,
        "only {in_store} SQL statements found in src/campaign/store/"
    );
}
