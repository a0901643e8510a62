//! A plain list of static links in TOML, for rigs without a robot description:
//!
//! ```toml
//! # statics.toml: parent_from_child of each link; metres and radians
//! [[link]]
//! parent = "base_link"
//! child = "laser"
//! x = 0.25
//! y = 0.0
//! theta = 0.0
//! ```
//!
//! Unknown keys are errors (a typo must not silently become 0), every number must be finite.

use frametree::{Se2, Stamp, StampedTransform};
use serde::Deserialize;

use super::{Problem, Problems, StaticSet};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    link: Vec<Entry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    parent: String,
    child: String,
    x: f64,
    y: f64,
    theta: f64,
}

/// Parses and checks a TOML list (`file` names it in problems).
///
/// # Errors
/// Every problem, the set checked whole.
pub fn parse(file: &str, text: &str) -> Result<StaticSet, Problems> {
    let parsed: File = toml::from_str(text)
        .map_err(|e| Problems(vec![Problem::File { path: file.to_owned(), detail: e.to_string() }]))?;
    let (mut entries, mut problems) = (Vec::new(), Vec::new());
    for (i, e) in parsed.link.into_iter().enumerate() {
        let what = format!("link {} ({} -> {})", i + 1, e.parent, e.child);
        let t = StampedTransform::new(&e.parent, &e.child, Stamp::ZERO, Se2::new(e.x, e.y, e.theta));
        match t.check() {
            Ok(()) => entries.push((what, t)),
            Err(error) => problems.push(Problem::Entry { what, detail: error.to_string() }),
        }
    }
    if entries.is_empty() && problems.is_empty() {
        problems.push(Problem::File { path: file.to_owned(), detail: "no [[link]] entries".into() });
    }
    StaticSet::checked(entries, Vec::new(), problems)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_list_is_read_in_order() {
        let set = parse(
            "s.toml",
            "[[link]]\nparent = \"base\"\nchild = \"laser\"\nx = 0.25\ny = -1\ntheta = 0.5\n\
             [[link]]\nparent = \"base\"\nchild = \"imu\"\nx = 0\ny = 0\ntheta = 0\n",
        )
        .expect("valid");
        assert_eq!(set.links.len(), 2);
        assert_eq!((set.links[0].parent.as_str(), set.links[0].child.as_str()), ("base", "laser"));
        assert!(set.links[0].transform.approx_eq(&Se2::new(0.25, -1.0, 0.5), 1e-12));
    }

    #[test]
    fn every_problem_is_listed() {
        let Problems(p) = parse(
            "s.toml",
            "[[link]]\nparent = \"base\"\nchild = \"base\"\nx = 0\ny = 0\ntheta = 0\n\
             [[link]]\nparent = \"base\"\nchild = \"bad name\"\nx = 0\ny = 0\ntheta = 0\n\
             [[link]]\nparent = \"base\"\nchild = \"far\"\nx = inf\ny = 0\ntheta = 0\n",
        )
        .unwrap_err();
        assert_eq!(p.len(), 3, "{p:?}");
        assert!(p.iter().all(|p| matches!(p, Problem::Entry { .. })));
    }

    #[test]
    fn typos_and_missing_keys_are_errors() {
        for text in [
            "[[link]]\nparent = \"a\"\nchild = \"b\"\nx = 0\ny = 0\ntheta = 0\nz = 1\n",
            "[[link]]\nparent = \"a\"\n",
            "",
        ] {
            assert!(
                matches!(parse("s.toml", text), Err(Problems(p)) if matches!(p[0], Problem::File { .. })),
                "{text:?}"
            );
        }
    }
}
