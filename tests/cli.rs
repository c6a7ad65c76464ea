//! The command line's behaviour: errors as messages (never a backtrace,
//! even with RUST_BACKTRACE set) with exit code 1, a mistyped model folder
//! an error, and a trial without a valid frame a written result with exit
//! code 3 and its flagged frames summarised on stderr.

use std::path::Path;
use std::process::{Command, Output};

mod support;
use support::short_walk;

fn genu(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_genu"))
        .args(args)
        .current_dir(dir)
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("genu runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn errors_are_messages_and_a_trial_without_a_valid_frame_fails() {
    let root = std::env::temp_dir().join(format!("genu_cli_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    short_walk(&root.join("walk"), 1.5);

    let missing = genu(&["run", "no_such_folder"], &root);
    let text = stderr(&missing);
    assert_eq!(missing.status.code(), Some(1), "{text}");
    assert!(
        text.starts_with("Error: ") && text.contains("no_such_folder"),
        "{text}"
    );
    assert!(
        !text.contains("backtrace"),
        "a backtrace for a user error: {text}"
    );

    // trial.toml naming a model folder that does not exist.
    let typo = root.join("typo");
    std::fs::create_dir_all(&typo).expect("typo folder");
    for e in std::fs::read_dir(root.join("walk"))
        .expect("walk")
        .flatten()
    {
        std::fs::copy(e.path(), typo.join(e.file_name())).expect("copy");
    }
    let toml = std::fs::read_to_string(typo.join("trial.toml")).expect("trial.toml");
    let toml: String = toml
        .lines()
        .map(|l| {
            if l.starts_with("model =") {
                "model = \"../modles/lenhart2015\"\n".to_string()
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    std::fs::write(typo.join("trial.toml"), toml).expect("write");
    let o = genu(&["run", "typo", "--out", "typo_out"], &root);
    let text = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{text}");
    assert!(
        text.contains("modles") && text.contains("trial.toml"),
        "{text}"
    );
    assert!(
        !root.join("typo_out").exists(),
        "a run with the wrong model"
    );

    // One Newton iteration at an unreachable tolerance: no frame converges.
    let o = genu(
        &[
            "run",
            "walk",
            "--out",
            "strict",
            "--max-iterations",
            "1",
            "--force-tolerance",
            "1e-12",
            "--moment-tolerance",
            "1e-12",
            "--relative-tolerance",
            "1e-15",
            "--quiet",
        ],
        &root,
    );
    let text = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{text}");
    assert!(o.stdout.is_empty(), "--quiet printed on stdout");
    assert!(
        text.contains("20 of 20 frames flagged, no valid frame")
            && text.contains("20 iteration limit"),
        "{text}"
    );
    assert!(
        root.join("strict/overground_17_fdk_status.csv").is_file(),
        "the flagged results are written"
    );
    let _ = std::fs::remove_dir_all(&root);
}
