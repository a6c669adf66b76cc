//! `NativeRenderer`: `rgb_array` frames of a `NativeEnv`, drawn in software
//! by the library's renderer (the scene `cpsbench render` and the recordings
//! show), returned as `H × W × 3` uint8 arrays.

use std::sync::Mutex;

use numpy::{PyArray1, PyArray3, PyArrayMethods};
use pyo3::prelude::*;

use cpsbench::render::Renderer;

use crate::env::NativeEnv;
use crate::guard::{guarded, try_lock};

/// Draws frames of one plant (see `CpsbenchEnv.render`).
#[pyclass(module = "cpsbench._native", frozen)]
pub struct NativeRenderer {
    inner: Mutex<Renderer>,
}

#[pymethods]
impl NativeRenderer {
    /// `NativeRenderer(plant, backend, width, height)`.
    #[new]
    fn new(plant: &str, backend: &str, width: u32, height: u32) -> PyResult<Self> {
        guarded("NativeRenderer()", || {
            let spec = crate::resolve(plant)?;
            let backend = crate::backend(backend)?;
            let r = Renderer::new(&spec, backend, width, height).map_err(crate::value_error)?;
            Ok(NativeRenderer {
                inner: Mutex::new(r),
            })
        })
    }

    /// The frame of `env`'s current state: `height × width × 3` uint8, RGB.
    fn draw<'py>(&self, py: Python<'py>, env: &NativeEnv) -> PyResult<Bound<'py, PyArray3<u8>>> {
        guarded("NativeRenderer.draw", || {
            let mut r = try_lock(&self.inner, "this renderer")?;
            let (w, h) = (r.width() as usize, r.height() as usize);
            let rgb = env.with_env("render", |e| {
                r.draw(e).map(<[u8]>::to_vec).map_err(crate::value_error)
            })?;
            PyArray1::from_vec(py, rgb).reshape([h, w, 3])
        })
    }
}
