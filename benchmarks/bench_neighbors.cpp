// bench_neighbors.cpp — the cost of one neighbour search (src/neighbor_list.hpp, what every rebuild runs) on a
// saved bed, in ms per call (one thread).
//
//   bench_neighbors STATE.h5 [--skin S] [--calls N] [--repeats R]
// The skin defaults to the file's neighbor.skin; the box length is the scene's. Prints the pairs found, every
// repeat (N calls each) and the median.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>

#include "config.hpp"
#include "neighbor_list.hpp"
#include "scene.hpp"
#include "state_file.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Neighbour-search cost (ms per call) on a saved bed"};
  std::string path;
  double skin = -1.0;
  int calls = 100, repeats = 5;
  app.add_option("state", path, "HDF5 state file")->required()->check(CLI::ExistingFile);
  app.add_option("--skin", skin, "neighbour skin (default: the file's neighbor.skin)");
  app.add_option("--calls", calls, "searches per repeat")->check(CLI::PositiveNumber);
  app.add_option("--repeats", repeats, "repeats (median reported)")->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);
  try {
    dem::StateFileMeta meta;
    const dem::Bed bed = dem::read_state_file(path, &meta);
    dem::SceneConfig config = dem::parse_config(meta.config_text, path + ":/config");
    dem::NeighborQuery q;
    q.dim = bed.dim;
    q.box_length = dem::resolve_box_length(config, &meta);
    q.skin = skin > 0 ? skin : config.neighbor.skin;
    std::size_t pairs = 0;
    std::vector<double> ms;
    for (int r = 0; r < repeats; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      for (int c = 0; c < calls; ++c) pairs = dem::find_neighbor_pairs(q, bed.x, bed.radius, bed.fixed).size();
      ms.push_back(1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / calls);
      std::printf("repeat %d: %.3f ms per search\n", r + 1, ms.back());
    }
    std::sort(ms.begin(), ms.end());
    std::printf("%dD, %lld grains, box %g, skin %g: %zu pairs; ms per search: median %.3f  min %.3f  max %.3f\n",
                bed.dim, static_cast<long long>(bed.radius.size()), q.box_length, q.skin, pairs, ms[ms.size() / 2],
                ms.front(), ms.back());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_neighbors: %s\n", e.what());
    return 1;
  }
  return 0;
}
