//! Bindings of `robocook-graph`: the GNN's graphs, sampling, normals and the metrics' batched forms.
// Binding signatures return tuples of numpy arrays, as the Python side unpacks them.
#![allow(clippy::type_complexity)]
use crate::{metric_err, points_arg, to_numpy};
use nalgebra::{Point3, Vector3};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use robocook_graph::{EdgeIndex, GraphParams, Scene};

/// Reads a `(B, N, 3)` float32 array into `B` clouds.
fn batch_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<Point3<f32>>>> {
    let arr: PyReadonlyArray3<'_, f32> = obj.extract().map_err(|_| {
        PyValueError::new_err(format!("{name}: expected a numpy array of shape (B, N, 3) and dtype float32"))
    })?;
    let s = arr.shape();
    if s[2] != 3 {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape (B, N, 3), got ({}, {}, {})",
            s[0], s[1], s[2]
        )));
    }
    let v = arr.as_array();
    Ok(v.outer_iter().map(|c| c.rows().into_iter().map(|r| Point3::new(r[0], r[1], r[2])).collect()).collect())
}

/// The graph parameters both builders take (checked by `robocook-graph` itself).
fn graph_params(dough_radius: f32, tool_radius: f32, max_tool_neighbors: usize, self_loops: bool) -> GraphParams {
    GraphParams { dough_radius_m: dough_radius, tool_radius_m: tool_radius, max_tool_neighbors, self_loops }
}

fn indices<'py>(py: Python<'py>, idx: &[usize]) -> Bound<'py, PyArray1<i64>> {
    PyArray1::from_vec(py, idx.iter().map(|&i| i as i64).collect())
}

/// A `(2, E)` int64 array of the edges `ei` holds.
fn edge_index_array<'py>(py: Python<'py>, ei: EdgeIndex) -> PyResult<Bound<'py, PyArray2<i64>>> {
    let e = ei.len();
    PyArray1::from_vec(py, ei.data).reshape([2, e])
}

/// Graph of one scene: (edge_index (2, E) int64, n_dough_edges, edge_attr (E, D) float32 or None).
/// Edge features need the node groups: dough 0, floor 1, tool particle t in group 2 + tool_groups[t].
/// All arguments positional: keywords cost ~2 us a call here, 2-3% of a 300 + 200 particle graph.
#[pyfunction]
#[pyo3(signature = (dough, tool, floor, dough_radius, tool_radius, max_tool_neighbors, self_loops, tool_groups, normals, features))]
#[allow(clippy::too_many_arguments)]
pub fn radius_graph<'py>(
    py: Python<'py>,
    dough: &Bound<'py, PyAny>,
    tool: &Bound<'py, PyAny>,
    floor: &Bound<'py, PyAny>,
    dough_radius: f32,
    tool_radius: f32,
    max_tool_neighbors: usize,
    self_loops: bool,
    tool_groups: Option<PyReadonlyArray1<'py, i64>>,
    normals: Option<&Bound<'py, PyAny>>,
    features: bool,
) -> PyResult<(Bound<'py, PyArray2<i64>>, usize, Option<Bound<'py, PyArray2<f32>>>)> {
    let (d, t, f) = (points_arg("dough", dough)?, points_arg("tool", tool)?, points_arg("floor", floor)?);
    let params = graph_params(dough_radius, tool_radius, max_tool_neighbors, self_loops);
    let scene = Scene { dough: &d, tool: &t, floor: &f };
    if !features {
        let ei = py.detach(|| robocook_graph::edge_index(std::slice::from_ref(&scene), &params)).map_err(metric_err)?;
        let n_dough_edges = ei.n_dough_edges[0];
        return Ok((edge_index_array(py, ei)?, n_dough_edges, None));
    }
    let g = py.detach(|| robocook_graph::radius_graph(&scene, &params)).map_err(metric_err)?;
    let tg: Vec<i64> = match &tool_groups {
        Some(a) => a.as_array().to_vec(),
        None => vec![0; t.len()],
    };
    if tg.len() != t.len() || tg.iter().any(|&x| x < 0) {
        return Err(PyValueError::new_err(format!(
            "tool_groups: expected {} non-negative entries, got {}",
            t.len(),
            tg.len()
        )));
    }
    let n_groups = 2 + tg.iter().max().map_or(0, |&m| m as usize + 1);
    let groups: Vec<u32> = std::iter::repeat_n(0u32, d.len())
        .chain(std::iter::repeat_n(1, f.len()))
        .chain(tg.iter().map(|&x| 2 + x as u32))
        .collect();
    let pos: Vec<Point3<f32>> = d.iter().chain(&f).chain(&t).cloned().collect();
    let nrm: Option<Vec<Vector3<f32>>> =
        normals.map(|n| points_arg("normals", n)).transpose()?.map(|v| v.into_iter().map(|p| p.coords).collect());
    let (flat, dim) = g.edge_features(&pos, nrm.as_deref(), &groups, n_groups).map_err(crate::metric_err)?;
    let attr = PyArray1::from_vec(py, flat).reshape([g.len(), dim])?;
    let ei = g.senders.iter().chain(&g.receivers).map(|&x| x as i64).collect();
    let ei = EdgeIndex { data: ei, ptr: vec![0, g.len()], n_dough_edges: vec![g.n_dough_edges] };
    Ok((edge_index_array(py, ei)?, g.n_dough_edges, Some(attr)))
}

/// Graphs of a batch of scenes (dough (B, N, 3), tool (B, M, 3), floor (F, 3) shared), built in parallel and
/// concatenated as a PyTorch Geometric batch: (edge_index (2, E) int64 with node offsets b * (N + F + M),
/// edge_ptr (B + 1,) int64: the edges of scene b are edge_ptr[b]..edge_ptr[b + 1]).
#[pyfunction]
#[pyo3(signature = (dough, tool, floor, *, dough_radius, tool_radius, max_tool_neighbors, self_loops))]
#[allow(clippy::too_many_arguments)]
pub fn radius_graph_batch<'py>(
    py: Python<'py>,
    dough: &Bound<'py, PyAny>,
    tool: &Bound<'py, PyAny>,
    floor: &Bound<'py, PyAny>,
    dough_radius: f32,
    tool_radius: f32,
    max_tool_neighbors: usize,
    self_loops: bool,
) -> PyResult<(Bound<'py, PyArray2<i64>>, Bound<'py, PyArray1<i64>>)> {
    let (d, t, f) = (batch_arg("dough", dough)?, batch_arg("tool", tool)?, points_arg("floor", floor)?);
    if d.len() != t.len() {
        return Err(PyValueError::new_err(format!("dough has {} scenes, tool {}", d.len(), t.len())));
    }
    let params = graph_params(dough_radius, tool_radius, max_tool_neighbors, self_loops);
    let ei = py.detach(|| {
        let scenes: Vec<Scene<'_>> = d.iter().zip(&t).map(|(d, t)| Scene { dough: d, tool: t, floor: &f }).collect();
        robocook_graph::edge_index(&scenes, &params)
    });
    let ei = ei.map_err(metric_err)?;
    let ptr = ei.ptr.iter().map(|&p| p as i64).collect();
    Ok((edge_index_array(py, ei)?, PyArray1::from_vec(py, ptr)))
}

/// Farthest-point sampling: k indices (int64), the start drawn from the seed.
#[pyfunction]
pub fn fps<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    k: usize,
    seed: u64,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let p = points_arg("points", points)?;
    let idx = py.detach(|| robocook_graph::fps::fps(&p, k, seed)).map_err(metric_err)?;
    Ok(indices(py, &idx))
}

/// Poisson-disk sampling of a point set: n indices (int64).
#[pyfunction]
#[pyo3(signature = (points, n, area=None))]
pub fn poisson_disk<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    n: usize,
    area: Option<f32>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let p = points_arg("points", points)?;
    let idx = py.detach(|| robocook_graph::sampling::poisson_disk(&p, n, area)).map_err(metric_err)?;
    Ok(indices(py, &idx))
}

/// Ball query: (C, k) int64 indices of points within radius of each centre.
#[pyfunction]
pub fn ball_query<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    centers: &Bound<'py, PyAny>,
    radius: f32,
    k: usize,
) -> PyResult<Bound<'py, PyArray2<i64>>> {
    let (p, c) = (points_arg("points", points)?, points_arg("centers", centers)?);
    let idx = py.detach(|| robocook_graph::sampling::ball_query(&p, &c, radius, k)).map_err(metric_err)?;
    indices(py, &idx).reshape([c.len(), k])
}

/// Outward PCA normals of a particle set (N, 3) float32.
#[pyfunction]
pub fn normals<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    radius: f32,
    k: usize,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let p = points_arg("points", points)?;
    let n = py.detach(|| robocook_graph::normals::particle_normals(&p, radius, k)).map_err(metric_err)?;
    to_numpy(py, &n.into_iter().map(Point3::from).collect::<Vec<_>>())
}

/// CD of top-surface normals.
#[pyfunction]
pub fn normal_chamfer(py: Python<'_>, a: &Bound<'_, PyAny>, b: &Bound<'_, PyAny>) -> PyResult<f64> {
    let (a, b) = (points_arg("a", a)?, points_arg("b", b)?);
    py.detach(|| robocook_graph::metrics::normal_chamfer(&a, &b)).map_err(metric_err)
}

fn pairs_arg(a: &Bound<'_, PyAny>, b: &Bound<'_, PyAny>) -> PyResult<(Vec<Vec<Point3<f32>>>, Vec<Vec<Point3<f32>>>)> {
    let (a, b) = (batch_arg("a", a)?, batch_arg("b", b)?);
    if a.len() != b.len() {
        return Err(PyValueError::new_err(format!("a has {} clouds, b {}", a.len(), b.len())));
    }
    Ok((a, b))
}

/// Batched metric by name over (B, N, 3) and (B, M, 3): (B,) float64.
#[pyfunction]
pub fn metric_batch<'py>(
    py: Python<'py>,
    which: &str,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (a, b) = pairs_arg(a, b)?;
    let pairs: Vec<(&[Point3<f32>], &[Point3<f32>])> = a.iter().zip(&b).map(|(x, y)| (&x[..], &y[..])).collect();
    let r = match which {
        "chamfer" => py.detach(|| robocook_graph::metrics::chamfer_batch(&pairs)),
        "normal_chamfer" => py.detach(|| robocook_graph::metrics::normal_chamfer_batch(&pairs)),
        other => return Err(PyValueError::new_err(format!("unknown batched metric {other:?}"))),
    };
    Ok(PyArray1::from_vec(py, r.map_err(metric_err)?))
}

/// Batched exact EMD: (values (B,) float64, assignments (B, N) int64).
#[pyfunction]
pub fn emd_batch<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<i64>>)> {
    let (a, b) = pairs_arg(a, b)?;
    let pairs: Vec<(&[Point3<f32>], &[Point3<f32>])> = a.iter().zip(&b).map(|(x, y)| (&x[..], &y[..])).collect();
    let r = py.detach(|| robocook_graph::metrics::emd_batch(&pairs)).map_err(metric_err)?;
    let n = r.first().map_or(0, |e| e.assignment.len());
    let values: Vec<f64> = r.iter().map(|e| e.mean_distance_m).collect();
    let flat: Vec<i64> = r.iter().flat_map(|e| e.assignment.iter().map(|&j| j as i64)).collect();
    Ok((PyArray1::from_vec(py, values), PyArray1::from_vec(py, flat).reshape([r.len(), n])?))
}

/// Registers the functions above.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(radius_graph, m)?)?;
    m.add_function(wrap_pyfunction!(radius_graph_batch, m)?)?;
    m.add_function(wrap_pyfunction!(fps, m)?)?;
    m.add_function(wrap_pyfunction!(poisson_disk, m)?)?;
    m.add_function(wrap_pyfunction!(ball_query, m)?)?;
    m.add_function(wrap_pyfunction!(normals, m)?)?;
    m.add_function(wrap_pyfunction!(normal_chamfer, m)?)?;
    m.add_function(wrap_pyfunction!(metric_batch, m)?)?;
    m.add_function(wrap_pyfunction!(emd_batch, m)?)?;
    Ok(())
}
