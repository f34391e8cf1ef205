// tile_bed.cpp — a bed of kx·ky·N grains from a settled N-grain bed by periodic tiling (issue 10 §2, §4: scaling
// without new settles).
//
//   tile_bed IN.h5 OUT.h5 KX [KY]
// Copy (a, b) of grain g sits at x + a·L (and y + b·L in 3D), id g + (b·KX + a)·(max id + 1); the periodic box
// becomes KX·L (× KY·L). Every stored ζ is carried over: a pair (g, h) whose minimum image crossed the old box
// edge becomes the pair of g's copy with the copy of h at the same minimum-image offset in the new box, so the
// tiled bed is the old one repeated, contact for contact (its forces balance as the original's do).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <regex>
#include <string>

#include "config.hpp"
#include "errors.hpp"
#include "scene.hpp"
#include "state_file.hpp"

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: tile_bed IN.h5 OUT.h5 KX [KY]\n");
    return 1;
  }
  try {
    const std::string in = argv[1], out = argv[2];
    dem::StateFileMeta meta;
    const dem::Bed bed = dem::read_state_file(in, &meta);
    const int kx = std::atoi(argv[3]), ky = bed.dim == 3 ? (argc > 4 ? std::atoi(argv[4]) : kx) : 1;
    if (kx < 1 || ky < 1) throw std::invalid_argument("KX and KY must be >= 1");
    dem::SceneConfig config = dem::parse_config(meta.config_text, in + ":/config");
    const double L = dem::resolve_box_length(config, &meta);
    const Eigen::Index n = bed.n_grains();
    std::int64_t id_span = 0;
    std::map<std::int64_t, Eigen::Index> index_of;
    for (Eigen::Index g = 0; g < n; ++g) {
      id_span = std::max(id_span, bed.grain_id[g] + 1);
      index_of[bed.grain_id[g]] = g;
    }
    const int copies = kx * ky;
    dem::Bed t;
    t.dim = bed.dim;
    t.time = bed.time;
    const int s = bed.spin_dim();
    t.radius.resize(n * copies);
    t.mass.resize(n * copies);
    t.inertia.resize(n * copies);
    t.x.resize(bed.dim, n * copies);
    t.v.resize(bed.dim, n * copies);
    t.w.resize(s, n * copies);
    for (int b = 0; b < ky; ++b)
      for (int a = 0; a < kx; ++a) {
        const int c = b * kx + a;
        for (Eigen::Index g = 0; g < n; ++g) {
          const Eigen::Index k = c * n + g;
          t.grain_id.push_back(bed.grain_id[g] + c * id_span);
          t.species.push_back(bed.species[g]);
          t.fixed.push_back(bed.fixed[g]);
          t.radius[k] = bed.radius[g];
          t.mass[k] = bed.mass[g];
          t.inertia[k] = bed.inertia[g];
          t.x.col(k) = bed.x.col(g);
          t.x(0, k) += a * L;
          if (bed.dim == 3) t.x(1, k) += b * L;
          t.v.col(k) = bed.v.col(g);
          t.w.col(k) = bed.w.col(g);
        }
      }
    // histories: the image of h nearest to g in the old box → the copy at that offset in the new box
    std::vector<std::pair<dem::PairKey, Eigen::VectorXd>> hist;
    for (Eigen::Index q = 0; q < bed.contacts.size(); ++q) {
      const dem::PairKey key = bed.contacts.keys[q];
      const Eigen::VectorXd xi = bed.contacts.xi.col(q);
      for (int b = 0; b < ky; ++b)
        for (int a = 0; a < kx; ++a) {
          const int c = b * kx + a;
          const std::int64_t first = key.first + c * id_span;
          if (key.is_plate()) {
            hist.push_back({dem::make_plate_key(first), xi});
            continue;
          }
          const Eigen::Index gi = index_of.at(key.first), gj = index_of.at(key.second);
          int shift[2] = {0, 0};  // whole old boxes between g's and h's nearest image
          for (int ax = 0; ax < bed.dim - 1; ++ax)
            shift[ax] = static_cast<int>(std::lround((bed.x(ax, gi) - bed.x(ax, gj)) / L));
          const int aj = ((a + shift[0]) % kx + kx) % kx, bj = ((b + shift[1]) % ky + ky) % ky;
          const std::int64_t second = key.second + (bj * kx + aj) * id_span;
          const dem::PairKey nk = dem::make_grain_pair_key(first, second);
          // ζ is the elongation of key.first relative to key.second: flip if the canonical order swapped
          hist.push_back({nk, nk.first == first ? xi : Eigen::VectorXd(-xi)});
        }
    }
    std::sort(hist.begin(), hist.end(), [](const auto& u, const auto& w) { return u.first < w.first; });
    t.contacts.xi.resize(bed.dim, static_cast<Eigen::Index>(hist.size()));
    for (std::size_t q = 0; q < hist.size(); ++q) {
      t.contacts.keys.push_back(hist[q].first);
      t.contacts.xi.col(static_cast<Eigen::Index>(q)) = hist[q].second;
    }
    // the new box length, in /config and in /parameters (resolve_box_length reads either)
    const double L_new = kx * L;
    if (bed.dim == 3 && kx != ky) throw std::invalid_argument("3D: the box is square (L_x = L_y): KX must equal KY");
    char value[64];
    std::snprintf(value, sizeof value, "%.17g", L_new);
    std::string text = meta.config_text;
    const std::regex line(R"((^|\n)box_length\s*=[^\n]*)");
    if (std::regex_search(text, line))
      text = std::regex_replace(text, line, std::string("$1box_length = ") + value);
    else
      text = std::regex_replace(text, std::regex(R"(\[scene\])"), std::string("[scene]\nbox_length = ") + value);
    text = std::regex_replace(text, std::regex(R"((^|\n)n_grains\s*=[^\n]*)"),
                              "$1n_grains = " + std::to_string(n * copies));
    meta.config_text = text;
    bool found = false;
    for (auto& [k, v] : meta.parameters)
      if (k == "scene.box_length") v = L_new, found = true;
    if (!found) meta.parameters.push_back({"scene.box_length", L_new});
    dem::write_state_file(out, t, meta);
    std::printf("%s: %lld grains, box %.6g, %lld histories\n", out.c_str(), static_cast<long long>(n * copies), L_new,
                static_cast<long long>(hist.size()));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tile_bed: %s\n", e.what());
    return 1;
  }
  return 0;
}
