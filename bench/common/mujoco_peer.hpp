// MuJoCo as a benchmark peer: one model from sim/data, one mjData per thread, freed on scope
// exit. Included only by the *_mujoco.cpp files, which are built only with MuJoCo.
#pragma once

#include <mujoco/mujoco.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "sim/io/data_path.hpp"

namespace qmp::bench {

struct MujocoPeer {
  mjModel* m = nullptr;
  std::vector<mjData*> data;  // (threads) data[t] belongs to OpenMP thread t

  MujocoPeer(const std::string& model_under_data, int threads) {
    const std::string path = sim::io::data_path(model_under_data);
    char err[1000] = "";
    m = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
    if (!m) throw std::runtime_error("mj_loadXML " + path + ": " + err);
    data.resize(threads);
    for (mjData*& d : data) d = mj_makeData(m);
  }
  ~MujocoPeer() {
    for (mjData* d : data) mj_deleteData(d);
    mj_deleteModel(m);
  }
  MujocoPeer(const MujocoPeer&) = delete;
  MujocoPeer& operator=(const MujocoPeer&) = delete;
};

}  // namespace qmp::bench
