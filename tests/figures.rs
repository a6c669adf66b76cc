//! Figures a reviewer would accept: every generated SVG is read back and its
//! axis tick labels checked — none empty, no two neighbours on one axis the
//! same (the defect of a [0, 1] axis labelled `0 0 0 0 0 1 1 1 1 1`) — and a
//! study without a VQC draws no circuit panel.

mod common;
use common::*;

use std::collections::BTreeMap;
use std::path::Path;

/// One `<text>` element of a plotters SVG: position, anchor, baseline shift and text.
struct Label {
    x: i64,
    y: i64,
    anchor: String,
    dy: String,
    text: String,
}

fn attr(tag: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = tag[start..].find('"')? + start;
    Some(tag[start..end].to_string())
}

/// The unrotated text labels of an SVG (rotated ones are axis titles).
fn labels(svg: &str) -> Vec<Label> {
    let mut out = Vec::new();
    let mut rest = svg;
    while let Some(i) = rest.find("<text ") {
        rest = &rest[i..];
        let Some(close) = rest.find('>') else { break };
        let tag = &rest[..close];
        let Some(end) = rest.find("</text>") else {
            break;
        };
        let text = rest[close + 1..end].trim().to_string();
        rest = &rest[end..];
        if tag.contains("transform=") {
            continue;
        }
        let num = |n: &str| {
            attr(tag, n)
                .and_then(|v| v.parse::<f64>().ok())
                .map(|v| v.round() as i64)
        };
        if let (Some(x), Some(y)) = (num("x"), num("y")) {
            out.push(Label {
                x,
                y,
                anchor: attr(tag, "text-anchor").unwrap_or_default(),
                dy: attr(tag, "dy").unwrap_or_default(),
                text,
            });
        }
    }
    out
}

/// The tick labels of plotters' mesh: a y axis's are anchored at their end
/// and centred on the tick (`dy="0.5ex"`), all at one x; an x axis's are
/// centred below the tick (`dy="0.76em"`), all at one y. Panels side by side
/// share that y, so an x axis is cut at every y axis between its labels.
/// Along each axis, in order, no label may be empty and no two neighbours equal.
fn tick_defects(svg: &str) -> Vec<String> {
    let all = labels(svg);
    let mut y_axes: BTreeMap<i64, Vec<(i64, String)>> = BTreeMap::new();
    let mut x_rows: BTreeMap<i64, Vec<(i64, String)>> = BTreeMap::new();
    for l in all {
        match (l.anchor.as_str(), l.dy.as_str()) {
            ("end", "0.5ex") => y_axes.entry(l.x).or_default().push((l.y, l.text)),
            ("middle", "0.76em") => x_rows.entry(l.y).or_default().push((l.x, l.text)),
            _ => {}
        }
    }
    let cuts: Vec<i64> = y_axes.keys().copied().collect();
    let mut axes: Vec<(String, Vec<(i64, String)>)> = y_axes
        .into_iter()
        .map(|(x, t)| (format!("y axis at x = {x}"), t))
        .collect();
    for (y, mut row) in x_rows {
        row.sort();
        let mut panel: Vec<(i64, String)> = Vec::new();
        for (x, t) in row {
            if panel
                .last()
                .is_some_and(|(px, _)| cuts.iter().any(|c| *px < *c && *c < x))
            {
                axes.push((format!("x axis at y = {y}"), std::mem::take(&mut panel)));
            }
            panel.push((x, t));
        }
        axes.push((format!("x axis at y = {y}"), panel));
    }
    let mut bad = Vec::new();
    for (axis, mut ticks) in axes {
        if ticks.len() < 2 {
            continue; // a title or one category: nothing to compare
        }
        ticks.sort();
        let empty = ticks.iter().any(|t| t.1.is_empty());
        if empty || ticks.windows(2).any(|w| w[0].1 == w[1].1) {
            let texts: Vec<&str> = ticks.iter().map(|t| t.1.as_str()).collect();
            bad.push(format!("{axis}: {texts:?}"));
        }
    }
    bad
}

fn check_dir(dir: &Path) -> usize {
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "svg") {
            let svg = std::fs::read_to_string(&p).unwrap();
            let bad = tick_defects(&svg);
            assert!(
                bad.is_empty(),
                "{}: repeated or empty tick labels: {bad:#?}",
                p.display()
            );
            n += 1;
        }
    }
    n
}

#[test]
fn the_checker_finds_the_old_profile_defect() {
    let mut svg = String::new();
    for (i, t) in ["0", "0", "0", "1", "1"].iter().enumerate() {
        svg.push_str(&format!(
            "<text x=\"100\" y=\"{}\" dy=\"0.5ex\" text-anchor=\"end\">\n{t}\n</text>\n",
            600 - 60 * i
        ));
    }
    assert_eq!(tick_defects(&svg).len(), 1);
    let mut good = svg.clone();
    for (i, t) in ["0.0", "0.2", "0.4", "0.6", "0.8"].iter().enumerate() {
        let old = ["0", "0", "0", "1", "1"][i];
        let at = format!(
            "y=\"{}\" dy=\"0.5ex\" text-anchor=\"end\">\n{old}\n",
            600 - 60 * i
        );
        good = good.replace(
            &at,
            &at.replace(&format!(">\n{old}\n"), &format!(">\n{t}\n")),
        );
    }
    assert!(tick_defects(&good).is_empty(), "{:?}", tick_defects(&good));
}

#[test]
fn generated_figures_have_distinct_tick_labels_and_no_empty_panel() {
    let t = tmpdir();
    // Classical only: no circuit panel. small.toml has a VQC: the panel is drawn.
    let m = t.path().join("classical.toml");
    std::fs::write(
        &m,
        TINY_MATRIX
            .replace("NAME", "classical")
            .replace("PLANT", "cartpole")
            .replace("seeds = [0]", "seeds = [0, 1]"),
    )
    .unwrap();
    for (file, vqc) in [(m, false), (manifest("tests/matrices/small.toml"), true)] {
        let out = t.path().join(file.file_stem().unwrap());
        let o = run_in(
            t.path(),
            &[
                "matrix",
                file.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--quiet",
            ],
            600,
        );
        assert!(o.status.success(), "{}", stderr(&o));
        let report = out.join("report");
        assert!(
            check_dir(&report) >= 4,
            "too few figures in {}",
            report.display()
        );
        let eff = std::fs::read_to_string(report.join("efficiency.svg")).unwrap();
        assert_eq!(
            eff.contains("VQC circuit executions"),
            vqc,
            "{}",
            file.display()
        );
        let profile = std::fs::read_to_string(report.join("profile.svg")).unwrap();
        assert!(!profile.contains("(n="), "legend counts should say seeds");
        assert!(profile.contains(" seeds)") || profile.contains(" seed)"));
    }
}

#[test]
fn the_committed_paper_figures_have_distinct_tick_labels() {
    // results/paper is regenerated by `cargo run --release -- reproduce`; a
    // stale figure from before a plotting fix fails here.
    let n = check_dir(&manifest("results/paper/report"));
    assert!(n >= 5, "only {n} SVG figures in results/paper/report");
}
