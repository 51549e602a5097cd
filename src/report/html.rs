//! `report.html`: the finished `report.md` as one self-contained page, readable offline in
//! a browser. The Markdown (CommonMark with pipe tables, `<br>` inside cells) is converted
//! by pulldown-cmark, and every SVG figure of the report is inlined once, under its file
//! name in a "Figures" section at the end. The page loads nothing: no scripts, no fonts, no
//! style sheet but its own; links to the figures become in-page anchors, links to the other
//! files their names as text. Like every other file of the report it is a pure function of
//! its inputs: the same ledger gives the same bytes.

use std::collections::BTreeMap;

use pulldown_cmark::{CowStr, Event, Options, Parser, Tag, TagEnd, html};

/// The page's own style: readable tables (the report's are wide) and figures that fit.
const STYLE: &str = "body{font-family:sans-serif;line-height:1.4;margin:1.5em auto;max-width:80em;padding:0 1em;color:#111}
table{border-collapse:collapse;margin:0.8em 0;font-size:0.9em;display:block;overflow-x:auto}
th,td{border:1px solid #bbb;padding:0.2em 0.5em;vertical-align:top}
th{background:#eee}
tr:nth-child(even) td{background:#f8f8f8}
code{font-size:0.95em;word-break:break-all}
strong{color:#8b1a1a}
figure{margin:1em 0}
figure svg{max-width:100%;height:auto}
";

/// The in-page anchor of the figure `name` (an `.svg` file of the report): its name, which
/// is unique among the report's files, with `-` for white space and the characters HTML
/// attributes escape.
fn figure_id(name: &str) -> String {
    let name: String = name
        .chars()
        .map(|c| {
            if c.is_whitespace() || "\"'<>&".contains(c) {
                '-'
            } else {
                c
            }
        })
        .collect();
    format!("fig-{name}")
}

/// `text` escaped for HTML, as pulldown-cmark escapes the report's text.
fn escaped(text: &str) -> String {
    let mut out = String::new();
    html::push_html(&mut out, std::iter::once(Event::Text(text.into())));
    out
}

/// The SVG document `svg` ready to sit inline in a page among others: without an XML
/// declaration, and with its ids (the plots' `plot-area` clip path) prefixed by `prefix`
/// so that each figure's references stay its own.
fn inline_svg(svg: &str, prefix: &str) -> String {
    let mut s = svg.trim();
    if s.starts_with("<?xml")
        && let Some(end) = s.find("?>")
    {
        s = s[end + 2..].trim_start();
    }
    let mut ids: Vec<&str> = s
        .match_indices(" id=\"")
        .filter_map(|(at, m)| {
            let rest = &s[at + m.len()..];
            rest.find('"').map(|end| &rest[..end])
        })
        .collect();
    ids.sort_unstable();
    ids.dedup();
    let mut out = s.to_string();
    for id in ids {
        for (from, to) in [
            (format!(" id=\"{id}\""), format!(" id=\"{prefix}{id}\"")),
            (format!("url(#{id})"), format!("url(#{prefix}{id})")),
            (format!("href=\"#{id}\""), format!("href=\"#{prefix}{id}\"")),
        ] {
            out = out.replace(&from, &to);
        }
    }
    out
}

/// The Markdown `md` as HTML events with nothing outside the page: a link to a figure of
/// `files` points at its inlined copy, an in-page link stays, any other link or image keeps
/// only its text, and raw HTML other than `<br>` (the report's line break inside table
/// cells) is shown as text.
fn self_contained<'a>(
    md: &'a str,
    files: &'a BTreeMap<String, String>,
) -> impl Iterator<Item = Event<'a>> + 'a {
    // Whether the link being read was dropped (links do not nest): its end goes with it.
    let mut dropped = false;
    Parser::new_ext(md, Options::ENABLE_TABLES).filter_map(move |e| match e {
        Event::Start(Tag::Link {
            link_type,
            dest_url,
            title,
            id,
        }) => {
            let dest_url = if dest_url.ends_with(".svg") && files.contains_key(dest_url.as_ref()) {
                CowStr::from(format!("#{}", figure_id(&dest_url)))
            } else if dest_url.starts_with('#') {
                dest_url
            } else {
                dropped = true;
                return None;
            };
            Some(Event::Start(Tag::Link {
                link_type,
                dest_url,
                title,
                id,
            }))
        }
        Event::End(TagEnd::Link) if dropped => {
            dropped = false;
            None
        }
        Event::Start(Tag::Image { .. }) | Event::End(TagEnd::Image) => None,
        Event::Html(h) | Event::InlineHtml(h) if h.as_ref() != "<br>" => Some(Event::Text(h)),
        e => Some(e),
    })
}

/// `report.html` of the report whose Markdown is `md` and whose other files are `files`
/// (every `.svg` among them is inlined, in the files' order).
pub(crate) fn report_html(campaign: &str, md: &str, files: &BTreeMap<String, String>) -> String {
    let mut body = String::new();
    html::push_html(&mut body, self_contained(md, files));
    let mut page = String::new();
    page.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    page.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    page.push_str(&format!(
        "<title>{}</title>\n<style>\n{STYLE}</style>\n</head>\n<body>\n",
        escaped(&format!("Campaign report: {campaign}"))
    ));
    page.push_str(&body);
    let figures: Vec<(&String, &String)> =
        files.iter().filter(|(n, _)| n.ends_with(".svg")).collect();
    if !figures.is_empty() {
        page.push_str("<h2 id=\"figures\">Figures</h2>\n");
        for (name, svg) in figures {
            let id = figure_id(name);
            page.push_str(&format!(
                "<figure id=\"{id}\">\n<h3>{}</h3>\n{}\n</figure>\n",
                escaped(name),
                inline_svg(svg, &format!("{id}-"))
            ));
        }
    }
    page.push_str("</body>\n</html>\n");
    page
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plot(h: u32) -> String {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"10\" height=\"{h}\"><defs><clipPath id=\"plot-area\"><rect height=\"{h}\"/></clipPath></defs><g clip-path=\"url(#plot-area)\"></g></svg>\n"
        )
    }

    #[test]
    fn links_become_anchors_or_text_and_each_figure_keeps_its_own_ids() {
        let files: BTreeMap<String, String> = [
            ("a.svg", plot(5)),
            ("b_1.0.svg", plot(7)),
            ("jobs.csv", "x\n".into()),
        ]
        .into_iter()
        .map(|(n, t)| (n.to_string(), t))
        .collect();
        let md = "# Campaign report: c<d>\n\n| k | v |\n|---|--:|\n| 1 | a<br>b |\n\n\
                  see <img src=\"http://example.org/x.png\"> and [there](http://example.org), \
                  ![pic](a.svg) [top](#top)\n\n## Files\n\n- [a.svg](a.svg)\n- [b_1.0.svg](b_1.0.svg)\n- [jobs.csv](jobs.csv)\n";
        let page = report_html("c<d>", md, &files);
        assert_eq!(page, report_html("c<d>", md, &files), "not deterministic");
        let doc = scraper::Html::parse_document(&page);
        assert!(doc.errors.is_empty(), "{:?}\n{page}", doc.errors);
        let sel = |s: &str| scraper::Selector::parse(s).unwrap();
        let title: String = doc.select(&sel("title")).next().unwrap().text().collect();
        assert_eq!(title, "Campaign report: c<d>");
        let hrefs: Vec<&str> = doc
            .select(&sel("a"))
            .filter_map(|a| a.value().attr("href"))
            .collect();
        assert_eq!(hrefs, ["#top", "#fig-a.svg", "#fig-b_1.0.svg"], "{page}");
        assert_eq!(doc.select(&sel("img")).count(), 0, "{page}");
        assert!(page.contains("see &lt;img src=\"http://example.org/x.png\"&gt; and there, pic"));
        assert!(page.contains("<li>jobs.csv</li>"), "{page}");
        assert!(
            page.contains("<td style=\"text-align: right\">a<br>b</td>"),
            "{page}"
        );
        // Each figure is inline once, under its anchor, with its clip path its own.
        for (id, h) in [("fig-a.svg", 5), ("fig-b_1.0.svg", 7)] {
            let fig = doc
                .select(&sel(&format!("figure[id=\"{id}\"]")))
                .next()
                .unwrap();
            assert_eq!(fig.select(&sel("svg")).count(), 1);
            let clip = format!("{id}-plot-area");
            let rect = sel(&format!("[id=\"{clip}\"] rect"));
            let heights: Vec<_> = fig
                .select(&rect)
                .map(|r| r.value().attr("height").map(str::to_string))
                .collect();
            assert_eq!(heights, [Some(h.to_string())]);
            let g = fig.select(&sel("g")).next().unwrap();
            assert_eq!(
                g.value().attr("clip-path"),
                Some(format!("url(#{clip})").as_str())
            );
        }
        assert_eq!(doc.select(&sel("svg")).count(), 2);
    }
}
