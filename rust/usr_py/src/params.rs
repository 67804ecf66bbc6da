//! `param_specs()`: the core's table of run-time parameters (`usr_core::sim::params::PARAMS`)
//! as plain Python data; `usr_gym.param_specs()` wraps each row in a frozen dataclass.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use usr_core::sim::params::PARAMS;

/// Every parameter settable per robot at run time, one dict per row in table order: `key`,
/// `section`, `field`, `name`, `unit`, `kind` (`"real"` or `"bool"`), the allowed range
/// (`lo`, `hi`, `lo_open`, `hi_open` and `allowed` in words), `action` (`None` or a dict
/// `lo`, `hi`, `scale`), `default` and `paper` (floats or `None`), `paper_source` and
/// `description`.
#[pyfunction]
pub fn param_specs(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    PARAMS
        .iter()
        .map(|s| {
            let d = PyDict::new(py);
            d.set_item("key", s.key)?;
            d.set_item("section", s.section().name())?;
            d.set_item("field", s.field())?;
            d.set_item("name", s.name)?;
            d.set_item("unit", s.unit)?;
            d.set_item("kind", s.kind.name())?;
            d.set_item("lo", s.range.lo)?;
            d.set_item("hi", s.range.hi)?;
            d.set_item("lo_open", s.range.lo_open)?;
            d.set_item("hi_open", s.range.hi_open)?;
            d.set_item("allowed", s.range.to_string())?;
            match s.action {
                Some(a) => {
                    let ad = PyDict::new(py);
                    ad.set_item("lo", a.lo)?;
                    ad.set_item("hi", a.hi)?;
                    ad.set_item("scale", a.scale.name())?;
                    d.set_item("action", ad)?;
                }
                None => d.set_item("action", py.None())?,
            }
            d.set_item("default", s.default_value())?;
            d.set_item("paper", s.paper.map(|p| p.value))?;
            d.set_item("paper_source", s.paper.map(|p| p.source))?;
            d.set_item("description", s.description)?;
            Ok(d)
        })
        .collect()
}
