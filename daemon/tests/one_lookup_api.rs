//! The one lookup API ([`TransformSource`]) over a real daemon: an in-process `Buffer` fed the
//! same transforms, a `Client` of the daemon and a `MirrorReader` of its mirror give the same
//! answer to every call of the trait (transforms, errors, chains, latest common times, frames),
//! through the same generic code.

mod common;

use common::{Daemon, client, unique_root};
use frametree::ipc::names::Names;
use frametree::mirror::MirrorReader;
use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};

/// Every answer a source gives to a fixed set of questions, its lookup errors kept as answers
/// (any other error fails the test: the tree must be readable).
fn answers<S: TransformSource>(source: &S) -> Vec<String> {
    fn kept<T: std::fmt::Debug, S: TransformSource>(r: Result<T, S::Error>) -> String {
        match r {
            Ok(t) => format!("{t:?}"),
            Err(e) => match S::lookup_error(&e) {
                Some(lookup) => format!("{lookup:?}"),
                None => panic!("the tree cannot be read: {e}"),
            },
        }
    }
    let frames = ["map", "odom", "base", "laser", "gps", "nowhere", "bad frame"];
    let stamps = [
        At::Latest,
        At::Stamp(Stamp::from_nanos(15)),
        At::Stamp(Stamp::from_nanos(99)),
        At::Stamp(Stamp::ZERO),
    ];
    let mut out = vec![format!("frames: {}", kept::<_, S>(source.frames()))];
    for target in frames {
        for from in frames {
            let common = kept::<_, S>(source.latest_common_time(target, from));
            out.push(format!("latest_common_time({target}, {from}): {common}"));
            for at in stamps {
                let q = format!("({target}, {from}, {at:?})");
                out.push(format!("lookup{q}: {}", kept::<_, S>(source.lookup(target, from, at))));
                out.push(format!("can_lookup{q}: {}", kept::<_, S>(source.can_lookup(target, from, at))));
                out.push(format!("chain{q}: {}", kept::<_, S>(source.chain(target, from, at))));
                let between = source.lookup_between(target, at, from, At::Latest, "odom");
                out.push(format!("lookup_between{q}: {}", kept::<_, S>(between)));
            }
        }
    }
    out
}

/// The first answer in which `got` differs from `expected`.
fn first_difference(got: &[String], expected: &[String]) -> Option<(String, String)> {
    let differs = got.iter().zip(expected).find(|(g, e)| g != e).map(|(g, e)| (g.clone(), e.clone()));
    differs.or_else(|| (got.len() != expected.len()).then(|| ("a length".into(), "another".into())))
}

#[test]
fn a_buffer_a_client_and_a_mirror_reader_answer_every_lookup_alike() {
    let daemon = Daemon::start(&unique_root("one-lookup-api"), &[]);
    let c = client(&daemon.root);
    let local = Buffer::new();
    let statics = [("map", "odom", Se2::new(1.0, 2.0, 0.5)), ("base", "laser", Se2::new(0.2, 0.0, 3.1))];
    for (parent, child, pose) in statics {
        let t = StampedTransform::new(parent, child, Stamp::ZERO, pose);
        c.insert_static(&t).unwrap();
        local.insert_static(t).unwrap();
    }
    for (stamp, x) in [(10, 0.0), (20, 1.0), (30, 1.5)] {
        let t = StampedTransform::new("odom", "base", Stamp::from_nanos(stamp), Se2::new(x, 0.1, x / 3.0));
        c.insert(&t).unwrap();
        local.insert(t).unwrap();
    }
    // A second tree, not connected to the first.
    let gps = StampedTransform::new("earth", "gps", Stamp::from_nanos(12), Se2::identity());
    c.insert(&gps).unwrap();
    local.insert(gps).unwrap();

    let reader = MirrorReader::open(&Names::new(&daemon.root).unwrap().mirror_path()).unwrap();
    let expected = answers(&local);
    assert_eq!(first_difference(&answers(&c), &expected), None, "the client");
    assert_eq!(first_difference(&answers(&reader), &expected), None, "the mirror reader");
    // The questions reach every kind of answer, so equal lists are not equal by emptiness.
    let joined = expected.join("\n");
    for kind in
        ["UnknownFrame", "InvalidFrame", "NotConnected", "Extrapolation", "true", "false", "\"laser\""]
    {
        assert!(joined.contains(kind), "no answer shows {kind}");
    }
}
