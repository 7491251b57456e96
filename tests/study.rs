//! `study seed` end to end: runs the chapter-4 and chapter-5 cases of the project's copy of
//! the seed file and the control comparison into a fresh temporary directory and checks every
//! promised file is there and non-empty.

use std::path::PathBuf;

fn unique_dir(name: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    std::env::temp_dir().join(format!("ptc-brake-{name}-{}-{nanos}", std::process::id()))
}

#[test]
fn study_seed_writes_tables_traces_and_figures() {
    let out = unique_dir("study-seed");
    let cases = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/seed-cases.json");
    ptc_brake::study::seed::run(Some(&cases), &out).unwrap();

    for f in ["summary.csv", "checks.csv", "summary.md", "comparison.csv", "comparison.md"] {
        let len = std::fs::metadata(out.join(f)).unwrap().len();
        assert!(len > 0, "{f} is empty");
    }
    let svgs: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "svg"))
        .collect();
    assert!(svgs.len() >= 15, "expected the chapter-4, chapter-5 and comparison figures, got {svgs:?}");
    for svg in &svgs {
        let text = std::fs::read_to_string(svg).unwrap();
        assert!(text.starts_with("<svg") && text.contains("<text"), "{} has no labels", svg.display());
    }
    for id in
        ["ch4.3-slack", "ch4.5.1-loaded", "ch4.5.3-speeds", "ch4.5.5-mu0.4-all-notches", "ch5.4.1-dc", "ch5.4.2-ac"]
    {
        let trace = std::fs::read_to_string(out.join(format!("trace_{id}.csv"))).unwrap();
        assert!(trace.lines().count() > 10, "trace of {id} is nearly empty");
    }

    // Every chapter-4 case has a row in checks.csv, and none failed to evaluate.
    let checks = std::fs::read_to_string(out.join("checks.csv")).unwrap();
    assert_eq!(checks.lines().filter(|l| l.starts_with("ch4")).count(), 11);
    assert_eq!(checks.lines().filter(|l| l.starts_with("ch5")).count(), 4);
    assert!(!checks.contains("not evaluated"), "{checks}");
    // The chapter-5 traces carry the controller's signals.
    let trace = std::fs::read_to_string(out.join("trace_ch5.4.1-dc.csv")).unwrap();
    assert!(trace.lines().next().unwrap().contains("reference_output"));

    // The comparison has a row per control and adhesion: two MRAC arrangements, PID (run or
    // reported as unavailable) and three notches.
    let comparison = std::fs::read_to_string(out.join("comparison.csv")).unwrap();
    assert_eq!(comparison.lines().count(), 1 + 2 * 6, "{comparison}");

    std::fs::remove_dir_all(&out).unwrap();
}
