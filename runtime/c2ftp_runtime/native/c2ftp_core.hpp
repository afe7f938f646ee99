// C2F-TP Edge native core: scene featurization, Philox sampling, reverse update.
// Dependency-free C++17. Mirrors runtime/featurize.py, runtime/philox.py,
// runtime/sampling.py and the update in runtime/scheduler.py exactly (compile with
// -ffp-contract=off so that float arithmetic rounds as numpy's does).
#pragma once
#include <cstdint>
#include <stdexcept>
#include <vector>

namespace c2ftp {

struct FeatureSpec {
  double dt_s = 0.2;
  int num_hist_steps = 16;
  int num_fut_steps = 25;
  int grid_rows = 13;
  int grid_cols = 3;
  double cell_m = 4.572;
  double lane_width_m = 3.7;
  int heading_window_steps = 5;
  double min_motion_m = 1.0;
  double min_heading_cos = 0.5;  // cos(max_heading_diff_deg)
  double lane_mismatch_m = 5.5;
  double half_range_m() const { return cell_m * (grid_rows - 1) / 2.0; }
  int num_cells() const { return grid_rows * grid_cols; }
  int target_cell() const { return (grid_cols / 2) * grid_rows + grid_rows / 2; }
};

struct SceneFeatures {
  std::vector<int64_t> vehicle_ids;  // [A]
  std::vector<float> hist;           // [A, Th, 2]
  std::vector<float> nbrs;           // [A, C, Th, 2]
  std::vector<uint8_t> nbrs_mask;    // [A, C]
  std::vector<double> origin_xy;     // [A, 2]
  std::vector<double> forward_xy;    // [A, 2]
};

// Raw tracks of one scene -> features of every vehicle with a full history at the latest
// time, each in its target's frame (runtime/frames.py). lane < 0: no lane id; fwd_x/fwd_y:
// the rows' unit directions of travel from a heading (NaN: none, from motion).
// Throws std::invalid_argument naming the bad value.
SceneFeatures featurize_scene(const int64_t* vehicle_id, const double* t_s, const double* x_m,
                              const double* y_m, const int64_t* lane, const double* fwd_x,
                              const double* fwd_y, int64_t n, const FeatureSpec& spec,
                              double tol_s = 1e-3);

// Philox4x32-10 block for a counter and key.
void philox4x32(const uint32_t ctr_in[4], const uint32_t key_in[2], uint32_t out[4]);

// n float32 standard normals of (seed, stream): see runtime/philox.py.
void standard_normal(uint64_t seed, uint32_t stream, int64_t n, float* out);

// [n_targets, per_target] normals; row r is target first_target + r: see runtime/philox.py.
void target_normal(uint64_t seed, uint32_t stream, uint64_t first_target, int64_t n_targets,
                   int64_t per_target, float* out);

// gauss [B, T, 5], z [B, K, T, 2] -> out [B, K, T, 2].
void sample_bivariate(const float* gauss, const float* z, int64_t b, int64_t k, int64_t t, float* out);

// sampling.py sample_modes(..., "by_probability"): probs [B, M] -> out [B, K] int64, mode m
// gets round(K p_m) samples by largest remainders (ties to the lower mode), the modes in
// order of probability (ties to the lower mode).
void sample_modes_by_probability(const float* probs, int64_t b, int64_t m, int64_t k, int64_t* out);

// sampling.py latin_hypercube: z [B, K, 2] normal pairs, modes [B, K] -> out [B, K, 2]: on
// each axis the n samples of a (target, mode) group take Phi^-1((r + 0.5) / n), r the rank of
// their own draw (ties by sample index).
void latin_hypercube(const float* z, const int64_t* modes, int64_t b, int64_t k, float* out);

// In place: y <- a*y - b*eps (+ c*noise when noise != nullptr), float32 arithmetic.
void reverse_step(float* y, const float* eps, int64_t n, float a, float b, float c, const float* noise);

// Neighbour slots (runtime/slots.py): per target its occupied cells in ascending cell index,
// padded with zeros / cell 0 / false up to s slots. max_occupied gives the s a call needs:
// max(1, the most occupied cells of any target), never 0.
int64_t max_occupied(const bool* mask, int64_t b, int64_t cells);
// nbrs [B, cells, T, 2], mask [B, cells] -> slot_nbrs [B, s, T, 2], slot_cell [B, s],
// slot_mask [B, s]. Throws std::invalid_argument when a target has more than s occupied cells.
void pack_slots(const float* nbrs, const bool* mask, int64_t b, int64_t cells, int64_t t, int64_t s,
                float* slot_nbrs, int64_t* slot_cell, bool* slot_mask);

}  // namespace c2ftp
