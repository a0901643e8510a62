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
    ] {
        assert!(names.contains(&want), "{want} measured: {names:?}");
    }
    // The in-process baseline is linked only with the `baselines` feature; without it the bench
    // says so rather than dropping the row in silence.
    let baseline = "in process, transforms Registry";
    if cfg!(feature = "baselines") {
        assert!(names.contains(&baseline), "{baseline} measured: {names:?}");
    } else {
        assert!(!names.contains(&baseline), "{names:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("--features baselines"), "the missing baseline is said: {stderr}");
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

#[test]
fn the_stack_scenario_measures_every_system_with_consistent_counts() {
    let dir = TempDir::new("bench-stack");
    let svg = dir.0.join("cpu.svg");
    let out = run(&[
        "bench",
        "--seconds",
        "0.5",
        "--scenarios",
        "stack",
        "--max-listeners",
        "4",
        "--json",
        "--cpu-svg",
        svg.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = report["stack"].as_array().unwrap();
    let systems = ["frametree", "coalesced", "iceoryx2", "socket", "dds"];
    assert_eq!(rows.len(), systems.len() * 2, "N = 1 and 4 for every system: {rows:?}");
    for row in rows {
        let (system, n) = (row["system"].as_str().unwrap(), row["listeners"].as_u64().unwrap());
        assert!(systems.contains(&system) && [1, 4].contains(&n), "{row}");
        let get = |k: &str| row[k].as_u64().unwrap();
        assert!(get("lookups") > 0 && get("failed_lookups") == 0, "every lookup answered: {row}");
        assert_eq!(get("lost"), 0, "nothing lost: {row}");
        assert!(get("sent") > 0 && get("pss_total_kib") > 0, "{row}");
        if ["frametree", "coalesced"].contains(&system) {
            assert!(get("mirror_reserved_kib") > 0 && get("delivered") > 0, "{row}");
        } else {
            // Every listener receives every update: at least a batch each, at most all sent
            // (and the statics) each.
            assert_eq!(get("mirror_reserved_kib"), 0, "{row}");
            assert!(get("delivered") >= 21 * n && get("delivered") <= n * (get("sent") + 200), "{row}");
        }
    }
    let plot = std::fs::read_to_string(&svg).unwrap();
    assert!(plot.contains("<polyline") && plot.contains("DDS") && plot.contains("break-even"), "{plot}");
}
