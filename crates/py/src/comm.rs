//! A Python object (softgrain.parallel.MpiComm) as the core's `Comm`: the
//! core asks for bytes to be moved, mpi4py moves them.

use pyo3::prelude::*;
use pyo3::types::PyBytes;
use softgrain_core::error::SolverError;
use softgrain_core::parallel::Comm;

pub struct PyComm {
    pub object: Py<PyAny>,
    pub rank: usize,
    pub size: usize,
}

fn failed(e: PyErr) -> SolverError {
    SolverError::Communication { message: e.to_string() }
}

fn to_bytes(list: Bound<'_, PyAny>) -> PyResult<Vec<Vec<u8>>> {
    list.try_iter()?.map(|b| Ok(b?.cast_into::<PyBytes>()?.as_bytes().to_vec())).collect()
}

impl Comm for PyComm {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn exchange(
        &mut self,
        send_to: &[usize],
        payloads: Vec<Vec<u8>>,
        recv_from: &[usize],
    ) -> Result<Vec<Vec<u8>>, SolverError> {
        Python::attach(|py| {
            let payloads: Vec<Bound<PyBytes>> = payloads.iter().map(|p| PyBytes::new(py, p)).collect();
            let got =
                self.object.bind(py).call_method1("exchange", (send_to.to_vec(), payloads, recv_from.to_vec()))?;
            to_bytes(got)
        })
        .map_err(failed)
    }

    fn allgather(&mut self, payload: Vec<u8>) -> Result<Vec<Vec<u8>>, SolverError> {
        Python::attach(|py| to_bytes(self.object.bind(py).call_method1("allgather", (PyBytes::new(py, &payload),))?))
            .map_err(failed)
    }
}
