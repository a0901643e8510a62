//! `frametree bench` runs end to end (briefly), with every baseline, and reports goals.

mod common;

use common::{TempDir, run};

#[test]
fn a_short_bench_measures_every_path_and_judges_the_goals() {
    let dir = TempDir::new("bench");
    let svg = dir.0.join("bench.svg");
    let out = run(&[
        "bench",
        "--seconds",
        "0.2",
        "--scenarios",
        "lookup,stream,ingest,inprocess",
        "--json",
        "--svg",
        svg.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<&str> =
        report["latencies"].as_array().unwrap().iter().map(|l| l["name"].as_str().unwrap()).collect();
    for want in [
        "lookup, frametree, spin",
        "lookup, frametree, blocking",
        "lookup, raw iceoryx2, spin",
        "lookup, raw iceoryx2, blocking",
        "lookup, unix socket",
        "stream, frametree",
        "stream, raw iceoryx2 pub/sub",
        "in process, frametree Buffer",
        "in process, transforms Registry",
    ] {
        assert!(names.contains(&want), "{want} measured: {names:?}");
    }
    for l in report["latencies"].as_array().unwrap() {
        assert!(l["n"].as_u64().unwrap() > 0 && l["p50_us"].as_f64().unwrap() > 0.0, "{l}");
    }
    let ingest = &report["throughputs"][0];
    assert_eq!(ingest["lost"].as_u64(), Some(0), "zero loss: {ingest}");
    assert!(ingest["per_second"].as_f64().unwrap() > 1000.0);
    assert!(report["goals"].as_array().unwrap().len() >= 7, "every goal judged");
    let plot = std::fs::read_to_string(&svg).unwrap();
    assert!(plot.contains("<polyline") && plot.contains("lookup, unix socket"));
}
