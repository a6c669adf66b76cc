//! `NativeRenderer`: `rgb_array` frames of a `NativeEnv`, drawn in software
//! by the library's renderer (the scene `cpsbench render` and the recordings
//! show), returned as `H × W × 3` uint8 arrays.

use std::sync::Mutex;

use numpy::{PyArray1, PyArray3, PyArrayMethods};
use pyo3::prelude::*;

use cpsbench::render::Renderer;

use crate::env::NativeEnv;
use crate::guard::{guarded, try_lock};
use crate::vector::NativeVecEnv;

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

    /// The frames of sub-envs `indices` of `vec` (all of them when `None`),
    /// each `height × width × 3` uint8, drawn with the GIL released.
    #[pyo3(signature = (vec, indices=None))]
    fn draw_vec<'py>(
        &self,
        py: Python<'py>,
        vec: &NativeVecEnv,
        indices: Option<Vec<usize>>,
    ) -> PyResult<Vec<Bound<'py, PyArray3<u8>>>> {
        let frames = guarded("NativeRenderer.draw_vec", || {
            let mut guard = try_lock(&self.inner, "this renderer")?;
            let r = &mut *guard;
            vec.read_mut(py, "render", move |v| {
                let all: Vec<usize> = indices.unwrap_or_else(|| (0..v.len()).collect());
                all.into_iter()
                    .map(|i| match r.draw_sub(v, i) {
                        Some(f) => f.map(<[u8]>::to_vec).map_err(crate::value_error),
                        None => Err(pyo3::exceptions::PyIndexError::new_err(format!(
                            "sub-env {i} of {}",
                            v.len()
                        ))),
                    })
                    .collect::<PyResult<Vec<Vec<u8>>>>()
            })?
        })?;
        let (w, h) = {
            let r = try_lock(&self.inner, "this renderer")?;
            (r.width() as usize, r.height() as usize)
        };
        frames
            .into_iter()
            .map(|f| PyArray1::from_vec(py, f).reshape([h, w, 3]))
            .collect()
    }
}
