//! Static links from a robot description (URDF, parsed with `urdf-rs`): every fixed joint is a
//! static link parent → child at the joint's origin (xyz, rpy), under the planar rule of
//! [`crate::planar`] with the joint's name in any error; every moving joint is listed as
//! needing a publisher and skipped.

use frametree::{Stamp, StampedTransform};
use urdf_rs::JointType;

use super::{MovingJoint, Problem, Problems, StaticSet};
use crate::planar::{self, Planar};

/// Parses and checks a URDF document (`file` names it in problems).
///
/// # Errors
/// Every problem, the set checked whole.
pub fn parse(file: &str, text: &str, planar: Planar) -> Result<StaticSet, Problems> {
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| Problems(vec![Problem::File { path: file.to_owned(), detail: e.to_string() }]))?;
    let (mut entries, mut moving, mut problems) = (Vec::new(), Vec::new(), Vec::new());
    for joint in &robot.joints {
        let (parent, child) = (joint.parent.link.as_str(), joint.child.link.as_str());
        if joint.joint_type != JointType::Fixed {
            moving.push(MovingJoint {
                name: joint.name.clone(),
                kind: format!("{:?}", joint.joint_type).to_lowercase(),
                parent: parent.to_owned(),
                child: child.to_owned(),
            });
            continue;
        }
        let what = format!("joint {:?} ({parent} -> {child})", joint.name);
        let (xyz, rpy) = (*joint.origin.xyz, *joint.origin.rpy);
        let value = match planar::to_se2(xyz, planar::quaternion(rpy), planar) {
            Ok(v) => v,
            Err(e) => {
                problems.push(Problem::Entry { what, detail: e.to_string() });
                continue;
            }
        };
        let t = StampedTransform::new(parent, child, Stamp::ZERO, value);
        match t.check() {
            Ok(()) => entries.push((what, t)),
            Err(e) => problems.push(Problem::Entry { what, detail: e.to_string() }),
        }
    }
    if entries.is_empty() && problems.is_empty() {
        problems.push(Problem::File { path: file.to_owned(), detail: "no fixed joints".into() });
    }
    StaticSet::checked(entries, moving, problems)
}
