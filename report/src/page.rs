//! The HTML of a report: the data as inline JSON, the check verdict and summary as text, the
//! style and the viewer script inline. Nothing is fetched when the page opens.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::{Value, json};

use super::Extras;

const CSS: &str = include_str!("page.css");
const JS: &str = include_str!("page.js");

/// `text` for an HTML text node or attribute value.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
    out
}

/// JSON that can stand inside a `<script>` element: `<` is written `\u003c`, so no string
/// in the data can close the element (JSON reads it back as the same character).
fn script_json(v: &Value) -> String {
    v.to_string().replace('<', "\\u003c")
}

fn head(title: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{}</title>\n<style>\n{CSS}</style>\n</head>\n",
        escape(title)
    )
}

/// The summary's top-level facts as a table; nested values as compact JSON.
fn summary_table(summary: &Value) -> String {
    let mut out = String::from("<table class=\"summary\">\n");
    if let Some(o) = summary.as_object() {
        for (k, v) in o {
            let shown = match v {
                Value::String(s) => s.clone(),
                Value::Null => "—".into(),
                v => v.to_string(),
            };
            let _ = writeln!(
                out,
                "<tr><th>{}</th><td>{}</td></tr>",
                escape(k),
                escape(&shown)
            );
        }
    }
    out.push_str("</table>\n");
    out
}

/// The page of one run: `trajectory` is trajectory.csv's text.
pub fn run_page(trajectory: &str, summary: Option<&Value>, extras: &Extras) -> String {
    let name = summary
        .and_then(|s| s["topology"].as_str())
        .unwrap_or("run")
        .to_string();
    let status = summary
        .and_then(|s| s["status"].as_str())
        .unwrap_or("unknown");
    let stop = summary.and_then(|s| {
        if s["status"] == "completed" {
            return None;
        }
        let t = s["failed_at"]["t"]
            .as_f64()
            .or_else(|| s["interrupted_at"]["t"].as_f64())
            .or_else(|| s["t_completed"].as_f64())?;
        Some(json!({ "t": t, "what": s["status"] }))
    });
    let events: Vec<Value> = summary
        .and_then(|s| s["events"].as_array())
        .map(|a| {
            a.iter()
                .filter_map(|e| Some(json!({ "t": e["t"].as_f64()?, "action": e["action"] })))
                .collect()
        })
        .unwrap_or_default();
    let data = json!({
        "name": name,
        "trajectory": trajectory,
        "events": events,
        "stop": stop,
    });
    let mut html = head(&format!("{name} — cosync report"));
    html.push_str("<body>\n");
    let _ = writeln!(
        html,
        "<header><h1>{}</h1><p class=\"status status-{}\">run {}</p></header>",
        escape(&name),
        escape(status),
        escape(status)
    );
    html.push_str(
        "<section id=\"series\">\n<h2>Time series</h2>\n\
         <div class=\"controls\">\n\
         <fieldset><legend>Nodes and edges</legend><div id=\"members\"></div>\
         <button type=\"button\" id=\"members-all\">all</button>\
         <button type=\"button\" id=\"members-none\">none</button></fieldset>\n\
         <fieldset><legend>Signals</legend><div id=\"signals\"></div></fieldset>\n\
         </div>\n\
         <p class=\"hint\">Drag across the plot to zoom in on a time range, scroll to zoom \
         around the pointer, double-click or <button type=\"button\" id=\"zoom-reset\">reset \
         zoom</button> to see the whole run.</p>\n\
         <canvas id=\"plot\" width=\"1100\" height=\"460\"></canvas>\n\
         <div id=\"legend\"></div>\n</section>\n",
    );
    html.push_str("<section id=\"check\">\n<h2>check verdict</h2>\n");
    match &extras.verdict {
        Some(v) => {
            let _ = writeln!(html, "<pre>{}</pre>", escape(v));
        }
        None => html.push_str(
            "<p>Not part of this report: the run's folder does not hold its topology. \
             <code>coordinator report DIR --topology FILE</code> adds it, as does \
             <code>coordinator run FILE --report</code>.</p>\n",
        ),
    }
    html.push_str("</section>\n<section id=\"summary\">\n<h2>summary.json</h2>\n");
    match summary {
        Some(s) => html.push_str(&summary_table(s)),
        None => html.push_str("<p>No summary.json in the run's folder.</p>\n"),
    }
    html.push_str("</section>\n<pre id=\"cosync-selftest\" hidden></pre>\n");
    let _ = writeln!(
        html,
        "<script type=\"application/json\" id=\"cosync-data\">{}</script>",
        script_json(&data)
    );
    let _ = writeln!(html, "<script>\n{JS}</script>\n</body>\n</html>");
    html
}

/// The header and rows of sweep.csv (quoted fields may hold commas, quotes and line breaks;
/// rows of another length are kept as they are, so a damaged file still shows what it has).
fn table(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut records = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes())
        .into_records()
        .map_while(Result::ok)
        .map(|r| r.iter().map(str::to_string).collect::<Vec<String>>());
    let header = records.next().unwrap_or_default();
    (header, records.collect())
}

/// The page of a sweep: its case table, every case's status and metrics, each case linked
/// to its own report when it has one.
pub fn sweep_page(dir: &Path, sweep_csv: &str) -> String {
    let name = dir
        .file_name()
        .map_or("sweep".into(), |n| n.to_string_lossy().into_owned());
    let (header, rows) = table(sweep_csv);
    let status = header.iter().position(|h| h == "status");
    let count = |s: &str| {
        rows.iter()
            .filter(|r| status.and_then(|c| r.get(c)).is_some_and(|v| v == s))
            .count()
    };
    let mut html = head(&format!("{name} — cosync sweep report"));
    html.push_str("<body>\n");
    let _ = writeln!(
        html,
        "<header><h1>sweep {}</h1><p>{} cases: {} completed, {} failed</p></header>",
        escape(&name),
        rows.len(),
        count("completed"),
        rows.len() - count("completed")
    );
    html.push_str("<section id=\"cases\">\n<h2>Cases</h2>\n<table class=\"cases\">\n<tr>");
    for h in &header {
        let _ = write!(html, "<th>{}</th>", escape(h));
    }
    html.push_str("</tr>\n");
    for r in &rows {
        let failed = status
            .and_then(|c| r.get(c))
            .is_some_and(|s| s != "completed");
        let _ = write!(
            html,
            "<tr{}>",
            if failed { " class=\"failed\"" } else { "" }
        );
        for (k, v) in r.iter().enumerate() {
            let shown = if v.is_empty() { "—" } else { v.as_str() };
            if k == 0 && dir.join(v).join("report.html").is_file() {
                let _ = write!(
                    html,
                    "<td><a href=\"{}/report.html\">{}</a></td>",
                    escape(v),
                    escape(shown)
                );
            } else {
                let _ = write!(html, "<td>{}</td>", escape(shown));
            }
        }
        html.push_str("</tr>\n");
    }
    html.push_str(
        "</table>\n<p class=\"hint\">— : no value (a threshold the sync error never went \
         below, or a case that failed).</p>\n</section>\n</body>\n</html>\n",
    );
    html
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_and_json_cannot_break_out_of_their_elements() {
        assert_eq!(escape("a<b>&\"c\""), "a&lt;b&gt;&amp;&quot;c&quot;");
        let j = script_json(&json!({ "s": "</script><b>" }));
        assert!(!j.contains('<'), "{j}");
        let back: Value = serde_json::from_str(&j).unwrap();
        assert_eq!(back["s"], "</script><b>");
    }

    #[test]
    fn a_sweep_page_lists_every_case_and_marks_the_failed() {
        let d = tempfile::tempdir().unwrap();
        let csv = "case,gamma,seed,status,settles\n\"gamma=1,seed=1\",1,1,completed,3.5\n\"gamma=2,seed=1\",2,1,failed,\n";
        let html = sweep_page(d.path(), csv);
        assert!(html.contains("2 cases: 1 completed, 1 failed"), "{html}");
        assert!(html.contains("<td>gamma=1,seed=1</td>"));
        assert!(html.contains("<tr class=\"failed\"><td>gamma=2,seed=1</td>"));
        assert_eq!(html.matches("<td>—</td>").count(), 1);
    }
}
