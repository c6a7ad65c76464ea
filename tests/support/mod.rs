//! Trials for the command-line tests: the shipped walking trial cut to a
//! short window of right stance, in the shipped files' own formats.

use std::path::{Path, PathBuf};

pub fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Rows of a TRC from `from` to `to` s, renumbered, with the header's frame counts.
fn cut_trc(text: &str, from: f64, to: f64) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let rows: Vec<&str> = lines[6..]
        .iter()
        .copied()
        .filter(|l| {
            l.split('\t')
                .nth(1)
                .and_then(|t| t.trim().parse::<f64>().ok())
                .is_some_and(|t| (from..to).contains(&t))
        })
        .collect();
    let mut head: Vec<String> = lines[2].split('\t').map(str::to_string).collect();
    let n = rows.len().to_string();
    head[2] = n.clone();
    head[7] = n;
    let mut out = vec![lines[0].into(), lines[1].into(), head.join("\t")];
    out.extend(lines[3..6].iter().map(|l| l.to_string()));
    for (k, r) in rows.iter().enumerate() {
        let rest = r.split_once('\t').map_or("", |(_, rest)| rest);
        out.push(format!("{}\t{rest}", k + 1));
    }
    out.join("\n") + "\n"
}

/// Rows of a MOT from `from` to `to` s, with the header's row count.
fn cut_mot(text: &str, from: f64, to: f64) -> String {
    let end = text
        .lines()
        .position(|l| l.trim() == "endheader")
        .expect("endheader");
    let lines: Vec<&str> = text.lines().collect();
    let rows: Vec<&str> = lines[end + 2..]
        .iter()
        .copied()
        .filter(|l| {
            l.split_whitespace()
                .next()
                .and_then(|t| t.parse::<f64>().ok())
                .is_some_and(|t| (from..to).contains(&t))
        })
        .collect();
    let mut out: Vec<String> = lines[..end + 2]
        .iter()
        .map(|l| {
            if l.starts_with("nRows") {
                format!("nRows {}", rows.len())
            } else {
                l.to_string()
            }
        })
        .collect();
    out.extend(rows.iter().map(|r| r.to_string()));
    out.join("\n") + "\n"
}

/// A short walking trial folder in `dir`: right stance from 1.4 s to `end` s.
pub fn short_walk(dir: &Path, end: f64) {
    std::fs::create_dir_all(dir).expect("trial folder");
    let src = project("trials/lenhart2015_walk");
    let read = |f: &str| std::fs::read_to_string(src.join(f)).expect(f);
    let model = project("models/lenhart2015")
        .display()
        .to_string()
        .replace('\\', "/");
    let toml: String = read("trial.toml")
        .lines()
        .map(|l| {
            if l.starts_with("model =") {
                format!("model = \"{model}\"\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let write = |f: &str, text: String| std::fs::write(dir.join(f), text).expect(f);
    write("trial.toml", toml);
    write("static1.trc", cut_trc(&read("static1.trc"), 0.0, 0.2));
    write(
        "overground_17.trc",
        cut_trc(&read("overground_17.trc"), 1.4, end),
    );
    // The loads a little beyond the markers, as a lab records them.
    write(
        "overground_17_grf.mot",
        cut_mot(&read("overground_17_grf.mot"), 1.35, end + 0.05),
    );
    write(
        "overground_17_ext_loads.xml",
        read("overground_17_ext_loads.xml"),
    );
}
