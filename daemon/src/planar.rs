//! The planar rule (3-D transforms made planar) lives in the library, where the bag reader
//! uses it too: [`frametree::planar`]. Re-exported here for the bridge, the URDF loader and
//! the command line.

pub use frametree::planar::*;
