//! Sets of static links read from a file: a robot description (URDF, [`urdf`]) or a plain list
//! (TOML, [`list`]). A set is checked whole before anything is stored, and every problem is
//! listed at once, so that a file goes in entirely or not at all.
//!
//! Checks: every frame name valid, every number finite, no child twice, no link onto itself,
//! no loop within the set, and (against the tree a daemon holds now, [`StaticSet::check_against`])
//! no child already held under another parent and no loop through existing links.

pub mod list;
pub mod urdf;

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use frametree::{Buffer, InsertError, LinkInfo, LinkKind, Stamp, StampedTransform};

use crate::planar::Planar;

/// A joint of a robot description that moves, so it needs a publisher rather than a static link.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MovingJoint {
    /// The joint's name.
    pub name: String,
    /// Its URDF type (`revolute`, `continuous`, ...).
    pub kind: String,
    /// Its parent link.
    pub parent: String,
    /// Its child link.
    pub child: String,
}

impl fmt::Display for MovingJoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "joint {:?} ({}) {} -> {}: needs a publisher",
            self.name, self.kind, self.parent, self.child
        )
    }
}

/// One problem of a set; a set with any is not stored.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Problem {
    /// The file cannot be read or parsed.
    #[error("{path}: {detail}")]
    File {
        /// The file.
        path: String,
        /// What is wrong.
        detail: String,
    },
    /// One entry (a joint, or a `[[link]]`) cannot be a static link.
    #[error("{what}: {detail}")]
    Entry {
        /// Which entry: `joint "name"` or `link 3 (parent -> child)`.
        what: String,
        /// Why.
        detail: String,
    },
    /// The same child twice in the set.
    #[error("{child} is the child of two links ({first} and {second})")]
    TwoParents {
        /// The child.
        child: String,
        /// The first entry naming it.
        first: String,
        /// The second.
        second: String,
    },
    /// The tree already holds the child under another parent.
    #[error(
        "{child} is already a child of {current} in the daemon's tree; the set gives it {given} (remove the old link first)"
    )]
    Reparents {
        /// The child.
        child: String,
        /// Its parent now.
        current: String,
        /// The parent the set gives it.
        given: String,
    },
    /// The tree holds the child as a dynamic (published) link: a static set does not take it over.
    #[error(
        "{child} is a dynamic link in the daemon's tree (published by someone); a static cannot replace it"
    )]
    Dynamic {
        /// The child.
        child: String,
    },
    /// The link would close a loop (within the set, or through links the daemon holds).
    #[error("{parent} -> {child} would close a loop")]
    Loop {
        /// Parent.
        parent: String,
        /// Child.
        child: String,
    },
}

/// The problems of a set, all of them.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct Problems(pub Vec<Problem>);

impl fmt::Display for Problems {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} problem{}; nothing was stored:",
            self.0.len(),
            if self.0.len() == 1 { "" } else { "s" }
        )?;
        for p in &self.0 {
            write!(f, "\n  - {p}")?;
        }
        Ok(())
    }
}

/// A checked set of static links, with the entries they came from.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StaticSet {
    /// The links, in file order.
    pub links: Vec<StampedTransform>,
    /// Where each link came from (same order): `joint "name"` or `link 3`.
    pub sources: Vec<String>,
    /// Moving joints of a robot description: listed, not stored.
    pub moving: Vec<MovingJoint>,
}

impl StaticSet {
    /// Reads `path`: a URDF when it ends in `.urdf` (or `.xml`), a TOML list otherwise.
    ///
    /// # Errors
    /// Every problem of the file, the set checked whole (see the module docs).
    pub fn load(path: &Path, planar: Planar) -> Result<StaticSet, Problems> {
        let is_urdf =
            path.extension().is_some_and(|e| e.eq_ignore_ascii_case("urdf") || e.eq_ignore_ascii_case("xml"));
        let text = std::fs::read_to_string(path).map_err(|e| {
            Problems(vec![Problem::File { path: path.display().to_string(), detail: e.to_string() }])
        })?;
        let file = path.display().to_string();
        if is_urdf { urdf::parse(&file, &text, planar) } else { list::parse(&file, &text) }
    }

    /// Builds a set from entries already converted, checking it whole: the entries' own
    /// problems (`problems`) and the set's (two parents, loops).
    pub(crate) fn checked(
        entries: Vec<(String, StampedTransform)>,
        moving: Vec<MovingJoint>,
        mut problems: Vec<Problem>,
    ) -> Result<StaticSet, Problems> {
        let mut first: HashMap<&str, &str> = HashMap::new();
        for (source, t) in &entries {
            if let Some(prev) = first.insert(t.child.as_str(), source.as_str()) {
                problems.push(Problem::TwoParents {
                    child: t.child.to_string(),
                    first: prev.to_owned(),
                    second: source.clone(),
                });
            }
        }
        problems.extend(loops(&[], &entries));
        if !problems.is_empty() {
            return Err(Problems(problems));
        }
        let (sources, links) = entries.into_iter().unzip();
        Ok(StaticSet { links, sources, moving })
    }

    /// The problems of storing this set into a tree that holds `current` now: children held
    /// under another parent or as dynamic links, and loops through existing links.
    ///
    /// # Errors
    /// Every such problem.
    pub fn check_against(&self, current: &[LinkInfo]) -> Result<(), Problems> {
        let mut problems = Vec::new();
        for t in &self.links {
            let Some(now) = current.iter().find(|l| l.child == t.child) else { continue };
            if now.parent != t.parent {
                problems.push(Problem::Reparents {
                    child: t.child.to_string(),
                    current: now.parent.to_string(),
                    given: t.parent.to_string(),
                });
            } else if now.kind == LinkKind::Dynamic {
                problems.push(Problem::Dynamic { child: t.child.to_string() });
            }
        }
        let entries: Vec<(String, StampedTransform)> =
            self.sources.iter().cloned().zip(self.links.iter().cloned()).collect();
        problems.extend(loops(current, &entries));
        if problems.is_empty() { Ok(()) } else { Err(Problems(problems)) }
    }
}

/// The loops the entries would close, on top of the links `current` (a replica of their
/// parents is built in a scratch [`Buffer`], whose own loop check decides).
fn loops(current: &[LinkInfo], entries: &[(String, StampedTransform)]) -> Vec<Problem> {
    let scratch = Buffer::new();
    for l in current {
        let _ = scratch.insert_static(StampedTransform::new(&l.parent, &l.child, Stamp::ZERO, l.value));
    }
    entries
        .iter()
        .filter_map(|(_, t)| match scratch.insert_static(t.clone()) {
            Err(InsertError::Loop { parent, child }) => Some(Problem::Loop { parent, child }),
            _ => None,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::Se2;

    fn entry(i: usize, parent: &str, child: &str) -> (String, StampedTransform) {
        (format!("link {i}"), StampedTransform::new(parent, child, Stamp::ZERO, Se2::identity()))
    }

    #[test]
    fn two_parents_and_loops_are_all_listed() {
        let entries = vec![entry(1, "a", "b"), entry(2, "b", "d"), entry(3, "d", "a"), entry(4, "c", "b")];
        let Problems(problems) = StaticSet::checked(entries, vec![], vec![]).unwrap_err();
        assert!(problems.iter().any(|p| matches!(p, Problem::TwoParents { child, .. } if child == "b")));
        assert!(
            problems
                .iter()
                .any(|p| matches!(p, Problem::Loop { parent, child } if parent == "d" && child == "a"))
        );
    }

    #[test]
    fn checked_against_the_tree_refuses_reparenting_and_loops_through_it() {
        let set =
            StaticSet::checked(vec![entry(1, "base", "laser"), entry(2, "laser", "map")], vec![], vec![])
                .unwrap();
        let held = |parent: &str, child: &str| LinkInfo {
            child: child.into(),
            parent: parent.into(),
            kind: LinkKind::Static,
            samples: 1,
            oldest: None,
            newest: Stamp::ZERO,
            value: Se2::identity(),
            inserts: 1,
            pruned: 0,
        };
        assert!(set.check_against(&[held("base", "laser")]).is_ok(), "the same parent again is an update");
        let Problems(p) = set.check_against(&[held("mount", "laser"), held("map", "base")]).unwrap_err();
        assert!(
            p.iter().any(|p| matches!(p, Problem::Reparents { current, .. } if current == "mount")),
            "{p:?}"
        );
        assert!(p.iter().any(|p| matches!(p, Problem::Loop { .. })), "{p:?}");
        let published = LinkInfo { kind: LinkKind::Dynamic, ..held("base", "laser") };
        let Problems(p) = set.check_against(&[published]).unwrap_err();
        assert!(matches!(&p[..], [Problem::Dynamic { child }] if child == "laser"), "{p:?}");
    }
}
