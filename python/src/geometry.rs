//! `Se2` and `StampedTransform` for Python: the Rust types inside, so every operation is the
//! Rust one (`@` is `*`, `inverse`, `matrix` is `to_matrix`).

use frametree::{Se2, Stamp, StampedTransform};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;
use pyo3::pyclass::CompareOp;

use crate::args;

/// A rigid motion of the plane: a rotation by ``theta`` followed by the translation
/// ``(x, y)``. With ``a_from_b`` naming, ``a_from_c = a_from_b @ b_from_c``.
///
/// ``theta`` is in (-pi, pi]; the rotation is stored as (cos, sin), so composing never drifts.
/// Equality (``==``) is exact; compare results of arithmetic with ``approx_eq``.
#[pyclass(frozen, name = "Se2", module = "frametree", from_py_object)]
#[derive(Clone, Copy)]
pub struct PySe2(pub Se2);

#[pymethods]
impl PySe2 {
    #[new]
    #[pyo3(signature = (x = 0.0, y = 0.0, theta = 0.0))]
    fn new(x: f64, y: f64, theta: f64) -> PySe2 {
        PySe2(Se2::new(x, y, theta))
    }

    /// The identity: no rotation, no translation.
    #[staticmethod]
    fn identity() -> PySe2 {
        PySe2(Se2::identity())
    }

    /// From a translation and the cosine and sine of the angle (normalised).
    #[staticmethod]
    fn from_cos_sin(x: f64, y: f64, cos: f64, sin: f64) -> PySe2 {
        PySe2(Se2::from_cos_sin(x, y, cos, sin))
    }

    /// The translation's x.
    #[getter]
    fn x(&self) -> f64 {
        self.0.x()
    }

    /// The translation's y.
    #[getter]
    fn y(&self) -> f64 {
        self.0.y()
    }

    /// The angle in radians, in (-pi, pi].
    #[getter]
    fn theta(&self) -> f64 {
        self.0.theta()
    }

    /// cos(theta).
    #[getter]
    fn cos(&self) -> f64 {
        self.0.cos()
    }

    /// sin(theta).
    #[getter]
    fn sin(&self) -> f64 {
        self.0.sin()
    }

    /// ``b_from_a`` for ``a_from_b``: ``t @ t.inverse()`` is the identity.
    fn inverse(&self) -> PySe2 {
        PySe2(self.0.inverse())
    }

    /// Composition: ``a_from_b @ b_from_c == a_from_c``.
    fn __matmul__(&self, other: PySe2) -> PySe2 {
        PySe2(self.0 * other.0)
    }

    /// The 3x3 homogeneous matrix ``[[c, -s, x], [s, c, y], [0, 0, 1]]`` as a numpy array.
    fn matrix<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let m = self.0.to_matrix();
        Array2::from_shape_fn((3, 3), |(r, c)| m[(r, c)]).into_pyarray(py)
    }

    /// The point ``(x, y)`` of the source frame, expressed in the target frame.
    fn transform_point(&self, x: f64, y: f64) -> (f64, f64) {
        let p = self.0.transform_point(frametree::nalgebra::Point2::new(x, y));
        (p.x, p.y)
    }

    /// The motion a fraction ``s`` of the way from ``self`` to ``other`` (0: self, 1: other):
    /// translation linear, rotation along the shortest arc, as lookups interpolate.
    fn interpolate(&self, other: PySe2, s: f64) -> PySe2 {
        PySe2(self.0.interpolate(&other.0, s))
    }

    /// Whether the translations differ by at most ``eps`` and the angles by at most ``eps``
    /// radians.
    #[pyo3(signature = (other, eps = 1e-9))]
    fn approx_eq(&self, other: PySe2, eps: f64) -> bool {
        self.0.approx_eq(&other.0, eps)
    }

    fn __richcmp__(&self, other: &Bound<'_, PyAny>, op: CompareOp) -> PyResult<Py<PyAny>> {
        let py = other.py();
        let Ok(other) = other.extract::<PySe2>() else { return Ok(py.NotImplemented()) };
        Ok(match op {
            CompareOp::Eq => (self.0 == other.0).into_pyobject(py)?.to_owned().into_any().unbind(),
            CompareOp::Ne => (self.0 != other.0).into_pyobject(py)?.to_owned().into_any().unbind(),
            _ => py.NotImplemented(),
        })
    }

    fn __repr__(&self) -> String {
        format!("Se2(x={:?}, y={:?}, theta={:?})", self.0.x(), self.0.y(), self.0.theta())
    }

    fn __reduce__(&self, py: Python<'_>) -> PyResult<(Py<PyAny>, (f64, f64, f64))> {
        let cls = py.get_type::<PySe2>().into_any().unbind();
        Ok((cls, (self.0.x(), self.0.y(), self.0.theta())))
    }
}

/// ``parent_from_child`` at ``stamp_ns``: the pose of ``child`` in ``parent``. A lookup of
/// ``(target, source)`` returns one with ``parent == target`` and ``child == source``, and the
/// stamp actually used (for ``at=None``: the latest common time).
#[pyclass(frozen, name = "StampedTransform", module = "frametree")]
#[derive(Clone)]
pub struct PyStampedTransform(pub StampedTransform);

#[pymethods]
impl PyStampedTransform {
    #[new]
    fn new(parent: &str, child: &str, stamp_ns: &Bound<'_, PyAny>, transform: PySe2) -> PyResult<Self> {
        let stamp = args::stamp(stamp_ns, "stamp_ns")?;
        Ok(PyStampedTransform(StampedTransform::new(parent, child, stamp, transform.0)))
    }

    /// The frame the transform maps into (a lookup's target).
    #[getter]
    fn parent(&self) -> &str {
        &self.0.parent
    }

    /// The frame the transform maps from (a lookup's source).
    #[getter]
    fn child(&self) -> &str {
        &self.0.child
    }

    /// When it holds, int nanoseconds.
    #[getter]
    fn stamp_ns(&self) -> i64 {
        self.0.stamp.as_nanos()
    }

    /// ``parent_from_child``.
    #[getter]
    fn transform(&self) -> PySe2 {
        PySe2(self.0.transform)
    }

    /// The same transform seen the other way: ``child_from_parent``.
    fn inverse(&self) -> PyStampedTransform {
        PyStampedTransform(self.0.inverse())
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.extract::<PyRef<'_, PyStampedTransform>>().is_ok_and(|o| o.0 == self.0)
    }

    fn __repr__(&self) -> String {
        format!(
            "StampedTransform(parent={:?}, child={:?}, stamp_ns={}, transform={})",
            self.0.parent.as_str(),
            self.0.child.as_str(),
            self.0.stamp.as_nanos(),
            PySe2(self.0.transform).__repr__()
        )
    }
}

impl PyStampedTransform {
    /// A dynamic sample from the Python arguments `(parent, child, stamp_ns, transform)`.
    pub fn sample(
        parent: &str,
        child: &str,
        stamp_ns: &Bound<'_, PyAny>,
        transform: PySe2,
    ) -> PyResult<StampedTransform> {
        Ok(StampedTransform::new(parent, child, args::stamp(stamp_ns, "stamp_ns")?, transform.0))
    }

    /// A static link from the Python arguments `(parent, child, transform)`.
    pub fn fixed(parent: &str, child: &str, transform: PySe2) -> StampedTransform {
        StampedTransform::new(parent, child, Stamp::ZERO, transform.0)
    }
}
