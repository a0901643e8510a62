//! `frametree bench --scenarios flood,soak` runs end to end (briefly): the flood's two goals are
//! judged, and the soak's books balance (every update sent is received and accounted for).

mod common;

use common::run;

#[test]
fn flood_and_soak_run_and_the_soak_loses_nothing() {
    let out = run(&["bench", "--seconds", "0.3", "--scenarios", "flood,soak", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let goals = report["goals"].as_array().unwrap();
    let goal = |prefix: &str| {
        goals
            .iter()
            .find(|g| g["goal"].as_str().unwrap().starts_with(prefix))
            .unwrap_or_else(|| panic!("{prefix}"))
    };
    goal("a flooding publisher raises");
    goal("SIGTERM ends the flooded daemon");
    let books = goal("soak: sent = received");
    assert_eq!(books["met"].as_bool(), Some(true), "{books}");
    assert!(goal("soak: the daemon's RSS")["measured"].as_str().unwrap().contains("MiB"));
    let names: Vec<&str> =
        report["latencies"].as_array().unwrap().iter().map(|l| l["name"].as_str().unwrap()).collect();
    for want in ["lookup, no flood", "lookup, under flood", "soak, lookup (4 clients)"] {
        assert!(names.contains(&want), "{want} in {names:?}");
    }
}
