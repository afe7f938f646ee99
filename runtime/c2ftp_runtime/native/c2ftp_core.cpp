#include "c2ftp_core.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

namespace c2ftp {

namespace {
std::string fmt_index(const char* name, int64_t i, double v) {
  std::ostringstream s;
  s << name << "[" << i << "] = " << v << " is not finite";
  return s.str();
}
}  // namespace

SceneFeatures featurize_scene(const int64_t* vid, const double* t, const double* x, const double* y,
                              const int64_t* lane, const double* fwd_x, const double* fwd_y, int64_t n,
                              const FeatureSpec& spec, double tol_s) {
  if (n <= 0) throw std::invalid_argument("empty scene: expected at least one track row");
  for (int64_t i = 0; i < n; ++i) {
    if (!std::isfinite(t[i])) throw std::invalid_argument(fmt_index("t_s", i, t[i]));
    if (!std::isfinite(x[i])) throw std::invalid_argument(fmt_index("x_m", i, x[i]));
    if (!std::isfinite(y[i])) throw std::invalid_argument(fmt_index("y_m", i, y[i]));
  }
  // times strictly increase within each vehicle, in input order
  {
    std::map<int64_t, double> last;
    for (int64_t i = 0; i < n; ++i) {
      auto it = last.find(vid[i]);
      if (it != last.end() && !(t[i] > it->second)) {
        std::ostringstream s;
        s << "vehicle " << vid[i] << ": t_s[" << i << "] = " << t[i] << " does not increase after "
          << it->second << ": expected strictly increasing times within a vehicle";
        throw std::invalid_argument(s.str());
      }
      last[vid[i]] = t[i];
    }
  }
  double t_now = t[0];
  for (int64_t i = 1; i < n; ++i) t_now = std::max(t_now, t[i]);
  const int th = spec.num_hist_steps;
  std::vector<int64_t> kept, step;
  for (int64_t i = 0; i < n; ++i) {
    double rel = t[i] - t_now;
    int64_t s = static_cast<int64_t>(std::floor(rel / spec.dt_s + 0.5));
    if (std::abs(rel - s * spec.dt_s) < tol_s && s > -th) {
      kept.push_back(i);
      step.push_back(s);
    }
  }
  std::vector<int64_t> ids;
  for (int64_t i : kept) ids.push_back(vid[i]);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  int64_t step0 = *std::min_element(step.begin(), step.end());
  int64_t ns = 0 - step0 + 1;  // the latest time is step 0
  const int64_t nv = static_cast<int64_t>(ids.size());
  std::vector<int64_t> row(nv * ns, -1);
  for (size_t j = 0; j < kept.size(); ++j) {
    int64_t v = std::lower_bound(ids.begin(), ids.end(), vid[kept[j]]) - ids.begin();
    int64_t& cell = row[v * ns + (step[j] - step0)];
    if (cell >= 0) {
      std::ostringstream s;
      s << "vehicle " << ids[v] << " has two rows at step " << step[j]
        << ": expected one row per vehicle and time";
      throw std::invalid_argument(s.str());
    }
    cell = kept[j];
  }
  const int64_t lastc = ns - 1;
  std::vector<int64_t> anchors;  // vehicle indices with the full history at the latest step
  if (ns >= th) {
    for (int64_t v = 0; v < nv; ++v) {
      bool full = true;
      for (int j = 0; j < th && full; ++j) full = row[v * ns + lastc - (th - 1) + j] >= 0;
      if (full) anchors.push_back(v);
    }
  }
  const int64_t na = static_cast<int64_t>(anchors.size());
  const int nc = spec.num_cells();
  SceneFeatures f;
  f.hist.assign(na * th * 2, 0.f);
  f.nbrs.assign(na * nc * th * 2, 0.f);
  f.nbrs_mask.assign(na * nc, 0);
  f.origin_xy.assign(na * 2, 0.0);
  f.forward_xy.assign(na * 2, 0.0);
  const double half = spec.half_range_m();
  const int side = spec.grid_cols / 2;
  // direction of travel of every anchor (frames.py rule 2): heading, else motion
  std::vector<double> fx(na, 0.0), fy(na, 1.0);
  std::vector<uint8_t> known(na, 0);
  for (int64_t a = 0; a < na; ++a) {
    const int64_t v = anchors[a];
    const int64_t r0 = row[v * ns + lastc];
    if (std::isfinite(fwd_x[r0])) {
      fx[a] = fwd_x[r0]; fy[a] = fwd_y[r0]; known[a] = 1;
      continue;
    }
    for (int back : {spec.heading_window_steps, th - 1}) {
      const int64_t r1 = row[v * ns + lastc - back];
      const double dx = x[r0] - x[r1], dy = y[r0] - y[r1];
      const double len = std::sqrt(dx * dx + dy * dy);
      if (len >= spec.min_motion_m) {
        fx[a] = dx / len; fy[a] = dy / len; known[a] = 1;
        break;
      }
    }
  }
  for (int64_t a = 0; a < na; ++a) {
    const int64_t v = anchors[a];
    f.vehicle_ids.push_back(ids[v]);
    const int64_t ref = row[v * ns + lastc];
    const double ox = x[ref], oy = y[ref];
    const double ax = fx[a], ay = fy[a], rx = ay, ry = -ax;
    f.origin_xy[a * 2] = ox; f.origin_xy[a * 2 + 1] = oy;
    f.forward_xy[a * 2] = ax; f.forward_xy[a * 2 + 1] = ay;
    for (int j = 0; j < th; ++j) {
      int64_t r = row[v * ns + lastc - (th - 1) + j];
      const double dx = x[r] - ox, dy = y[r] - oy;
      f.hist[(a * th + j) * 2 + 0] = static_cast<float>(dx * rx + dy * ry);
      f.hist[(a * th + j) * 2 + 1] = static_cast<float>(dx * ax + dy * ay);
    }
    // best candidate per cell: smallest distance to the cell centre, then smallest id
    std::vector<std::tuple<double, int64_t, int64_t>> best(nc, {0.0, 0, -1});
    for (int64_t c = 0; c < na; ++c) {
      const int64_t u = anchors[c];
      if (u == v) continue;
      const int64_t cr = row[u * ns + lastc];
      const double dx = x[cr] - ox, dy = y[cr] - oy;
      const double lx = dx * rx + dy * ry, ly = dx * ax + dy * ay;
      const bool by_lane = lane[cr] >= 0 && lane[ref] >= 0;
      const int64_t dlane = by_lane ? lane[cr] - lane[ref]
                                    : static_cast<int64_t>(std::floor(lx / spec.lane_width_m + 0.5));
      if (by_lane && !(std::abs(lx - static_cast<double>(dlane) * spec.lane_width_m) <= spec.lane_mismatch_m))
        continue;  // another road whose lane ids happen to match
      if (known[c] && !(ax * fx[c] + ay * fy[c] >= spec.min_heading_cos)) continue;
      if (std::llabs(dlane) > side || !(std::abs(ly) < half)) continue;
      const double rowpos = (ly + half) / spec.cell_m;
      const int64_t grow = static_cast<int64_t>(std::floor(rowpos + 0.5));
      const int64_t cell = (dlane + side) * spec.grid_rows + grow;
      if (cell == spec.target_cell()) continue;
      const double dist = std::abs(rowpos - static_cast<double>(grow));
      auto& b = best[cell];
      if (std::get<2>(b) < 0 || dist < std::get<0>(b) || (dist == std::get<0>(b) && ids[u] < std::get<1>(b)))
        b = {dist, ids[u], u};
    }
    for (int cell = 0; cell < nc; ++cell) {
      const int64_t u = std::get<2>(best[cell]);
      if (u < 0) continue;
      f.nbrs_mask[a * nc + cell] = 1;
      for (int j = 0; j < th; ++j) {
        int64_t r = row[u * ns + lastc - (th - 1) + j];
        const double dx = x[r] - ox, dy = y[r] - oy;
        size_t o = ((a * nc + cell) * th + j) * 2;
        f.nbrs[o + 0] = static_cast<float>(dx * rx + dy * ry);
        f.nbrs[o + 1] = static_cast<float>(dx * ax + dy * ay);
      }
    }
  }
  return f;
}

void philox4x32(const uint32_t ctr_in[4], const uint32_t key_in[2], uint32_t out[4]) {
  const uint64_t M0 = 0xD2511F53u, M1 = 0xCD9E8D57u;
  const uint32_t W0 = 0x9E3779B9u, W1 = 0xBB67AE85u;
  uint32_t c0 = ctr_in[0], c1 = ctr_in[1], c2 = ctr_in[2], c3 = ctr_in[3];
  uint32_t k0 = key_in[0], k1 = key_in[1];
  for (int r = 0; r < 10; ++r) {
    const uint64_t p0 = M0 * c0, p1 = M1 * c2;
    const uint32_t hi0 = static_cast<uint32_t>(p0 >> 32), lo0 = static_cast<uint32_t>(p0);
    const uint32_t hi1 = static_cast<uint32_t>(p1 >> 32), lo1 = static_cast<uint32_t>(p1);
    c0 = hi1 ^ c1 ^ k0;
    c1 = lo1;
    c2 = hi0 ^ c3 ^ k1;
    c3 = lo0;
    if (r < 9) {
      k0 += W0;
      k1 += W1;
    }
  }
  out[0] = c0; out[1] = c1; out[2] = c2; out[3] = c3;
}

static void box_muller_block(const uint32_t ctr[4], const uint32_t key[2], float* out, int64_t i, int64_t n) {
  const double two32 = 4294967296.0, two_pi = 2.0 * 3.141592653589793;
  uint32_t w[4];
  philox4x32(ctr, key, w);
  for (int p = 0; p < 2; ++p) {
    const double u1 = (static_cast<double>(w[2 * p]) + 1.0) / two32;
    const double u2 = static_cast<double>(w[2 * p + 1]) / two32;
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double ang = two_pi * u2;
    const int64_t at = i + 2 * p;
    if (at < n) out[at] = static_cast<float>(r * std::cos(ang));
    if (at + 1 < n) out[at + 1] = static_cast<float>(r * std::sin(ang));
  }
}

void standard_normal(uint64_t seed, uint32_t stream, int64_t n, float* out) {
  const uint32_t key[2] = {static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32)};
  for (int64_t blk = 0; blk * 4 < n; ++blk) {
    const uint64_t b = static_cast<uint64_t>(blk);
    const uint32_t ctr[4] = {static_cast<uint32_t>(b), static_cast<uint32_t>(b >> 32), stream, 0};
    box_muller_block(ctr, key, out, blk * 4, n);
  }
}

void target_normal(uint64_t seed, uint32_t stream, uint64_t first_target, int64_t n_targets,
                   int64_t per_target, float* out) {
  const uint32_t key[2] = {static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32)};
  for (int64_t r = 0; r < n_targets; ++r) {
    const uint64_t g = first_target + static_cast<uint64_t>(r);
    for (int64_t blk = 0; blk * 4 < per_target; ++blk) {
      const uint32_t ctr[4] = {static_cast<uint32_t>(blk), static_cast<uint32_t>(g), stream,
                               static_cast<uint32_t>(g >> 32) | 0x80000000u};
      box_muller_block(ctr, key, out + r * per_target, blk * 4, per_target);
    }
  }
}

void sample_bivariate(const float* g, const float* z, int64_t b, int64_t k, int64_t t, float* out) {
  for (int64_t i = 0; i < b; ++i)
    for (int64_t s = 0; s < k; ++s)
      for (int64_t j = 0; j < t; ++j) {
        const float* gj = g + (i * t + j) * 5;
        const int64_t o = ((i * k + s) * t + j) * 2;
        const float z1 = z[o], z2 = z[o + 1];
        const float rho = gj[4];
        const float one_m = std::max(1.0f - rho * rho, 0.0f);
        out[o] = gj[0] + gj[2] * z1;
        out[o + 1] = gj[1] + gj[3] * (rho * z1 + std::sqrt(one_m) * z2);
      }
}

void sample_modes_by_probability(const float* probs, int64_t b, int64_t m, int64_t k, int64_t* out) {
  std::vector<double> p(m), frac(m);
  std::vector<int64_t> counts(m), order(m), by_prob(m);
  for (int64_t i = 0; i < b; ++i) {
    double sum = 0.0;
    for (int64_t j = 0; j < m; ++j) sum += (p[j] = static_cast<double>(probs[i * m + j]));
    const double denom = std::max(sum, 1e-12);
    int64_t rest = k;
    for (int64_t j = 0; j < m; ++j) {
      const double share = p[j] / denom * static_cast<double>(k);
      counts[j] = static_cast<int64_t>(std::floor(share));
      frac[j] = share - static_cast<double>(counts[j]);
      rest -= counts[j];
    }
    for (int64_t j = 0; j < m; ++j) order[j] = by_prob[j] = j;
    std::stable_sort(order.begin(), order.end(), [&](int64_t a, int64_t c) { return -frac[a] < -frac[c]; });
    for (int64_t j = 0; j < rest && j < m; ++j) counts[order[j]] += 1;
    std::stable_sort(by_prob.begin(), by_prob.end(), [&](int64_t a, int64_t c) { return -p[a] < -p[c]; });
    int64_t s = 0;
    for (int64_t j = 0; j < m && s < k; ++j)
      for (int64_t c = 0; c < counts[by_prob[j]] && s < k; ++c) out[i * k + s++] = by_prob[j];
    for (; s < k; ++s) out[i * k + s] = by_prob[m - 1];  // unreachable: the counts sum to k
  }
}

// Phi^-1(p) by bisection on (1 + erf(x / sqrt 2)) / 2, odd-symmetric (sampling.normal_quantile).
static double normal_quantile(double p) {
  if (p >= 0.5) return p == 0.5 ? 0.0 : -normal_quantile(1.0 - p);
  double lo = -40.0, hi = 40.0;
  while (hi - lo > 1e-12) {
    const double mid = 0.5 * (lo + hi);
    if (0.5 * (1.0 + std::erf(mid / std::sqrt(2.0))) < p) lo = mid; else hi = mid;
  }
  return 0.5 * (lo + hi);
}

void latin_hypercube(const float* z, const int64_t* modes, int64_t b, int64_t k, float* out) {
  // table[n * k + r] = Phi^-1((r + 0.5) / n) as float32 (sampling.stratum_table), built once
  // per thread and K (k (k + 1) / 2 bisections: not per call)
  thread_local std::vector<float> table;
  thread_local int64_t table_k = -1;
  if (table_k != k) {
    table.assign((k + 1) * k, 0.0f);
    for (int64_t n = 1; n <= k; ++n)
      for (int64_t r = 0; r < n; ++r)
        table[n * k + r] = static_cast<float>(normal_quantile((static_cast<double>(r) + 0.5) / static_cast<double>(n)));
    table_k = k;
  }
  std::vector<int64_t> idx(k);
  for (int64_t i = 0; i < b; ++i) {
    const int64_t* mo = modes + i * k;
    for (int64_t c = 0; c < 2; ++c) {
      for (int64_t j = 0; j < k; ++j) idx[j] = j;
      std::stable_sort(idx.begin(), idx.end(), [&](int64_t a, int64_t e) {
        if (mo[a] != mo[e]) return mo[a] < mo[e];
        return z[(i * k + a) * 2 + c] < z[(i * k + e) * 2 + c];
      });
      for (int64_t start = 0; start < k;) {
        int64_t end = start;
        while (end < k && mo[idx[end]] == mo[idx[start]]) ++end;
        const int64_t n = end - start;
        for (int64_t r = 0; r < n; ++r) out[(i * k + idx[start + r]) * 2 + c] = table[n * k + r];
        start = end;
      }
    }
  }
}

void reverse_step(float* y, const float* eps, int64_t n, float a, float b, float c, const float* noise) {
  for (int64_t i = 0; i < n; ++i) {
    float v = y[i] * a;
    const float e = eps[i] * b;
    v = v - e;
    if (noise != nullptr) v = v + c * noise[i];
    y[i] = v;
  }
}

int64_t max_occupied(const bool* mask, int64_t b, int64_t cells) {
  int64_t most = 1;
  for (int64_t i = 0; i < b; ++i) {
    int64_t n = 0;
    for (int64_t c = 0; c < cells; ++c) n += mask[i * cells + c] ? 1 : 0;
    most = std::max(most, n);
  }
  return most;
}

void pack_slots(const float* nbrs, const bool* mask, int64_t b, int64_t cells, int64_t t, int64_t s,
                float* slot_nbrs, int64_t* slot_cell, bool* slot_mask) {
  const int64_t track = t * 2;
  std::fill(slot_nbrs, slot_nbrs + b * s * track, 0.0f);
  std::fill(slot_cell, slot_cell + b * s, int64_t(0));
  std::fill(slot_mask, slot_mask + b * s, false);
  for (int64_t i = 0; i < b; ++i) {
    int64_t j = 0;
    for (int64_t c = 0; c < cells; ++c) {
      if (!mask[i * cells + c]) continue;
      if (j == s) {
        throw std::invalid_argument("pack_slots: target " + std::to_string(i) + " has more than " +
                                    std::to_string(s) + " occupied cells; expected at most s");
      }
      const float* src = nbrs + (i * cells + c) * track;
      std::copy(src, src + track, slot_nbrs + (i * s + j) * track);
      slot_cell[i * s + j] = c;
      slot_mask[i * s + j] = true;
      ++j;
    }
  }
}

}  // namespace c2ftp
