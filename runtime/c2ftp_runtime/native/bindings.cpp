// pybind11 bindings of the native core: c2ftp_runtime._native
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "c2ftp_core.hpp"

// sha256 of the native sources this module was compiled from (runtime/setup.py passes it;
// c2ftp_runtime.backends.native_stale() compares it with the sources on disk)
#ifndef C2FTP_SOURCES_SHA256
#define C2FTP_SOURCES_SHA256 ""
#endif

namespace py = pybind11;
using namespace c2ftp;

template <typename T>
using Arr = py::array_t<T, py::array::c_style | py::array::forcecast>;

static void need_1d(const py::array& a, const char* name, py::ssize_t n) {
  if (a.ndim() != 1 || a.shape(0) != n) {
    throw std::invalid_argument(std::string(name) + " has shape of " + std::to_string(a.ndim()) +
                                " dims / length " + std::to_string(a.ndim() ? a.shape(0) : 0) +
                                "; expected a 1-D array of length " + std::to_string(n) + " like vehicle_id");
  }
}

PYBIND11_MODULE(_native, m) {
  m.doc() = "C2F-TP Edge native core (featurization, Philox sampling, reverse update)";
  m.def("sources_sha256", []() { return std::string(C2FTP_SOURCES_SHA256); },
        "sha256 of the C++ sources this module was compiled from (empty: built without runtime/setup.py)");
  m.def("featurize_scene",
        [](Arr<int64_t> vid, Arr<double> t, Arr<double> x, Arr<double> y, Arr<int64_t> lane,
           Arr<double> fwd_x, Arr<double> fwd_y, double dt_s, int num_hist_steps, int grid_rows,
           int grid_cols, double cell_m, double lane_width_m, int heading_window_steps,
           double min_motion_m, double min_heading_cos, double lane_mismatch_m, double tol_s) {
          const py::ssize_t n = vid.ndim() == 1 ? vid.shape(0) : -1;
          if (n < 0) throw std::invalid_argument("vehicle_id: expected a 1-D array");
          need_1d(t, "t_s", n); need_1d(x, "x_m", n); need_1d(y, "y_m", n); need_1d(lane, "lane", n);
          need_1d(fwd_x, "fwd_x", n); need_1d(fwd_y, "fwd_y", n);
          if (heading_window_steps < 1 || heading_window_steps > num_hist_steps - 1)
            throw std::invalid_argument("heading_window_steps: expected 1 .. num_hist_steps - 1");
          FeatureSpec spec;
          spec.dt_s = dt_s; spec.num_hist_steps = num_hist_steps; spec.grid_rows = grid_rows;
          spec.grid_cols = grid_cols; spec.cell_m = cell_m; spec.lane_width_m = lane_width_m;
          spec.heading_window_steps = heading_window_steps; spec.min_motion_m = min_motion_m;
          spec.min_heading_cos = min_heading_cos; spec.lane_mismatch_m = lane_mismatch_m;
          SceneFeatures f;
          {
            py::gil_scoped_release release;
            f = featurize_scene(vid.data(), t.data(), x.data(), y.data(), lane.data(), fwd_x.data(),
                                fwd_y.data(), n, spec, tol_s);
          }
          const py::ssize_t a = static_cast<py::ssize_t>(f.vehicle_ids.size());
          const py::ssize_t th = num_hist_steps, c = spec.num_cells();
          Arr<int64_t> ids(a);
          std::copy(f.vehicle_ids.begin(), f.vehicle_ids.end(), ids.mutable_data());
          Arr<float> hist({a, th, py::ssize_t(2)});
          std::copy(f.hist.begin(), f.hist.end(), hist.mutable_data());
          Arr<float> nbrs({a, c, th, py::ssize_t(2)});
          std::copy(f.nbrs.begin(), f.nbrs.end(), nbrs.mutable_data());
          py::array_t<bool> mask({a, c});
          std::copy(f.nbrs_mask.begin(), f.nbrs_mask.end(), mask.mutable_data());
          Arr<double> origin({a, py::ssize_t(2)});
          std::copy(f.origin_xy.begin(), f.origin_xy.end(), origin.mutable_data());
          Arr<double> forward({a, py::ssize_t(2)});
          std::copy(f.forward_xy.begin(), f.forward_xy.end(), forward.mutable_data());
          return py::make_tuple(ids, hist, nbrs, mask, origin, forward);
        });
  m.def("pack_slots", [](Arr<float> nbrs, py::array_t<bool, py::array::c_style | py::array::forcecast> mask) {
    if (nbrs.ndim() != 4 || nbrs.shape(3) != 2) throw std::invalid_argument("nbrs: expected shape [B, C, T, 2]");
    if (mask.ndim() != 2 || mask.shape(0) != nbrs.shape(0) || mask.shape(1) != nbrs.shape(1))
      throw std::invalid_argument("nbrs_mask: expected shape [B, C] matching nbrs [B, C, T, 2]");
    const py::ssize_t b = nbrs.shape(0), c = nbrs.shape(1), t = nbrs.shape(2);
    const py::ssize_t s = max_occupied(mask.data(), b, c);
    Arr<float> out({b, s, t, py::ssize_t(2)});
    Arr<int64_t> cell({b, s});
    py::array_t<bool> smask({b, s});
    {
      py::gil_scoped_release release;
      pack_slots(nbrs.data(), mask.data(), b, c, t, s, out.mutable_data(), cell.mutable_data(), smask.mutable_data());
    }
    return py::make_tuple(out, cell, smask);
  });
  m.def("standard_normal", [](uint64_t seed, uint32_t stream, int64_t n) {
    Arr<float> out(n);
    {
      py::gil_scoped_release release;
      standard_normal(seed, stream, n, out.mutable_data());
    }
    return out;
  });
  m.def("target_normal", [](uint64_t seed, uint32_t stream, uint64_t first_target, int64_t n_targets,
                            int64_t per_target) {
    Arr<float> out({static_cast<py::ssize_t>(n_targets), static_cast<py::ssize_t>(per_target)});
    {
      py::gil_scoped_release release;
      target_normal(seed, stream, first_target, n_targets, per_target, out.mutable_data());
    }
    return out;
  });
  m.def("sample_bivariate", [](Arr<float> gauss, Arr<float> z) {
    if (gauss.ndim() != 3 || gauss.shape(2) != 5) throw std::invalid_argument("gauss: expected shape [B, T, 5]");
    if (z.ndim() != 4 || z.shape(0) != gauss.shape(0) || z.shape(2) != gauss.shape(1) || z.shape(3) != 2)
      throw std::invalid_argument("z: expected shape [B, K, T, 2] matching gauss [B, T, 5]");
    Arr<float> out({z.shape(0), z.shape(1), z.shape(2), z.shape(3)});
    sample_bivariate(gauss.data(), z.data(), z.shape(0), z.shape(1), z.shape(2), out.mutable_data());
    return out;
  });
  m.def("sample_modes_by_probability", [](Arr<float> probs, int64_t k) {
    if (probs.ndim() != 2) throw std::invalid_argument("probs: expected shape [B, M]");
    if (k < 1) throw std::invalid_argument("k: expected >= 1");
    py::array_t<int64_t> out({probs.shape(0), static_cast<py::ssize_t>(k)});
    sample_modes_by_probability(probs.data(), probs.shape(0), probs.shape(1), k, out.mutable_data());
    return out;
  });
  m.def("latin_hypercube", [](Arr<float> z, Arr<int64_t> modes) {
    if (z.ndim() != 3 || z.shape(2) != 2) throw std::invalid_argument("z: expected shape [B, K, 2]");
    if (modes.ndim() != 2 || modes.shape(0) != z.shape(0) || modes.shape(1) != z.shape(1))
      throw std::invalid_argument("modes: expected shape [B, K] matching z [B, K, 2]");
    Arr<float> out({z.shape(0), z.shape(1), z.shape(2)});
    latin_hypercube(z.data(), modes.data(), z.shape(0), z.shape(1), out.mutable_data());
    return out;
  });
  m.def("reverse_step", [](py::array_t<float, py::array::c_style> y, Arr<float> eps, float a, float b, float c,
                           py::object noise) {
    if (eps.size() != y.size()) throw std::invalid_argument("eps: expected the shape of y");
    const float* nz = nullptr;
    Arr<float> narr;
    if (!noise.is_none()) {
      narr = noise.cast<Arr<float>>();
      if (narr.size() != y.size()) throw std::invalid_argument("noise: expected the shape of y");
      nz = narr.data();
    }
    reverse_step(y.mutable_data(), eps.data(), y.size(), a, b, c, nz);
  }, py::arg("y"), py::arg("eps"), py::arg("a"), py::arg("b"), py::arg("c"), py::arg("noise") = py::none());
}
